# <case>.pce: the polynomial-chaos truncation (total degree P); projection uses quadrature.n_nodes.
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  order:
    type: integer
    minimum: 0
    default: 3
    description: P, total degree of the expansion; N_P = C(M + P, P) terms; needs 2P <= 2 N_s - 1
additionalProperties: false
