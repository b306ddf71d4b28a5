# The Burgers M = 2 ablation (config/ablations/burgers_m2.yaml: nu and the Cole-Hopf constant a) at smoke
# sizes, through the smpc stage with online learning of both parameters, for the end-to-end test
# (tests/workflow/test_m2_quick.py); over the quick config:
#   snakemake -j1 results/runs/burgers_m2_quick/burgers/smpc/metrics.json \
#     --configfile config/quick.yaml config/ablations/burgers_m2_quick.yaml
# 3 x 3 Gauss nodes, order 2 (N_P = 6), a 16 x 16 PINN trained 150 Adam steps, a control step of 0.1 over
# 12 steps, 4 true plants; the paper-verification loop at the closed form of both parameters of each node.
run: burgers_m2_quick
cases: [burgers]
burgers:
  pde: {a_range: [1.9, 2.5]}
  quadrature: {n_nodes: 3, max_points: 64}
  pce: {order: 2}
  grid: {nx: 32, nt: 51}
  pinn: {ic: soft, hidden: [16, 16], fourier_modes: 4, n_interior: 400, n_ic: 40, n_bc: 16, batch_interior: 256, batch_ic: 64, steps: 150, lbfgs_steps: 0, val_nx: 16, val_every: 150}
  validate: {mc_samples: 500, mc_seeds: 2, mc_stride: {t: 10, x: 4}, times: [1, 3]}
  smpc: {horizon: 5, n_steps: 12, update_every: 2, n_true: 4, open_loop: false,
         chance: {epsilon_p: measured, delta_sweep: [0.2]}}
