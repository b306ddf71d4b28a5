# Variant: Navier-Stokes with the PCE-structured PINN output and the balanced Gauss-projected
# (stochastic-Galerkin) PDE loss (pinn.pce_output: 2; pinnpce.pinn.pce_output). Measured
# (benchmarks/pinn_bench.py, /work/notes/nsstd.md): PINN-PCE std rel. L2 at t = 1, 3, 5 <= 0.040
# (target 5e-2) vs 0.075-0.15 with the default network; mean u, v <= 2.6e-3, p <= 4.0e-3 with the
# default pce_balance 1.5 (two seeds: std max 0.040 / 0.031); pce_balance 2: std 0.032-0.041, mean
# u, v 3.1-3.5e-3, p 8-11e-3 (two seeds).
# The network's chaos is truncated at degree 2 by construction, so the decay check's PINN norms
# vanish above degree 2: its fit starts at degree 0 here (decay.fit_min_degree), the paper's r_fit
# from degree 2 is not defined for this variant.
# Run: snakemake --configfile config/config.yaml config/ablations/ns_pce_output.yaml
ns:
  pinn: {pce_output: 2}
  decay: {fit_min_degree: 0}
