# Every number the paper (Santra et al., cited in docs/ARCHITECTURE.md) reports, kept apart from
# the code that computes the reproduced values (read only by pinnpce.reporting.paper_values).
#
# Layout: one top-level key per metric key of results/tables/metrics.json
# ("<case>.<group>.<metric>", docs/ARCHITECTURE.md contract) -> one claim, or a list of claims when the
# paper states more than one number for the same quantity. A claim has
#   value: a number                  |  range: [low, high]   (both ends as the paper states them)
#   comparison: one of
#     lower_is_better    the reproduction should be <= the paper's value
#     higher_is_better   the reproduction should be >= the paper's value
#     target             a value to match (ratio ~ 1)
#     upper_bound        the paper claims the quantity stays below the value
#     within_range       the paper states a range; the reproduction should fall inside
#   approx: true when the paper writes "~", "about", "approximately", "nearly"
#   description: what the number measures, in the paper's words
#   source: where it is stated (figure label, section label, table label, abstract)
#   note: (optional) how our metric relates to the paper's number where they differ
#   readings: (optional) {label: metric key} - the readings of a number the paper leaves open
#     (a speedup online, end to end, amortised); each is judged like the claim and the
#     comparison names the closest one
#   not_applicable: (optional) why the reproduction has no counterpart; the comparison then
#     shows this reason instead of a value.
# Metric groups: pinn, pce, decay, mc, smpc, mc_smpc (stage metrics), scaling (the scaling
# table regenerated from the config), timing (Snakemake benchmark files).

# ---------------------------------------------------------------- tab:scaling_parameters
burgers.scaling.M:
  value: 1
  comparison: target
  description: number of uncertain parameters (viscosity nu ~ U[0.008, 0.012])
  source: tab:scaling_parameters
burgers.scaling.P:
  value: 3
  comparison: target
  description: PCE truncation order (Legendre)
  source: tab:scaling_parameters; sec:case2
burgers.scaling.N_P:
  value: 4
  comparison: target
  description: retained PCE terms N_P = C(M+P, P)
  source: tab:scaling_parameters
burgers.scaling.N_s:
  value: 5
  comparison: target
  description: Gauss-Legendre quadrature nodes
  source: tab:scaling_parameters; sec:case2
kdv.scaling.M:
  value: 1
  comparison: target
  description: number of uncertain parameters (dispersion nu ~ U[0.8, 1.2])
  source: tab:scaling_parameters
kdv.scaling.P:
  value: 2
  comparison: target
  description: PCE truncation order (Legendre)
  source: tab:scaling_parameters; sec:case1
kdv.scaling.N_P:
  value: 3
  comparison: target
  description: retained PCE terms N_P = C(M+P, P)
  source: tab:scaling_parameters
kdv.scaling.N_s:
  value: 5
  comparison: target
  description: Gauss-Legendre quadrature nodes
  source: tab:scaling_parameters; sec:case1
ns.scaling.M:
  value: 1
  comparison: target
  description: number of uncertain parameters (nu(xi) = 0.01(1 + 0.2 xi))
  source: sec:case3 text (the table omits Navier-Stokes)
ns.scaling.P:
  value: 3
  comparison: target
  description: PCE truncation order (Legendre)
  source: sec:case3 text
ns.scaling.N_P:
  value: 4
  comparison: target
  description: retained PCE coefficients
  source: sec:case3 text ("giving N_P = 4 retained coefficients")
ns.scaling.N_s:
  value: 5
  comparison: target
  description: Gauss-Legendre quadrature nodes
  source: sec:case3 text

# ---------------------------------------------------------------- Burgers (sec:case2)
burgers.pce.mean_rel_l2_max:
  - value: 5.56e-2
    comparison: lower_is_better
    approx: true
    description: maximum over time of the relative L2 error of the PINN-PCE mean against the
      analytical mean (reached at t = 5 s)
    source: fig:Burgers_analysis caption
  - value: 6.0e-2
    comparison: upper_bound
    description: the relative error stays within 6 % of the analytical solution over the horizon
    source: sec:case2 text after fig:Burgers_analysis
burgers.pce.mean_rel_l2_at_t5:
  value: 5.56e-2
  comparison: lower_is_better
  approx: true
  description: relative L2 error over space of the PINN-PCE mean against the analytical mean at
    t = 5 s, where the paper's maximum is reached
  source: fig:Burgers_analysis caption
burgers.decay.norm_degree_0_lebesgue:
  value: 2.4e-1
  comparison: target
  beside: burgers.decay.norm_degree_0
  description: L2(D) norm of the PCE coefficient at |alpha| = 0 (N_s = 15 Gauss-Legendre)
  source: sec:case2 text before fig:pce_decay
  note: compared in the paper's normalisation (a Legendre basis orthonormal for d xi on
    [-1, 1], = ours x sqrt 2); ours (orthonormal for the probability measure d xi / 2, as
    eq. pce defines) is shown beside it
