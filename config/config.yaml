# The paper's configuration (Santra et al., PINN-PCE SMPC; docs/ARCHITECTURE.md cites it). Every key is explained in config/README.md.
# Edit a value and rerun `snakemake -j2`: only the rules reading that section rerun.
run: paper   # results/ (an ablation names its own run: results/runs/<run>/, config/README.md)
seed: 0
device: auto
cases: [burgers, kdv, ns, allen_cahn]  # allen_cahn: an extra case (pinnpce/pdes/allen_cahn.py), outside the paper comparison

burgers:
  pde: {nu_range: [0.008, 0.012]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 3}
  grid: {nx: 256, nt: 251}
  pinn: {hidden: [60, 60, 40], activation: tanh, fourier_modes: 16, n_interior: 8000, n_ic: 120, n_bc: 120, batch_interior: 2048, batch_ic: 512, lambda_pde: 10.0, lambda_ic: 3.0, causal_bins: 16, causal_eps: 1.0e+4, optimizer: adamw, lr: 2.0e-3, steps: 400, lm_steps: 400, lm_batch: 512, lm_average: 0.9, val_every: 250}
  reference: {method: auto}   # Cole-Hopf closed form (auto); method: spectral/fd use the case's reference_resolution (nx 512, dt 0.005) unless nx, dt are set
  decay: {}
  validate: {mc_samples: 50000, mc_seeds: 20, mc_stride: {t: 25, x: 16}, times: [1, 3, 5]}
  smpc: {horizon: 100, update_every: 4, input_weight: 0.01, rho: 0.0, report_times: [1.0, 2.0, 3.0], n_true: 64, chance: {sensors: [0.5, 2.5], upper: 0.2, epsilon_p: measured},
         actuators: {sweep: [{kind: uniform}, {kind: fourier, count: 4}, {kind: fourier, count: 16}]}}
  baseline: {mc_samples: 10000, variants: [a, b, c], sample_counts: [100, 1000, 10000]}

kdv:
  pde: {nu_range: [0.8, 1.2]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 2}
  grid: {nx: 256, nt: 101}
  pinn: {hidden: [64, 64, 48], activation: silu, fourier_modes: 16, n_interior: 12000, n_ic: 200, n_bc: 200, batch_interior: 2048, batch_ic: 512, lambda_ic: 50.0, causal_bins: 16, causal_eps: 100.0, optimizer: adamw, lr: 2.0e-3, steps: 1000, lm_steps: 170, lm_batch: 512, lm_average: 0.9, val_every: 250}
  reference: {method: spectral}  # ETDRK4 pseudo-spectral (no closed form) at the case's reference_resolution (nx 256, dt 0.005)
  decay: {}
  validate: {mc_samples: 50000, mc_seeds: 20, reference_mc_samples: 2000, reference_mc_seeds: 5, mc_stride: {t: 10, x: 16}, times: [0.5, 1, 2]}
  smpc: {horizon: 20, update_every: 5, input_weight: 0.01, rho: 0.0, input_bounds: [-5.0, 5.0], report_times: [0.5, 1.0, 1.5], n_true: 64, chance: {sensors: [2.5, 17.5], lower: -0.15, epsilon_p: measured},
         actuators: {sweep: [{kind: uniform}, {kind: fourier, count: 4}, {kind: fourier, count: 16}]}}
  baseline: {mc_samples: 10000, variants: [a, b, c], sample_counts: [100, 1000, 10000]}

