# <case>.decay: PCE coefficient decay at a refined Gauss rule, PINN beside the reference
# (fig:pce_decay, Assumption assume:pce_regular; stage pinnpce.stages.decay).
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  n_nodes:
    type: integer
    minimum: 2
    default: 15
    description: >-
      N_s of the refined Gauss rule (the paper's 15); the PINN and the reference solver are
      evaluated at its nodes on the output grid; needs 2 max_degree <= 2 n_nodes - 1
  max_degree:
    type: integer
    minimum: 2
    default: 10
    description: highest total degree |alpha| whose coefficient norm is computed (the paper's 10)
  fit_min_degree:
    type: integer
    minimum: 0
    default: 2
    description: the decay fits (algebraic r_fit and geometric) use degrees >= this (paper's |alpha| >= 2)
  noise_floor_factor:
    type: number
    exclusiveMinimum: 1
    default: 2.0
    description: >-
      the PINN noise floor is the first degree where the PINN's norm exceeds this factor times
      the reference's norm (metric <case>.decay.noise_floor_degree)
  components:
    type: [array, "null"]
    items: {type: string}
    minItems: 1
    default: null
    description: field components entering the L2(D) norm (null = all of the case's components)
additionalProperties: false
