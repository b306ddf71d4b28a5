# <case>.grid: the output grid every field artifact is stored on (pinnpce.pdes.output_grid).
# A key left out takes the case's own default (PDECase.default_grid in pinnpce/pdes/<case>.py).
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  nx:
    type: integer
    minimum: 2
    description: points in x, periodic without the endpoint (default the case's default_grid)
  ny:
    type: integer
    minimum: 2
    description: points in y (2D cases only), periodic without the endpoint (default the case's)
  nt:
    type: integer
    minimum: 2
    description: time points, t = linspace(0, T, nt) (default the case's default_grid)
additionalProperties: false
