# <case>.pce: the polynomial-chaos truncation (total degree P); projection uses quadrature.n_nodes.
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  order:
    type: integer
    minimum: 0
    default: 3
    description: P, total degree of the expansion; N_P = C(M + P, P) terms; needs 2P <= 2 N_s - 1
  index_set:
    type: string
    enum: [total_degree, hyperbolic]
    description: "the multi-index set of the expansion in M dimensions: total_degree = A_{M,P} = {alpha : |alpha| <=
      P}, N_P = C(M + P, P); hyperbolic = {alpha : (sum alpha_i^q)^(1/q) <= P} with q = hyperbolic_q
      (pinnpce.pce.hyperbolic_indices). Unset means total_degree (no default: a run that does not set it keeps its
      stage params unchanged)"
  hyperbolic_q:
    type: number
    exclusiveMinimum: 0
    maximum: 1
    description: "index_set: hyperbolic only: q in (0, 1] of the q-norm (q = 1 is the total-degree set)"
additionalProperties: false
