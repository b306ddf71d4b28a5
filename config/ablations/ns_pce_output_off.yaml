# Ablation: Navier-Stokes with the plain parametric network (xi as an input, pinn.pce_output: 0)
# instead of the PCE-structured output with the balanced Gauss-projected (stochastic-Galerkin)
# PDE loss (pinn.pce_output: 2; pinnpce.pinn.pce_output), the default for ns.
# Measured (benchmarks/pinn_bench.py, 1 thread, ic: hard for both): PINN-PCE std rel. L2 at
# t = 1, 3, 5 0.075-0.15 with the plain network vs <= 0.040 with pce_output 2 (target 5e-2;
# two seeds: 0.040 / 0.031); mean u, v <= 8.0e-4, p <= 1.5e-3 plain vs u, v <= 2.6e-3,
# p <= 4.0e-3 with pce_output 2 (targets 5e-3 / 2e-2 met by both).
# With pce_output 2 the network is exactly degree 2 in xi, so the decay stage fits its PINN
# norms on degrees 1..2 (decay.h5 attr pinn_fit_note); with this ablation it uses the
# configured decay.fit_min_degree..max_degree as for the other cases.
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/ns_pce_output_off.yaml
run: ns_pce_output_off
ns:
  pinn: {pce_output: 0}
