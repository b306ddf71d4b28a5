# <case>.validate: PINN vs reference, PCE vs Monte Carlo, and the error budget of
# Theorem lem:pce_truncation (stage pinnpce.stages.validate).
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  mc_samples:
    type: integer
    minimum: 2
    default: 50000
    description: Monte Carlo samples of xi per run for the PINN (the paper's 5e4); with M > 1 also the N of the pick-freeze Sobol estimate of the closed form (N (M + 2) evaluations, metrics <case>.sobol.*)
  mc_seeds:
    type: integer
    minimum: 1
    default: 20
    description: independent Monte Carlo runs (seeds seed..seed+mc_seeds-1) giving the spread (MC noise)
  reference_mc_samples:
    type: [integer, "null"]
    minimum: 2
    default: null
    description: Monte Carlo samples per run of the reference solver (null = mc_samples)
  reference_mc_seeds:
    type: [integer, "null"]
    minimum: 1
    default: null
    description: Monte Carlo runs of the reference solver (null = mc_seeds)
  mc_chunk:
    type: integer
    minimum: 1
    default: 2000
    description: samples evaluated per vectorised call (memory ~ mc_chunk x points of the MC grid)
  mc_evaluation:
    type: string
    enum: [interpolant, direct]
    default: interpolant
    description: >-
      how the Monte Carlo runs evaluate each model at the draws of xi. interpolant: its
      Chebyshev interpolant in xi on the support of a bounded xi (Legendre, Jacobi), at the
      first degree 16, 32, 64, ... whose last coefficients and whose deviation from the model
      at 64 independent draws are below 1e-12 of the largest (metrics
      <case>.validate.mc_<model>_interpolation_degree / _deviation); a model that does not
      converge by degree 256, or an unbounded xi, is evaluated directly. direct: every draw
      evaluated by the model itself (the network, the solver, the closed form). Both use
      the same draws of xi, so the Monte Carlo statistics agree to rounding. With M > 1
      uncertain parameters (all bounded) the same for the PINN and the closed form through
      the tensor Chebyshev interpolant in (xi_1..xi_M): degrees 8, 16, 32, ... per axis, each
      doubled while the last coefficients along it exceed 1e-12 of the largest, then the
      same check at 64 independent draws (metrics <case>.validate.mc_<model>_interpolated,
      _interpolation_degree, _interpolation_degree_<parameter>, _interpolation_deviation,
      _interpolation_points), within mc_interpolation_max_points nodes, else direct.
  mc_interpolation_max_points:
    type: integer
    minimum: 1
    default: 4225
    description: >-
      with M > 1 uncertain parameters, the most tensor nodes prod_k (N_k + 1) (model
      evaluations) of a Monte Carlo interpolant (mc_evaluation: interpolant); a model that
      needs more is evaluated directly at every draw (metric
      <case>.validate.mc_<model>_interpolated 0). 4225 = 65^2: degree 64 in both axes of M = 2,
      the size of the budget pinn.initial.MAX_IC_XI_NODES = 4096 of the hard initial condition.
      Not read for M = 1
  mc_stride:
    type: object
    properties:
      t: {type: integer, minimum: 1, description: every t-th output time (T always kept)}
      x: {type: integer, minimum: 1, description: every x-th point in x (must divide nx)}
      y: {type: integer, minimum: 1, description: every y-th point in y (must divide ny)}
    additionalProperties: false
    default: {t: 5, x: 4, y: 4}
    description: the Monte Carlo comparison grid, a strided subset of the output grid
  times:
    type: [array, "null"]
    items: {type: number, minimum: 0}
    default: null
    description: >-
      times at which the PINN-PCE mean/std errors are also reported (nearest output time;
      metrics <case>.pce.mean_rel_l2_at_t<time>); null reports only the max over time
  components:
    type: [array, "null"]
    items: {type: string}
    minItems: 1
    default: null
    description: field components entering every error norm (null = all of the case's components)
  mc_components:
    type: [array, "null"]
    items: {type: string}
    minItems: 1
    default: null
    description: >-
      components of the Monte Carlo comparison (null = all but the pressure p, whose gauge
      costs a 32^d PINN evaluation per sample and time; Taylor-Green compares the amplitude of u, v)
  std_floor:
    type: number
    minimum: 0
    exclusiveMaximum: 1
    default: 0.01
    description: >-
      pce.std_rel_l2_max skips times where the reference std norm is at most this fraction of
      its maximum over time (relative error of a near-zero std, e.g. at a deterministic t = 0)
  fine_nodes:
    type: integer
    minimum: 2
    default: 15
    description: >-
      Gauss rule standing in for the integral over Xi: exact coefficients of the reference,
      the measured L2(D x Xi) and L1 errors, and the independent validation points of E_p
  max_degree:
    type: integer
    minimum: 1
    default: 10
    description: degrees 0..max_degree of the reference's coefficients (truncation tail, C_r); <= fine_nodes - 1
  fit_min_degree:
    type: integer
    minimum: 0
    default: 2
    description: the fitted rate r of the truncation term uses degrees >= this
  quadrature_sweep:
    type: array
    items: {type: integer, minimum: 1}
    minItems: 2
    default: [2, 3, 4, 5, 6, 7, 8]
    description: Gauss sizes N_s of the refinement giving C_quad and kappa (the configured N_s is added)
additionalProperties: false
