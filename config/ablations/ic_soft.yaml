# Ablation: the paper's soft initial condition (penalty L_IC of eq. pinn_7, weight lambda_ic) instead of
# the hard constraint w = w_0 + (t/T) N (pinn.ic: hard, exact at t = 0).
# Run beside the paper: snakemake --configfile config/config.yaml config/ablations/ic_soft.yaml
# (merged key by key over config/config.yaml; only pinn.ic changes).
run: ic_soft
burgers:
  pinn: {ic: soft}
kdv:
  pinn: {ic: soft}
ns:
  pinn: {ic: soft}