burgers.decay.norm_degree_10_lebesgue:
  value: 1.9e-6
  comparison: target
  beside: burgers.decay.norm_degree_10
  description: L2(D) norm of the PCE coefficient at |alpha| = 10 (N_s = 15 Gauss-Legendre)
  source: sec:case2 text before fig:pce_decay
  note: compared in the paper's normalisation (= ours x sqrt 2, see norm_degree_0_lebesgue);
    ours beside it
burgers.decay.decades:
  value: 5
  comparison: target
  approx: true
  description: decay of the coefficient norms from |alpha| = 0 to 10, in orders of magnitude
    ("nearly five orders of magnitude")
  source: sec:case2 text before fig:pce_decay
burgers.decay.r_fit:
  value: 6.87
  comparison: target
  approx: true
  description: empirical algebraic decay rate, least-squares log-log fit of the coefficient norms
    against |alpha|+1 on the tail |alpha| >= 2
  source: fig:pce_decay caption; sec:case2 text
burgers.smpc.tracking_rel_error_max:
  value: 4.0e-2
  comparison: upper_bound
  description: relative error |(u - u_ref)/u| of the controlled PINN-PCE mean at t = 1, 2, 3 s
    ("The error remains less than 4 %"); measured where |u_ref| >= 0.1 max|u_ref| (away from
    the zero crossings of u_ref)
  source: sec:case2 text at fig:Burgers_control
