# Ablation: the first-order + quasi-Newton optimiser the paper configuration used before
# issue 15 (AdamW with cosine annealing, then an L-BFGS polish on one fixed float32 batch)
# instead of the per-case choice of the paper config (Burgers, KdV: a short AdamW phase then
# Levenberg-Marquardt, pinn.lm_steps, pinnpce.pinn.second_order; NS: a shorter AdamW phase).
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/adam_lbfgs.yaml
# (merged key by key over config/config.yaml; only the optimiser keys change).
# Measured comparison: benchmarks/results/pinn_optimizers.md.
run: adam_lbfgs
burgers:
  pinn: {steps: 3000, lm_steps: 0, lbfgs_steps: 1000, lbfgs_batch: 8192}
kdv:
  pinn: {steps: 2500, lm_steps: 0, lbfgs_steps: 1500, lbfgs_batch: 4096}
ns:
  pinn: {steps: 1500, lm_steps: 0, lbfgs_steps: 1200, lbfgs_batch: 2048}
