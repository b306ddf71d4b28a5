# Ablation (beyond the paper, whose cases all have M = 1): Burgers with M = 2 uncertain parameters,
# the viscosity nu ~ U[0.008, 0.012] and the constant a of the Cole-Hopf potential a + e^{-pi^2 nu (t-5)} cos(pi x)
# (2 in the paper's u_an; a ~ U[1.9, 2.5] stays above max exp(5 pi^2 nu) = 1.81, so u_an is exact), through the
# PINN (x, t, xi_1, xi_2), the tensor Gauss rule of 5 x 5 nodes, the total-degree basis of order 3 (N_P = 10) and
# the validation against the closed form by Monte Carlo (pinnpce.analysis.multi_validation).
# The initial condition depends on a as well; the hard constraint's series is 1-D in xi, so this run uses the
# paper's soft initial condition (penalty L_IC, lambda_ic 3.0 of the paper config).
# The smpc stage learns both parameters online (a tensor-grid posterior, pinnpce.smpc.estimation.xi_posterior_nd);
# its paper-verification loop takes the closed form at both parameters of each node (burgers.smpc_verification.*).
# Stages that take one uncertain parameter only (pinnpce.config.xi_space.SINGLE_XI_STAGES: decay, baseline,
# actuator_sweep) are not part of this run, and neither are the figures drawn from them or from the 1-D validation
# datasets.
# Run beside the paper (merged key by key over config/config.yaml):
#   snakemake -j1 --configfile config/config.yaml config/ablations/burgers_m2.yaml
run: burgers_m2
cases: [burgers]
burgers:
  pde: {a_range: [1.9, 2.5]}
  quadrature: {max_points: 64}
  pinn: {ic: soft}
  validate: {mc_seeds: 5}  # the PINN is evaluated at every draw (M > 1: no 1-D interpolant): 5 x 50,000 draws
