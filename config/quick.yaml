# Smoke configuration: the whole pipeline at small sizes (every stage runs, every artifact appears) in a few minutes.
# Edit a value and rerun `snakemake -j2`: only the rules reading that section rerun.
seed: 0
device: auto
cases: [burgers, kdv, ns, allen_cahn]

burgers:
  pde: {nu_range: [0.008, 0.012]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 3}
  grid: {nx: 64, nt: 251}
  pinn: {hidden: [32, 32], fourier_modes: 8, n_interior: 1000, n_ic: 60, n_bc: 20, batch_interior: 512, batch_ic: 128, lr: 3.0e-3, steps: 600, lm_steps: 0, lbfgs_steps: 1000, lbfgs_batch: 8192, val_nx: 32, val_every: 200}
  reference: {}
  decay: {}
  validate: {mc_samples: 1000, mc_seeds: 3, mc_stride: {t: 25, x: 4}, times: [1, 3, 5]}
  # smoke size: horizon 25 (paper 100) over t in [0, 3.04] (the report times), 8 true plants, the sweep without fourier 16
  smpc: {horizon: 25, n_steps: 152, n_true: 8, chance: {epsilon_p: measured, delta_sweep: [0.05, 0.2]},
         actuators: {sweep: [{kind: uniform}, {kind: fourier, count: 4}]}}
  baseline: {mc_samples: 2000, timed_updates: 2, sample_counts: [100, 500]}

kdv:
  # smoke size: L-BFGS polish capped at 400 iterations (validation rel. L2 0.011 against 0.009 at 1500, at 33 s of training CPU against 56 s)
  pde: {nu_range: [0.8, 1.2]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 2}
  grid: {nx: 64, nt: 101}
  pinn: {hidden: [32, 32], activation: silu, fourier_modes: 8, n_interior: 1000, n_ic: 60, n_bc: 20, batch_interior: 512, batch_ic: 128, lr: 3.0e-3, steps: 600, lm_steps: 0, lbfgs_steps: 400, lbfgs_batch: 4096, val_nx: 32, val_every: 200}
  reference: {}
  decay: {}
  validate: {mc_samples: 1000, mc_seeds: 3, reference_mc_samples: 200, reference_mc_seeds: 2, mc_stride: {t: 10, x: 4}, times: [0.5, 1, 2]}
  smpc: {n_true: 8, chance: {epsilon_p: measured, delta_sweep: [0.05, 0.2]}, actuators: {sweep: [{kind: uniform}, {kind: fourier, count: 4}]}}
  baseline: {mc_samples: 2000, timed_updates: 2, sample_counts: [100, 500]}

ns:
  # smoke size: L-BFGS polish capped at 300 iterations (config.yaml: 1200; validation rel. L2 0.007 against 0.0013, at 28 s of training CPU against 52 s)
  pde: {nu_range: [0.008, 0.012]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 3}
  grid: {nx: 16, ny: 16, nt: 51}
  pinn: {hidden: [32, 32], fourier_modes: 2, n_interior: 1000, n_ic: 60, n_bc: 20, batch_interior: 256, batch_ic: 128, lr: 3.0e-3, steps: 1000, lbfgs_steps: 300, val_nx: 16, val_nt: 11, val_every: 250}
  reference: {}
  decay: {}
  validate: {mc_samples: 1000, mc_seeds: 3, mc_stride: {t: 5, x: 2, y: 2}, times: [1, 3, 5]}
  smpc: {n_true: 8, chance: {enabled: true, epsilon_p: measured, delta_sweep: [0.05, 0.2]}}
  baseline: {mc_samples: 2000, timed_updates: 2, sample_counts: [100, 500]}

allen_cahn:  # the extra case at smoke size (SMPC: 5 updates over t in [0, 0.5], horizon 5, 10 SQP iterations at most, the chance constraint on: off in config.yaml, where its loops would take ~1.8 h of CPU)
  pde: {eps_range: [0.002, 0.006]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 3}
  grid: {nx: 64, nt: 251}
  pinn: {hidden: [32, 32], ic: soft, fourier_modes: 8, n_interior: 1000, n_ic: 60, n_bc: 20, batch_interior: 512, batch_ic: 128, lr: 3.0e-3, steps: 400, lbfgs_steps: 0, val_nx: 32, val_every: 200}
  reference: {}
  decay: {}
  validate: {mc_samples: 1000, mc_seeds: 3, reference_mc_samples: 100, reference_mc_seeds: 2, mc_stride: {t: 25, x: 4}, times: [1, 3, 5]}
  smpc: {horizon: 5, n_steps: 25, tol: 1.0e-7, max_iter: 10, report_times: [0.1, 0.25, 0.4], n_true: 8, chance: {enabled: true, epsilon_p: measured, delta_sweep: [0.05, 0.2]}}
  baseline: {mc_samples: 500, timed_updates: 2, sample_counts: [100]}
