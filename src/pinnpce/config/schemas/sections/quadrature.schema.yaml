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
additionalProperties: false
