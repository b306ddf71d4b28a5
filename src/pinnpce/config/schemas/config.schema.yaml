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
    description: "one benchmark; its name is the key and must be registered in pinnpce.pdes.CASES. A subsection left out is {}: it takes its schema's defaults (smpc has required keys: horizon, input_weight)"
    properties:
      pde: {$ref: sections/pde.schema.yaml, default: {}}
      quadrature: {$ref: sections/quadrature.schema.yaml, default: {}}
      pce: {$ref: sections/pce.schema.yaml, default: {}}
      grid: {$ref: sections/grid.schema.yaml, default: {}}
      pinn: {$ref: sections/pinn.schema.yaml, default: {}}
      reference: {$ref: sections/reference.schema.yaml, default: {}}
      decay: {$ref: sections/decay.schema.yaml, default: {}}
      validate: {$ref: sections/validate.schema.yaml, default: {}}
      smpc: {$ref: sections/smpc.schema.yaml, default: {}}
      baseline: {$ref: sections/baseline.schema.yaml, default: {}}
    additionalProperties: false
