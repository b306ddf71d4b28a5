# Ablation (beyond the paper; the M-scaling study, benchmarks/scaling_m.py): Burgers with M = 3 uncertain parameters,
# nu ~ U[0.008, 0.012], the constant a ~ U[2.3, 2.9] of the Cole-Hopf potential and the amplitudes b_k ~ U[-0.1, 0.1]
# of its further heat modes b_k exp(-k^2 pi^2 nu t) cos(k pi x) (k = 2, ...; pinnpce.pdes.burgers): the potential stays
# positive (a > exp(5 pi^2 nu) + sum_k |b_k| = 1.81 + 0.1 per mode), so u = -2 nu theta_x / theta is the exact closed
# form and the validation against it by Monte Carlo stays exact. The Smolyak rule of level 4 (growth slow, nested
# Gauss-Patterson, exact to total degree 7 >= 2P) projects the total-degree basis of order 3 (N_P = C(M + 3, 3)).
# Soft initial condition (the hard constraint's series is 1-D in xi); the one-parameter stages are not part of the run.
# Run beside the paper (merged key by key over config/config.yaml):
#   snakemake -j1 --configfile config/config.yaml config/ablations/burgers_m3.yaml
run: burgers_m3
cases: [burgers]
burgers:
  pde: {a_range: [2.3, 2.9], b2_range: [-0.1, 0.1]}
  quadrature: {rule: smolyak, level: 4, growth: slow, univariate: patterson, max_points: 512}
  pinn: {ic: soft}
  validate: {mc_seeds: 5}