ns:
  pde: {nu_range: [0.008, 0.012]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 3}
  grid: {nx: 64, ny: 64, nt: 51}
  pinn: {hidden: [128, 128, 128, 128, 128], activation: tanh, fourier_modes: 2, ic: hard, pce_output: 2, n_interior: 4096, n_ic: 1024, n_bc: 1024, batch_interior: 1024, batch_ic: 512, batch_bc: 1024, lambda_pde: 10.0, optimizer: adamw, lr: 1.0e-3, steps: 300, lbfgs_steps: 1200, lbfgs_batch: 2048, val_nx: 32, val_every: 250}
  reference: {method: auto}   # Taylor-Green closed form (auto); method: spectral uses the case's reference_resolution (nx 32, dt 0.01)
  decay: {}
  validate: {mc_samples: 50000, mc_seeds: 4, mc_stride: {t: 10, x: 16, y: 16}, times: [1, 3, 5]}
  smpc: {horizon: 15, control_moves: 5, update_every: 1, input_weight: 0.005, rho: 0.2, input_bounds: [-0.1, 0.1], n_true: 64, chance: {lower: 0.905, epsilon_p: measured}}
  baseline: {mc_samples: 10000, variants: [a, b], sample_counts: [100, 1000, 10000]}

# Extra case, not in the paper: Allen-Cahn u_t = eps u_xx + u - u^3 + sum_k b_k(x) v_k(t) on [0, 2), eps ~ U[0.002, 0.006]
# (the Allen-Cahn PINN benchmark of Raissi et al. / Wight & Zhao, time-rescaled, with an uncertain eps: see the module docstring).
# No paper values: the tables list it in metrics.json and the scaling/timing tables, not in the paper comparison.
allen_cahn:
  pde: {eps_range: [0.002, 0.006]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 3}   # Legendre coefficient norms of u(t = 5) fall ~7x per degree (order 4: ~5e-4 of the mean)
  grid: {nx: 256, nt: 251}
  pinn: {hidden: [64, 64, 48], activation: tanh, ic: soft, fourier_modes: 16, n_interior: 8000, n_ic: 200, n_bc: 120, batch_interior: 2048, batch_ic: 512, lambda_pde: 10.0, lambda_ic: 10.0, causal_bins: 16, causal_eps: 100.0, optimizer: adamw, lr: 2.0e-3, steps: 3000, lbfgs_steps: 1000, lbfgs_batch: 8192, val_every: 250}
  reference: {method: spectral}  # ETDRK4 pseudo-spectral at the case's reference_resolution (nx 512, dt 0.005)
  decay: {}
  validate: {mc_samples: 50000, mc_seeds: 20, reference_mc_samples: 2000, reference_mc_seeds: 5, mc_stride: {t: 25, x: 16}, times: [1, 3, 5]}
  smpc: {horizon: 25, update_every: 5, input_weight: 0.01, rho: 0.0, input_bounds: [-3.0, 3.0], loop_actuators: {kind: fourier, count: 5}, tol: 1.0e-7, max_iter: 50, report_times: [1.0, 2.5, 4.0], n_true: 64,
         # chance constraint off in the paper run, on in config/quick.yaml: the SQP update (smpc.constrained_optimizer: sqp, pinnpce.smpc.control.sqp) on the discretized map, exact nodes nx 256, horizon 25, 5 Fourier actuators, with the Galerkin Gauss-Newton Hessian of the linearisation about each update's first rollout and the chance-row screening (smpc.row_screening 0.03: about 6 of the 25 rows' gradients per update instead of 79): measured median 25.4-26.0 ms CPU per update over 30 updates (63-65 ms unscreened; load 2, one pinned core of the 2-core machine; benchmarks/constrained_update_bench.py --targets allen_cahn --new-only --repeats 1 --max-updates 30), 1.85 s CPU per plant's constrained loop (benchmarks/plant_loop_cost.py --cases allen_cahn --plants 2; 3.6-3.9 s unscreened), and this case's constrained loops are 384 (64 true plants x 6 loops: tightened, untightened, tightened_eps0 and the delta sweep's 0.01, 0.1, 0.2): ~12 min of CPU more, beyond the 4-minute smpc job; enabled: true runs it
         chance: {enabled: false, sensors: [1.0], upper: 0.65, epsilon_p: measured}}
  baseline: {mc_samples: 10000, variants: [a], sample_counts: [100, 1000, 10000]}  # b, c need the shift map of a uniform input; Fourier actuators use the discretized map
