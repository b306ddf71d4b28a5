# <case>.quadrature: the Gauss rule whose nodes the PINN is evaluated at (eq. projection).
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  family:
    type: string
    enum: [legendre, hermite]
    default: legendre
    description: polynomial family of the standard variable (legendre for xi ~ U[-1,1], hermite for N(0,1))
  n_nodes:
    type: integer
    minimum: 1
    default: 5
    description: N_s, number of Gauss nodes (exact to polynomial degree 2 N_s - 1)
additionalProperties: false
