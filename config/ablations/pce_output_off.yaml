# Ablation: the plain network (xi an input, plain mean-square residual) instead of the PCE-structured
# output with the balanced Gauss-projected loss (pinn.pce_output: 2, Navier-Stokes only;
# pinnpce.pinn.pce_output). Measured (benchmarks/pinn_bench.py, /work/notes/nsstd.md): std rel L2
# 0.075-0.15 without, 0.03-0.04 with it (target 5e-2).
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/pce_output_off.yaml
ns:
  pinn: {pce_output: 0}
