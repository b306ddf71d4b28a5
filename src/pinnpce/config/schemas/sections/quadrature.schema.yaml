# <case>.quadrature: the Gauss rule whose nodes the PINN is evaluated at (eq. projection).
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  family:
    type: string
    enum: [legendre, jacobi, hermite, laguerre, lognormal]
    default: legendre
    description: "distribution of the standard variable xi, whose Gauss rule this is; must equal pde.family:
      legendre (xi ~ U[-1,1]), jacobi (Beta on [-1,1], exponents pde.jacobi_alpha/jacobi_beta),
      hermite (xi ~ N(0,1)), laguerre (xi ~ Gamma(pde.laguerre_shape, 1)) or lognormal
      (Gauss-Hermite nodes of xi ~ N(0,1), nu = exp(mu + sigma xi))."
  n_nodes:
    type: integer
    minimum: 1
    default: 5
    description: N_s, number of Gauss nodes (exact to polynomial degree 2 N_s - 1)
  rule:
    type: string
    enum: [tensor, smolyak]
    description: "the rule on R^M, M the number of uncertain parameters (pde: one per <p>_range): tensor = the
      tensor Gauss rule of n_nodes points per dimension (N_s = n_nodes^M), smolyak = the Smolyak sparse rule of
      level, growth and univariate (pinnpce.pce.smolyak_rule). Unset means tensor; the key has no default so that
      a run that does not set it keeps its stage params (and artifacts) unchanged."
  level:
    type: integer
    minimum: 1
    description: "rule: smolyak only: the Smolyak level L >= 1; with growth slow the grid is exact to total degree
      2L - 1, so pce.order P needs L >= P + 1 (checked before any job)"
  growth:
    type: string
    enum: [slow, linear, odd, sequence]
    description: "rule: smolyak only: the univariate growth (pinnpce.pce.sparse_grids; unset: slow, the smallest
      univariate rule exact to degree 2l - 1)"
  univariate:
    type: string
    enum: [gauss, clenshaw_curtis, patterson]
    description: "rule: smolyak only: the univariate rules (unset: gauss, not nested; clenshaw_curtis and patterson
      = Gauss-Patterson / Genz-Keister are nested)"
  max_points:
    type: integer
    minimum: 1
    description: "point budget: a rule with more than max_points nodes (PINN evaluations N_s) is refused before any
      job (tensor: n_nodes^M; smolyak: the number of its merged nodes, pinnpce.pinn.xi_rules.rule_size). Unset: no
      budget"
additionalProperties: false
