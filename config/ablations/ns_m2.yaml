# Ablation (beyond the paper, whose cases all have M = 1): Navier-Stokes (Taylor-Green) with M = 2 uncertain
# parameters, the viscosity nu ~ U[0.008, 0.012] and the initial amplitude A_0 ~ U[0.9, 1.1] of the Taylor-Green
# mode (1 in the paper), so the unforced solution is A_0 exp(-2 nu t) times the mode: the closed form stays exact
# (pinnpce.pdes.navier_stokes, uncertain_fields = (nu, amplitude)). Through the PINN (x, y, t, xi_1, xi_2), the
# tensor Gauss rule of 5 x 5 nodes, the total-degree basis of order 3 (N_P = 10), and the validate stage for M > 1:
# PCE vs the closed form by Monte Carlo, the amplitude moments E[A](t), Std[A](t) against the closed form's
# (metrics ns.amplitude.*, pinnpce.analysis.multi_amplitude; target: both within 1 %) and the Sobol indices.
# Its Monte Carlo (50,000 draws x 4 seeds) evaluates the PINN and the closed form through their tensor Chebyshev
# interpolants in (nu, A_0) (validate.mc_evaluation: interpolant; measured, seed 0: the PINN's degrees 16 x 16, 353
# network evaluations, 3.4e-15 max deviation at the check draws): the stage took 1 min 48 s wall, where the network
# at every draw (~0.11 s per draw on the Monte Carlo grid, hard IC series included) was estimated at 5 h 42 min.
# The initial condition depends on A_0: the hard constraint (the paper run's pinn.ic: hard) takes it as a tensor
# Chebyshev series in (xi_1, xi_2) (pinnpce.pinn.initial; one point in nu, on which w_0 does not depend, 24 in A_0).
# The PCE-structured output is 1-D in xi: no PCE output layer (pce_output: 0). The soft initial condition
# (ic: soft, lambda_ic: 10) reached the amplitude mean within 0.30 % but the std only within 11.3 %, growing with t.
# The L-BFGS polish: 3000 iterations and lambda_pde 1000 (the paper run's NS: 1200 and 10). With the hard IC and the
# Fourier embedding the PDE residual is the loss's only term, so lambda_pde only scales it, and with it how early
# torch's L-BFGS stops on its absolute tolerances (tolerance_change 1e-9, tolerance_grad 1e-7): at lambda_pde 10 and
# 3000 iterations allowed it stopped at 1343. nu moves A by only +-0.2 % at t = 1, so the Sobol index of nu needs
# the PINN's dA/dnu to about 1 %. Measured (paper sizes, seed 0, the validate stage's metrics; before -> after):
# total Sobol index of nu at t = 1 / 3 / 5 0.00129 / 0.01229 / 0.03405 -> 0.00151 / 0.01382 / 0.03744 against the
# pick-freeze estimate 0.00160 / 0.01420 / 0.03849 (95 % half-widths 2.4e-5 / 2.1e-4 / 5.6e-4): 12.8 -> 3.6
# half-widths at worst, still outside (ns.sobol.within_ci 0; every other index inside); amplitude mean within
# 0.024 % -> 0.010 % and std within 0.56 % -> 0.22 % of the closed form over t in [0, 5]; PCE std rel L2 max
# 1.40 % -> 0.50 %; training 228 s -> 595 s wall (load ~4). 4000 iterations with the collocation at the Gauss
# nodes only (xi_sampling: nodes) reached 3.1 half-widths in 909 s.
# The smpc stage learns both parameters online (a tensor-grid posterior, pinnpce.smpc.estimation.xi_posterior_nd);
# each true plant starts at its own A_0 (pinnpce.smpc.experiments.builders.amplitude_plant); its paper-verification
# loop takes the closed form at both parameters (nu, A_0) of each node (ns.smpc_verification.*).
# Stages that take one uncertain parameter only (pinnpce.config.xi_space.SINGLE_XI_STAGES) are not part of it.
# Run beside the paper (merged key by key over config/config.yaml):
#   snakemake -j1 --configfile config/config.yaml config/ablations/ns_m2.yaml
run: ns_m2
cases: [ns]
ns:
  pde: {amplitude_range: [0.9, 1.1]}
  quadrature: {max_points: 64}
  pinn: {pce_output: 0, lbfgs_steps: 3000, lambda_pde: 1000.0}
