# Ablation: the paper's periodic penalty loss (eq. pinn_8) on raw x instead of the exactly periodic Fourier embedding.
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/bc_penalty.yaml
# (merged key by key over config/config.yaml; only pinn.bc changes).
run: bc_penalty
burgers:
  pinn: {bc: penalty}
kdv:
  pinn: {bc: penalty}
ns:
  pinn: {bc: penalty}
