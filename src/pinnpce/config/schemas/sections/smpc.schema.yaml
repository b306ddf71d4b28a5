# <case>.smpc: the PINN-PCE SMPC closed loop (pinnpce.stages.smpc, settings
# pinnpce.smpc.experiments.settings.SMPCSettings). Defaults below are generic; the paper's per-case values
# (horizon, update_every, input weight, bounds, chance constraint, report times) are in
# config/config.yaml. horizon and input_weight have no generic value: every case sets them.
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
required: [horizon, input_weight]
properties:
  controller:
    type: string
    enum: [auto, qp, gradient]
    default: auto
    description: "update solver: qp (cvxpy QP/SOCP, affine maps such as the NS amplitude), gradient (scipy L-BFGS-B, SLSQP with chance constraints), auto = qp where the map is affine"
  qp_solver:
    type: string
    enum: [CLARABEL, OSQP, SCS, dense]
    default: dense
    description: "solver of the QP controller: a cvxpy solver (OSQP cannot take the tightened cone constraint), or dense: the condensed problem (K = N_c m free moves) in numpy, by the primal active-set method of pinnpce.smpc.control.box_qp with input bounds only, and with a chance constraint by SQP passes over the warm-started dual active-set method of pinnpce.smpc.control.active_set_qp (exact in one pass for the linear pce rows, an infeasible QP solved in the soft form with slack_penalty and counted); the Monte Carlo baseline uses the same solver"
  qp_backend:
    type: string
    enum: [daqp, active_set]
    default: daqp
    description: "solver of the condensed QPs with chance rows (the SQP subproblems of the gradient controller's sqp for Burgers, KdV, Allen-Cahn, the qp_solver dense chance-constrained route of NS, and the soft-form QP where one is infeasible): daqp (the C dual active-set solver DAQP, Arnstrom, Bemporad, Axehill, IEEE TAC 2022, pinnpce.smpc.control.daqp_qp, warm-started from the previous working set) or active_set (the own pure-Python Goldfarb-Idnani method of pinnpce.smpc.control.active_set_qp); the same minimiser to round-off, the infeasible and iteration-limit cases taking the soft form either way; the bound-only dense route keeps the primal method of pinnpce.smpc.control.box_qp, faster there (NS: 14 us against DAQP's 32 us per QP)"
  row_screening:
    type: [number, "null"]
    minimum: 0
    default: 0.03
    description: "tau of the chance-row screening of the gradient controller's sqp (pinnpce.smpc.control.row_screening): each SQP iteration forms the Jacobian and QP rows only of the tightened chance rows with g > -tau at the point, those kept before in the same update and those of the warm working set (the discretized map, Allen-Cahn and the actuator sweep's Fourier actuators: its batched adjoint then carries fewer cotangents, paper config 64 -> 25.5 ms CPU per constrained update, plans equal to 3e-14; the shift map's rows are not screened, no faster there); every trial point still evaluates all rows exactly, a failed line search or an accepted step that violates a screened-out row re-solves the QP at the same point with those rows, and the update stops only with every screened-out row at g <= -tau, so the result is a KKT point of the full problem (pinnpce.smpc.control.sqp.sqp_solve); 0 or null = off, every row linearised"
  horizon:
    type: integer
    minimum: 1
    description: prediction horizon N in control steps (paper, config.yaml - Burgers 100, KdV 20, NS 15); shortened where the surrogate's time grid ends
  control_moves:
    type: [integer, "null"]
    minimum: 1
    default: null
    description: free moves N_c of move blocking, v_i = theta_min(i, N_c-1) (null = N, no blocking; paper NS 5)
  update_every:
    type: integer
    minimum: 1
    default: 1
    description: control steps between re-solves; the first ones of each plan are applied (paper, config.yaml - Burgers 4, KdV 5, NS 1)
  n_steps:
    type: [integer, "null"]
    minimum: 1
    default: null
    description: closed-loop steps K (null = nt - 1 of the fields grid; the control step is the grid spacing)
  input_weight:
    type: number
    minimum: 0
    description: input penalty R = lambda (paper, config.yaml - 0.01 Burgers and KdV, 0.005 NS)
  rho:
    type: number
    minimum: 0
    default: 0.0
    description: extra variance penalty of eq. NS_SMPC_cost, cost E||z - r||^2 + rho tr(Sigma) (paper 0.2 NS, 0 Burgers and KdV)
  input_bounds:
    type: [array, "null"]
    items: {type: number}
    minItems: 2
    maxItems: 2
    default: null
    description: "[lower, upper] bound of the input (null = unbounded, the paper's Burgers, which states none; paper KdV [-5, 5], NS [-0.1, 0.1])"
  report_times:
    type: [array, "null"]
    items: {type: number, minimum: 0}
    default: null
    description: "times of the per-time tracking metrics of a field state and of the control figures' insets (null = none: whole-run metrics only; paper Burgers 1 2 3, KdV 0.5 1 1.5)"
  amplitude_scheme:
    type: string
    enum: [exact, euler]
    default: exact
    description: NS predictor step of eq. NS_amplitude (exact zero-order hold, or the forward Euler of the paper's KdV text)
  input_penalty:
    type: string
    enum: [per_step, per_move]
    default: per_step
    description: "QP controller: charge R at every horizon step (eq. NS_SMPC_cost as written) or once per free move"
  state_norm:
    type: string
    enum: [sum, mean]
    default: sum
    description: "Burgers/KdV: ||u - u_ref||^2 as the sum over the x grid (the paper's state vector z) or the grid mean"
  plant_substeps:
    type: integer
    minimum: 1
    default: 4
    description: spectral plant solver steps per control step (Burgers, KdV)
  n_true:
    type: integer
    minimum: 1
    default: 64
    description: true xi draws the plant is simulated at (closed-loop statistics, violation rates)
  slack_penalty:
    type: number
    exclusiveMinimum: 0
    default: 10000.0
    description: "exact-penalty weight rho of the slacks of the softened chance constraints: the QP controller's slacks (cvxpy), and the soft QP the dense active-set and SQP updates solve where a QP is infeasible (pinnpce.smpc.control.active_set_qp)"
  max_iter:
    type: integer
    minimum: 1
    default: 200
    description: optimizer iterations per update (gradient controller)
  tol:
    type: number
    exclusiveMinimum: 0
    default: 1.0e-10
    description: "ftol of the gradient controller (relative reduction of J; optimizer newton: stop when the Newton model predicts a reduction below tol * max(|J|, 1)); KdV with 16 actuators: 1e-10 -> 70 cost evaluations per update, 1e-7 -> 40 (same cost to 4 digits), 1e-5 -> 23 (0.05 % worse)"
  optimizer:
    type: string
    enum: [auto, lbfgsb, gauss_newton, newton, box_sqp]
    default: auto
    description: "gradient controller without chance constraints: auto (on the discretized map box_sqp where the solve's inputs N*m <= 200, the Galerkin Hessian's limit GALERKIN_MAX_INPUTS, and the nonlinearity is a reaction (real flux factor: Allen-Cahn 25 x 5), else gauss_newton (Burgers 100 x 4 and 100 x 16, KdV 20 x 4 and 20 x 16, the whole-run open loop); newton for the shift map, lbfgsb otherwise), box_sqp (the discretized map: the SQP of constrained_optimizer sqp with no chance rows, pinnpce.smpc.control.sqp with pinnpce.smpc.control.gauss_newton.FixedHessianBoxModel: each iteration a box QP of a fixed Hessian, the Galerkin Gauss-Newton Hessian of the linearisation about the update's first rollout for N*m <= 200, else the linear part's, with the exact gradient by one adjoint, l1-merit line search, max_iter iterations, stop when the predicted decrease is below tol x max(|J|, 1); no tangent rollouts; Allen-Cahn paper config, chance off: 2.80-3.07 -> 2.20-2.50 s CPU per plant loop, benchmarks/plant_loop_cost.py --cases allen_cahn --unconstrained, load 15; KdV 4 Fourier actuators: slower and tracking 0.17 % worse, hence not auto there; Burgers 16 actuators with the linear-part Hessian about 4x the CPU of gauss_newton), lbfgsb (scipy L-BFGS-B, exact gradient), gauss_newton (bounded Gauss-Newton / real-time iteration for the discretized map: exact tangent and adjoint rollouts, CG on the Gauss-Newton model preconditioned by the exact Hessian of the map's linear part, projected Armijo line search; warm-started from the shifted plan; compare with benchmarks/smpc_bench.py --actuators fourier:16 --optimizers gauss_newton lbfgsb) or newton (the shift map of the uniform input: projected Newton on its exact separable cost, exact Hessian (where that is not positive definite, with the translation curvature clipped at 0), box-QP steps for input bounds, Armijo line search, warm-started from the shifted plan; paper config 2 evaluations per update instead of 4 (Burgers) and 17 (KdV) for lbfgsb, closed-loop cost within 2e-6; compare with benchmarks/smpc_bench.py --optimizers newton lbfgsb). With chance constraints constrained_optimizer is used"
  constrained_optimizer:
    type: string
    enum: [sqp, slsqp]
    default: sqp
    description: "gradient controller with chance constraints: sqp (pinnpce.smpc.control.sqp: sequential quadratic programming, each iteration the Gauss-Newton QP of the cost with the tightened chance rows linearised by their exact Jacobian (shift map: its Gauss-Newton Hessian; discretized map: one batched tangent rollout), solved by the warm-started dual active-set method of pinnpce.smpc.control.active_set_qp, l1-merit line search, max_iter iterations, stop when the predicted merit decrease is below tol x max(|J|, 1); a linearisation no input satisfies is solved in the soft form with slack_penalty and counted, status softened) or slsqp (scipy SLSQP, exact constraint Jacobians, ftol = tol; the reference the tests compare sqp with)"
  gn_max_iter:
    type: integer
    minimum: 1
    default: 4
    description: "optimizer gauss_newton: Gauss-Newton iterations per update at most (it stops earlier when one reduces J by less than gn_tol)"
  gn_cg_iter:
    type: integer
    minimum: 1
    default: 4
    description: "optimizer gauss_newton: conjugate-gradient Hessian-vector products per Gauss-Newton iteration (each one tangent plus one adjoint rollout)"
  gn_tol:
    type: number
    minimum: 0
    default: 1.0e-2
    description: "optimizer gauss_newton: stop when an iteration reduces J by less than gn_tol * J (Burgers, 16 Fourier actuators, quick grid: 1e-3 -> 2 iterations per update, 1e-2 -> 1, closed-loop cost +0.01 %)"
  open_loop:
    type: boolean
    default: true
    description: also solve the best open-loop input sequence over the whole run (cost comparison)
  map:
    type: string
    enum: [auto, surrogate, discretized]
    default: auto
    description: "prediction map: surrogate (PINN-PCE; Burgers/KdV the exact shift map of the uniform input, NS the amplitude ODE superposed on the PINN-PCE amplitude), discretized (Burgers/KdV: the PDE stepped pseudo-spectrally at each node from the PINN-PCE node states at t = 0, any actuators; NS: the amplitude ODE stepped from the PINN-PCE node amplitudes, re-anchored to the state estimate at every update of the measured loop, xi still learned through the PINN-PCE amplitude); auto = surrogate for the uniform actuator, except NS with feedback: measured (discretized)"
  map_substeps:
    type: integer
    minimum: 1
    default: 1
    description: IF-RK4 steps per control step of the discretized map
  map_scheme:
    type: string
    enum: [ifrk4, euler]
    default: ifrk4
    description: "discretized map time step: ifrk4 (integrating-factor RK4, stable) or euler (the paper's forward Euler; unstable for KdV dispersion, fidelity comparisons only)"
  actuators:
    type: object
    default: {}
    description: "the distributed-actuation sweep of the actuator_sweep rule (Burgers/KdV; pinnpce.stages.actuator_sweep): one measured-state closed loop per actuator set beside its best open-loop bound; the smpc rule's own loops use smpc.loop_actuators (default the paper's uniform input), so an edit here reruns only the sweep and what draws it"
    properties:
      sweep:
        type: array
        default: []
        description: "actuator sets, each {kind: uniform (the paper's U(t)) | fourier (the first count real Fourier modes) | bumps (count periodic Gaussians), count}; counts distinct (metrics <case>.actuators.m<count>.*); [] = no sweep (config.yaml: Burgers and KdV uniform, fourier 4, fourier 16)"
        items:
          type: object
          required: [kind]
          properties:
            kind: {type: string, enum: [uniform, fourier, bumps], description: actuator family}
            count: {type: integer, minimum: 1, default: 1, description: "number of actuators m (uniform: 1)"}
          additionalProperties: false
      width:
        type: [number, "null"]
        exclusiveMinimum: 0
        default: null
        description: bump width (null = L/(2 count))
      n_true:
        type: integer
        minimum: 1
        default: 4
        description: "true-xi plants of each sweep loop besides the N_s Gauss-node plants (the sweep's tracking metrics are E over the node plants, so the true plants only add timing samples; smpc.n_true is not used: 64 true plants made the paper-config Burgers sweep take hours)"
    additionalProperties: false
  loop_actuators:
    type: object
    default: {}
    description: "how the input of the smpc rule's own loops (and of the baseline) enters a field state: the paper's uniform U(t) by default; a case whose reference needs shaped actuation (allen_cahn: fourier 5) names its set here (non-uniform sets need the discretized map, which map: auto then picks); the distributed-actuation sweep is smpc.actuators"
    properties:
      kind: {type: string, enum: [uniform, fourier, bumps], default: uniform, description: "actuator family: uniform (the paper's U(t)), fourier (the first count real Fourier modes), bumps (count periodic Gaussians)"}
      count: {type: integer, minimum: 1, default: 1, description: "number of actuators m (uniform: 1)"}
      width:
        type: [number, "null"]
        exclusiveMinimum: 0
        default: null
        description: bump width (null = L/(2 count))
    additionalProperties: false
  verification:
    type: boolean
    default: true
    description: also run the SMPC with the closed-form node states (NS Taylor-Green, Burgers Cole-Hopf) and write <case>.smpc_verification.* metrics, the paper's independent verification calculation
  feedback:
    type: string
    enum: [none, measured]
    default: measured
    description: "measured (default): Algorithm alg:pinn_pce_smpc's 'measure or estimate the new state': one closed loop per plant of the batch (the n_true true-xi draws and the N_s Gauss-node plants), each measured at every update (smpc.measurement), its state estimated and, with measurement.learning, its xi learned online; none: the paper-verification loop (node states advanced by the surrogate, one input sequence for every plant; the smpc_verification metrics always use it)"
  measurement:
    type: object
    default: {}
    description: "sensors, noise and state estimate of the measured-state loop (smpc.feedback: measured; pinnpce.smpc.estimation.measurement, pinnpce.smpc.loops.loop)"
    properties:
      sensors:
        type: string
        enum: [full, points]
        default: full
        description: "full: the whole state on the output grid (Burgers/KdV u at every x; NS the velocity field (u, v) on the (x, y) grid, projected on the Taylor-Green mode: the amplitude); points: point sensors at positions (1D cases)"
      positions:
        type: [array, "null"]
        items: {type: number}
        minItems: 1
        default: null
        description: "x of the point sensors (sensors: points), each inside the domain [0, L]"
      interpolation:
        type: string
        enum: [linear, nearest]
        default: linear
        description: point sensors read the state linearly interpolated between grid points, or at the nearest one
      noise_std:
        type: [number, "null"]
        exclusiveMinimum: 0
        default: null
        description: "sigma_y > 0 of the additive Gaussian noise on every measured value, in state units (NS: on each velocity value); null = noise_fraction x the RMS of the reference trajectory over the closed loop's times and grid (NS the reference velocity field)"
      noise_fraction:
        type: number
        exclusiveMinimum: 0
        default: 0.01
        description: sigma_y as a fraction of the reference's RMS when noise_std is null
      estimate:
        type: string
        enum: [auto, measured, blend, offset]
        default: auto
        description: "state estimate from each measurement (pinnpce.smpc.estimation.measurement.estimate_state): measured (the measurement itself; full sensors), blend (per value the scalar Kalman update of the surrogate's prediction), offset (point sensors: the prediction corrected by a constant, or correction_modes Fourier modes, fitted to the sensors); auto = offset for Burgers/KdV (full or point sensors), measured for NS (the projected amplitude)"
      correction_modes:
        type: [integer, "null"]
        minimum: 0
        default: null
        description: "estimate offset: Fourier modes K of the fitted correction field (2K + 1 <= the number of sensors; 0 = a constant); null = min(8, (n_y - 1) // 4) for n_y measured values (full state on 256 points: 8 modes, 17 fitted values)"
      learning:
        type: boolean
        default: true
        description: "learn xi online (p(xi | y_0:k) through the PINN-PCE surrogate, pinnpce.smpc.estimation.xi_posterior) and predict with the posterior's N_s-point Gauss rule and orthonormal basis; also runs the same loop without learning for comparison (metrics <case>.smpc_learning.*)"
      model_error_std:
        anyOf:
          - {type: number, minimum: 0}
          - {type: string, enum: [measured]}
        default: measured
        description: "sigma_m of the likelihood, sigma^2 = sigma_y^2 + sigma_m^2 (the surrogate's own error at the sensors): a number in output units, or measured = max over the N_s Gauss nodes, the fields' times and the sensor outputs of |surrogate - reference| (reference.h5, as epsilon_p: measured)"
      grid_points:
        type: integer
        minimum: 32
        default: 256
        description: points of the adaptive grid carrying the posterior of xi
      min_ess:
        type: [number, "null"]
        exclusiveMinimum: 0
        default: null
        description: "an update whose grid weights have an effective sample size below this falls back to the previous posterior (logged, counted); null = 2 N_s"
    additionalProperties: false
  chance:
    type: object
    default: {}
    description: "one chance constraint per case, P[C z <= b] >= 1 - delta at every predicted step (config.yaml: NS A >= 0.905; Burgers u <= 0.2 at x = 0.5, 2.5; KdV u >= -0.15 at x = 2.5, 17.5); enabled needs upper or lower (and sensors for a field state)"
    properties:
      enabled:
        type: boolean
        default: true
        description: run the closed loops with the constraint (tightened and nominal) and report violation rates
      sensors:
        type: [array, "null"]
        items: {type: number}
        default: null
        description: x positions of the pointwise bounds (nearest grid points; 1D cases)
      upper:
        type: [number, "null"]
        default: null
        description: upper bound b of the state at the sensors (NS the amplitude)
      lower:
        type: [number, "null"]
        default: null
        description: lower bound of the state at the sensors (NS the amplitude)
      delta:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.05
        description: risk level delta of every row
      delta_sweep:
        type: array
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        default: [0.01, 0.05, 0.1, 0.2]
        description: "risk levels of the violation-rate-vs-delta sweep: one tightened closed loop per delta (the delta run is reused), the nominal one is delta-independent; written to closed_loop.h5 as deltas, violation_rate, violation_rate_untightened; [] = no sweep"
      quantile:
        type: string
        enum: [gaussian, cantelli, pce]
        default: pce
        description: "back-off m of the tightening C mu + m + ||C|| eps_P <= b (pinnpce.smpc.control.chance_quantile): pce (default) the (1 - delta) quantile of the row's own expansion C (z(xi) - mu) under the measure of xi the moments use (the prior U[-1, 1], or the posterior of the learning loop): exact for rows monotone in xi (certified by Bernstein coefficients), else a 4096-point stratified quantile; gaussian Phi^-1(1 - delta) sqrt(C Sigma C^T) (eq. smpc_chance_tightened; under-covers a response affine in a uniform xi when delta > ~0.08); cantelli sqrt((1 - delta)/delta) sqrt(C Sigma C^T) (one-sided Chebyshev, any distribution, more conservative)"
      epsilon_p:
        anyOf:
          - {type: number, minimum: 0}
          - {type: string, enum: [measured, conformal, budget]}
        default: measured
        description: "surrogate error bound eps_P of eq. smpc_chance_tightened (margin ||C_j|| eps_P): a number in state units for every row; conformal (pinnpce.smpc.experiments.conformal_margin): the risk is split, delta = delta_xi + delta_model (model_risk_fraction), the back-off (and the estimate-noise term) taken at 1 - delta_xi and eps_P,j(t_k) the split-conformal (1 - delta_model) quantile at each time t_k, the ceil((n + 1)(1 - delta_model))-th smallest of the n = calibration_draws scores |C_j (z - z_PCE)(t_k)| / ||C_j||, z the plant simulated with zero input at n prior draws of xi independent of the true plants and of the nodes (seed stream [seed, 0xC0F0]), z_PCE the PINN-PCE expansion at the same xi (shift map: the max over grid translations); for each step P[error <= eps_P,j(t_k)] >= 1 - delta_model for a new plant (exchangeable draws); the measured loop tightens by the max of eps_P(t) over each horizon's times, the paper loop (feedback none) by the max over all times; measured (one per row j, from reference.h5): eps_P,j = max over the N_s Gauss nodes and every time of the fields' grid of |C_j (z_PINN - z_ref)| / ||C_j||, z_PINN the predictor's zero-input node states (Burgers/KdV shift map: also max over every grid translation of the error field, as the controlled prediction is a translate of the uncontrolled one; NS: the Taylor-Green amplitude), z_ref the reference solver at the same nodes on the same t/x grid (error if the grids do not share the points); also runs a third constrained loop with eps_P = 0 (metrics _eps0); budget: epsilon_P_rms of validation.h5 (an RMS error over the field, not a pointwise bound)"
      model_risk_fraction:
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.5
        description: "epsilon_p: conformal only: the share f of delta spent on the surrogate error, delta_model = f delta (the conformal level of eps_P), delta_xi = (1 - f) delta (the level of the back-off and of the estimate-noise term); measured and a number spend all of delta on the back-off"
      calibration_draws:
        type: integer
        minimum: 1
        default: 400
        description: "epsilon_p: conformal only: n, the prior draws of xi at which the plant is simulated (zero input, every time of the fields' grid) to calibrate eps_P; the conformal (1 - a) quantile needs n >= (1 - a)/a, a = model_risk_fraction x delta (400: a >= 0.0025, delta >= 0.005 at f = 0.5)"
      conformal_score:
        type: string
        enum: [absolute, increment, corrected]
        default: absolute
        description: "epsilon_p: conformal only: the calibrated score. absolute: |C_j (z - z_PCE)(t_k)| / ||C_j|| per time (the guarantee of pinnpce.smpc.experiments.conformal_margin for the prediction the controller makes); increment: its change over each horizon of the update schedule, max_h |C_j (e(t_k+h) - e(t_k))| (a modelling choice for the measured loop, which corrects its prediction by the state estimate at t_k; assumes an estimate equal to the state and, for the shift map, one translation over a horizon); corrected (measured loop): the closed-loop residual the tightened row sees, (C_j z - C_j zhat - m_j - noise term) / ||C_j|| at every applied step, zhat the loop's corrected prediction, m_j its back-off at 1 - delta, from the calibration_draws plants run through the same loop with eps_P = 0, once per delta; eps_P,j = max(0, max over steps of its split-conformal (1 - delta) quantile) (conformalized quantile regression: P[violation at a step] <= delta for an exchangeable new plant; model_risk_fraction unused; costs calibration_draws closed loops per delta, so set calibration_draws near (1 - delta_min)/delta_min)"
    additionalProperties: false
additionalProperties: false