burgers.smpc.speedup_online:
  - value: 25
    comparison: higher_is_better
    approx: true
    description: speedup of PINN-PCE SMPC over Monte Carlo SMPC (upwind + implicit Euler
      finite differences, 10 000 samples) for comparable relative errors
    source: sec:case2 text at fig:Burgers_control
    readings: &speedup_readings_burgers
      online: burgers.smpc.speedup_online
      end to end: burgers.smpc.speedup_end_to_end_a
      amortised: burgers.smpc.speedup_amortised_a
    note: the paper does not say whether training time is included. Compared against Monte
      Carlo variant (a) (the paper's per-sample finite differences) in three readings - online
      (median update time ratio), end to end (training + projection + one closed loop against
      one Monte Carlo closed loop) and amortised over the closed loops the reproduction runs
      (definitions in pinnpce.reporting.derived_metrics, the break-even loop count in
      timing.md); the row names the reading that comes closest
  - range: [30, 100]
    comparison: within_range
    description: computational speedup compared to Monte Carlo-based SMPC on KdV and Burgers
    source: sec:intro contribution 3 (the abstract says "a fraction of the computational cost")
    readings: *speedup_readings_burgers
    note: the same three readings against variant (a) as the row above

# ---------------------------------------------------------------- KdV (sec:case1)
kdv.smpc.tracking_error:
  range: [4.0e-4, 7.0e-4]
  comparison: within_range
  description: average tracking error over t in [0.5, 1.5], evaluated at t = 0.5, 1.0, 1.5 s
  source: sec:case1 text before fig:kdv_control
kdv.timing.pipeline_one_loop_seconds:
  value: 550
  comparison: lower_is_better
  approx: true
  description: total execution time of the PINN-PCE-SMPC framework (PINN training, controlled
    PINN training, MPC simulation)
  source: sec:case1 text after fig:kdv_control
  beside: kdv.timing.pipeline_seconds
  note: reproduced as the benchmark wall times of the train and project rules plus the wall time
    of one closed loop (kdv.smpc.loop_seconds_median, the paper's one MPC simulation); beside it
    the sum with the whole smpc rule (every closed loop the stage runs); timings depend on the
    machine (the paper does not state its hardware)
kdv.pinn.train_seconds:
  value: 150
  comparison: lower_is_better
  description: PINN training time
  source: sec:case1 text after fig:kdv_control
kdv.timing.controlled_pinn_train_seconds:
  value: 250
  comparison: lower_is_better
  description: training time of the controlled PINN
  source: sec:case1 text after fig:kdv_control
  not_applicable: the reproduction trains no controlled PINN; the uniform control enters through
    the exact Galilean identity u = s(t) + u~(x - X(t), t) (docs/ARCHITECTURE.md, Controls)
kdv.smpc.loop_seconds_median:
  value: 150
  comparison: lower_is_better
  description: MPC simulation time (closed loop)
  source: sec:case1 text after fig:kdv_control
  beside: kdv.timing.smpc_seconds
  note: reproduced as the wall time of one closed loop (one plant, plant steps included; median
    over the main loop's plants), measured in the smpc stage; beside it the wall time of the
    whole smpc rule, which runs every closed loop of the stage (true-xi and node plants, the
    constrained loops, the delta sweep)
kdv.timing.baseline_seconds:
  value: 14000
  comparison: target
  approx: true
  description: estimated time of a traditional numerical solver with Monte Carlo sampling
    (10 000 samples); an estimate in the paper, not a measurement
  source: sec:case1 text after fig:kdv_control
  note: reproduced from the benchmark wall time of the baseline rule (Monte Carlo SMPC)
kdv.smpc.speedup_end_to_end:
  range: [30, 100]
  comparison: within_range
  description: computational speedup compared to Monte Carlo-based SMPC on KdV and Burgers
    (the KdV timings 14 000 s / 550 s stated in sec:case1 imply about 25)
  source: sec:intro contribution 3
  readings:
    online: kdv.smpc.speedup_online
    end to end: kdv.smpc.speedup_end_to_end_a
    amortised: kdv.smpc.speedup_amortised_a
  note: compared against Monte Carlo variant (a) (spectral solver per sample) end to end and in
    the two other readings (online, amortised over the closed loops the reproduction runs;
    definitions in pinnpce.reporting.derived_metrics); the row names the closest reading

# ---------------------------------------------------------------- Navier-Stokes (sec:case3)
ns.mc.mean_rel:
  value: 2.02e-5
  comparison: lower_is_better
  description: relative PCE-vs-Monte-Carlo discrepancy of the temporal mean over the full
    horizon (5e4 viscosity samples); measures projection accuracy, not the PINN error
  source: sec:case3 text before fig:NS_pce_validation
ns.mc.std_rel:
  value: 1.91e-4
  comparison: lower_is_better
  description: relative PCE-vs-Monte-Carlo discrepancy of the temporal standard deviation over
    the full horizon (5e4 viscosity samples)
  source: sec:case3 text before fig:NS_pce_validation
ns.smpc.rmse_uncontrolled:
  value: 4.51e-2
  comparison: target
  description: amplitude RMSE of the uncontrolled mean trajectory against A_ref
  source: sec:case3 text at fig:NS_control_performance
ns.smpc.rmse_controlled:
  value: 2.04e-4
  comparison: lower_is_better
  description: amplitude RMSE of the controlled mean trajectory against A_ref
  source: sec:case3 text at fig:NS_control_performance
ns.smpc_verification.rmse_controlled:
  value: 2.04e-4
  comparison: lower_is_better
  description: amplitude RMSE of the controlled mean trajectory against A_ref
  source: sec:case3 text at fig:NS_control_performance
  note: the paper-verification variant (smpc.feedback none, node states advanced by the
    surrogate map, exact Taylor-Green node fields, no chance constraint); ns.smpc.rmse_controlled
    is the measured-state loop with online learning of xi (the default), this one is the
    paper's loop with the PINN error removed
ns.smpc_learning.rmse_controlled_no_learning:
  value: 2.04e-4
  comparison: lower_is_better
  description: amplitude RMSE of the controlled mean trajectory against A_ref
  source: sec:case3 text at fig:NS_control_performance
  note: the measured-state loop with the trained PINN, xi not learned (prior Gauss nodes, the
    state estimate re-anchoring the node states); the paper's loop does not read the plant
ns.smpc.control_min:
  value: -0.0434
  comparison: target
  approx: true
  description: minimum of the receding-horizon control input a(t)
  source: sec:case3 text at fig:NS_control_performance
ns.smpc.control_max:
  value: 0.0815
  comparison: target
  approx: true
  description: maximum of the receding-horizon control input a(t)
  source: sec:case3 text at fig:NS_control_performance
ns.smpc.tracking_error_uncontrolled:
  value: 1.06e-2
  comparison: target
  description: integrated expected tracking error without control
  source: sec:case3 text at fig:NS_control_performance
ns.smpc_verification.tracking_error:
  value: 1.90e-4
  comparison: lower_is_better
  description: integrated expected tracking error with control
  source: sec:case3 text at fig:NS_control_performance
  note: the paper-verification variant (smpc.feedback none, exact node fields); in the
    measured-state loop (ns.smpc.tracking_error) every node plant has its own feedback, so
    its expected error is not the paper's open-loop spread over xi
ns.smpc.tracking_error:
  value: 1.90e-4
  comparison: lower_is_better
  description: integrated expected tracking error with control
  source: sec:case3 text at fig:NS_control_performance
ns.smpc.tracking_reduction_pct:
  value: 98.2
  comparison: higher_is_better
  approx: true
  description: reduction of the integrated expected tracking error by the controller, percent
  source: sec:case3 text at fig:NS_control_performance
