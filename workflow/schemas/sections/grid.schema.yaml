# <case>.grid: the output grid every field artifact is stored on (pinnpce.pdes.output_grid).
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  nx:
    type: integer
    minimum: 2
    description: points in x, periodic without the endpoint
  ny:
    type: integer
    minimum: 2
    description: points in y (2D cases), periodic without the endpoint
  nt:
    type: integer
    minimum: 2
    description: time points, t = linspace(0, T, nt)
required: [nx, nt]
additionalProperties: false
