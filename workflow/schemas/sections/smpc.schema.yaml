# <case>.smpc: the PINN-PCE SMPC closed loop (pinnpce.stages.smpc, settings
# pinnpce.smpc.settings.SMPCSettings). Defaults below are generic; the paper's per-case values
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
    description: "solver of the QP controller: a cvxpy solver (OSQP cannot take the tightened cone constraint), or dense: the condensed problem (K = N_c m free moves) by a numpy active-set method for updates with input bounds only (pinnpce.smpc.box_qp), CLARABEL where a chance constraint is set; the Monte Carlo baseline uses the same solver"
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
    description: weight of the slack of the softened chance constraints in the QP controller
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
    enum: [auto, lbfgsb, gauss_newton, newton]
    default: auto
    description: "gradient controller without chance constraints: auto (gauss_newton for the discretized map, newton for the shift map, lbfgsb otherwise), lbfgsb (scipy L-BFGS-B, exact gradient), gauss_newton (bounded Gauss-Newton / real-time iteration for the discretized map: exact tangent and adjoint rollouts, CG on the Gauss-Newton model preconditioned by the exact Hessian of the map's linear part, projected Armijo line search; warm-started from the shifted plan; compare with benchmarks/smpc_bench.py --actuators fourier:16 --optimizers gauss_newton lbfgsb) or newton (the shift map of the uniform input: projected Newton on its exact separable cost, exact Hessian (where that is not positive definite, with the translation curvature clipped at 0), box-QP steps for input bounds, Armijo line search, warm-started from the shifted plan; paper config 2 evaluations per update instead of 4 (Burgers) and 17 (KdV) for lbfgsb, closed-loop cost within 2e-6; compare with benchmarks/smpc_bench.py --optimizers newton lbfgsb). With chance constraints all use SLSQP"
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
    description: "prediction map: surrogate (PINN-PCE; Burgers/KdV the exact shift map of the uniform input, NS the amplitude ODE superposed on the PINN-PCE amplitude), discretized (the PDE stepped pseudo-spectrally at each node from the PINN-PCE node states at t = 0; any actuators); auto = surrogate for the uniform actuator"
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
    description: "how the input enters Burgers/KdV: kind uniform (the paper's U(t)), fourier (the first count real Fourier modes) or bumps (count periodic Gaussians of width width, default L/(2 count)); non-uniform kinds use the discretized map"
    properties:
      kind: {type: string, enum: [uniform, fourier, bumps], default: uniform, description: actuator family}
      count: {type: integer, minimum: 1, default: 1, description: number of actuators m (ignored for uniform)}
      width: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: bump width (null = L/(2 count))}
    additionalProperties: false
  verification:
    type: boolean
    default: true
    description: also run the SMPC with the closed-form node states (NS Taylor-Green, Burgers Cole-Hopf) and write <case>.smpc_verification.* metrics, the paper's independent verification calculation
  feedback:
    type: string
    enum: [none, measured]
    default: none
    description: "none: the paper's loop (node states advanced by the surrogate, one input sequence for all true draws); measured: also one closed loop per true draw with measured-state offset-free feedback (d = z_meas - mu), metrics <case>.smpc_feedback.*"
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
        enum: [gaussian, cantelli]
        default: gaussian
        description: "back-off factor kappa of the tightening C mu + kappa sqrt(C Sigma C^T) + ||C|| eps_P <= b: gaussian Phi^-1(1 - delta) (eq. smpc_chance_tightened; not conservative for a response affine in a uniform xi when delta > ~0.08), cantelli sqrt((1 - delta)/delta) (one-sided Chebyshev, holds for any distribution, more conservative)"
      epsilon_p:
        anyOf:
          - {type: number, minimum: 0}
          - {type: string, enum: [measured, budget]}
        default: measured
        description: "surrogate error bound eps_P of eq. smpc_chance_tightened (margin ||C_j|| eps_P): a number in state units for every row; measured (one per row j, from reference.h5): eps_P,j = max over the N_s Gauss nodes and every time of the fields' grid of |C_j (z_PINN - z_ref)| / ||C_j||, z_PINN the predictor's zero-input node states (Burgers/KdV shift map: also max over every grid translation of the error field, as the controlled prediction is a translate of the uncontrolled one; NS: the Taylor-Green amplitude), z_ref the reference solver at the same nodes on the same t/x grid (error if the grids do not share the points); also runs a third constrained loop with eps_P = 0 (metrics _eps0); budget: epsilon_P_rms of validation.h5 (an RMS error over the field, not a pointwise bound)"
    additionalProperties: false
additionalProperties: false
