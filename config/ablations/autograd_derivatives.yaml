# Ablation: nested torch.autograd derivatives (the reference) instead of forward-mode Taylor propagation; results equal to round-off, only the training time differs.
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/autograd_derivatives.yaml
# (merged key by key over config/config.yaml; only pinn.derivatives changes).
run: autograd_derivatives
burgers:
  pinn: {derivatives: autograd}
kdv:
  pinn: {derivatives: autograd}
ns:
  pinn: {derivatives: autograd}
