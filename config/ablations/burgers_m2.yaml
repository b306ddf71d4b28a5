# Ablation (beyond the paper, whose cases all have M = 1): Burgers with M = 2 uncertain parameters,
# the viscosity nu ~ U[0.008, 0.012] and the constant a of the Cole-Hopf potential a + e^{-pi^2 nu (t-5)} cos(pi x)
# (2 in the paper's u_an; a ~ U[1.9, 2.5] stays above max exp(5 pi^2 nu) = 1.81, so u_an is exact), through the
# PINN (x, t, xi_1, xi_2), the tensor Gauss rule of 5 x 5 nodes, the total-degree basis of order 3 (N_P = 10) and
# the validation against the closed form by Monte Carlo (pinnpce.analysis.multi_validation) at the paper's statistic
# (50,000 draws x 20 seeds of config.yaml). Both Monte Carlo runs, the PINN's and the closed form's, evaluate their
# model through its tensor Chebyshev interpolant in (xi_1, xi_2) (validate.mc_evaluation: interpolant; measured, seed 0:
# degrees 32 x 32, 1153 network evaluations, max deviation 2.9e-14 of max |u| from the network at the 64 check draws):
# the validate stage took 54 s wall for 20 seeds, against 2 min 07 s for 5 seeds with the network at every draw
# (one core, load ~2).
# The initial condition depends on a as well. This run keeps the paper's soft initial condition (penalty L_IC,
# lambda_ic 3.0 of the paper config): the hard constraint (pinn.ic: hard, a tensor Chebyshev series in (nu, a),
# pinnpce.pinn.initial) needs ic_xi_points 32 (24 misses its fit tolerance by 6e-9) and, measured at the paper sizes
# (seed 0), was worse: PCE mean / std rel L2 max 1.6e-3 / 1.2e-2 against 2.6e-4 / 1.3e-3 with the soft IC, E_p rel
# 1.4e-2 against 2.6e-3.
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
