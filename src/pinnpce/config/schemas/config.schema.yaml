# JSON Schema (draft 2020-12) of config/config.yaml; every key is explained in config/README.md.
# Each case section (burgers, kdv, ns, or a case you add) has one sub-schema per stage in
# sections/<section>.schema.yaml, written next to the stage that reads it.
# Validated at Snakefile load and by `pinnpce validate-config FILE` (pinnpce.config.validate_config).
$schema: "https://json-schema.org/draft/2020-12/schema"
description: pinnpce reproduction configuration
type: object
properties:
  run:
    type: string
    default: paper
    description: >-
      the run's name: paper (results/) or an ablation's (results/runs/<run>/); letters,
      digits, '_' and '-' only (pinnpce.config.runs)
  seed:
    type: integer
    minimum: 0
    default: 0
    description: master random seed (PINN init, collocation, Monte Carlo); each stage receives it
  device:
    type: string
    enum: [auto, cpu, cuda]
    default: auto
    description: torch device for training (auto = cuda when present)
  cases:
    type: array
    items: {type: string, pattern: "^[a-z][a-z0-9_]*$"}
    minItems: 1
    uniqueItems: true
    description: the cases to run; each needs a section of the same name and a PDE module
  paper_values:
    type: string
    minLength: 1
    default: config/paper_values.yaml
    description: the paper's reported numbers (read by the tables stage only)
required: [cases]
additionalProperties:
  $ref: "#/$defs/case"
$defs:
  case:
    type: object
    description: one benchmark; its name is the key and must be registered in pinnpce.pdes.CASES
    properties:
      pde: {$ref: sections/pde.schema.yaml}
      quadrature: {$ref: sections/quadrature.schema.yaml}
      pce: {$ref: sections/pce.schema.yaml}
      grid: {$ref: sections/grid.schema.yaml}
      pinn: {$ref: sections/pinn.schema.yaml}
      reference: {$ref: sections/reference.schema.yaml}
      decay: {$ref: sections/decay.schema.yaml}
      validate: {$ref: sections/validate.schema.yaml}
      smpc: {$ref: sections/smpc.schema.yaml}
      baseline: {$ref: sections/baseline.schema.yaml}
    required: [pde, quadrature, pce, grid, pinn, reference, decay, validate, smpc, baseline]
    additionalProperties: false
