# <case>.pde: overrides of the case's defaults (the paper's values live in pinnpce/pdes/<case>.py).
# A key left out keeps the case's paper value. A case you add with new fields adds them here.
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  nu_range:
    type: array
    items: {type: number}
    minItems: 2
    maxItems: 2
    description: support [low, high] of the uniform uncertain parameter (viscosity; KdV dispersion scale)
  family:
    type: string
    enum: [legendre, hermite]
    description: distribution of the standard variable xi (must equal quadrature.family)
  L:
    type: number
    exclusiveMinimum: 0
    description: periodic domain length (1D cases)
  T:
    type: number
    exclusiveMinimum: 0
    description: final time of the uncontrolled forward problem
  speeds:
    type: array
    items: {type: number, exclusiveMinimum: 0}
    minItems: 1
    description: KdV soliton speeds of the initial condition
additionalProperties: false
