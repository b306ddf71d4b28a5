# Ablation: the paper's nodes-only training (collocation xi only at the N_s Gauss nodes) instead of xi drawn over the whole support.
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/xi_nodes_only.yaml
# (merged key by key over config/config.yaml; only pinn.xi_sampling changes).
run: xi_nodes_only
burgers:
  pinn: {xi_sampling: nodes}
kdv:
  pinn: {xi_sampling: nodes}
ns:
  pinn: {xi_sampling: nodes}
