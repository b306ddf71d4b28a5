# <case>.reference: the high-fidelity solver behind reference.h5, the decay check and Monte Carlo
# validation (pinnpce.solvers.reference_solution, settings pinnpce.solvers.ReferenceSettings).
# null nx/dt = the case's own ReferenceResolution (src/pinnpce/pdes/<case>.py).
# ($schema lets snakemake.utils.validate or an editor read this file on its own; pinnpce.config
# strips it before filling defaults.)
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  method:
    type: string
    enum: [auto, closed_form, spectral, fd]
    default: auto
    description: >-
      auto = the closed form where the case has one (ClosedForm - Burgers Cole-Hopf, Taylor-Green),
      else the Fourier pseudo-spectral solver (KdV); spectral = always the spectral solver; fd =
      the paper's upwind/implicit-Euler scheme (first order; cases with the UpwindBurgersForm -
      Burgers); closed_form = exact solution (ClosedForm cases - Burgers, ns)
  nx:
    type: [integer, "null"]
    minimum: 8
    default: null
    description: >-
      solver grid points per space direction (even); rounded up to a multiple of the output grid
      when that costs at most 2x (exact subsampling), otherwise Fourier-interpolated onto it.
      null = the case's reference_resolution (burgers 512, kdv 256, ns 32)
  dt:
    type: [number, "null"]
    exclusiveMinimum: 0
    default: null
    description: >-
      solver time step (shortened to land on the output times). null = the case's
      reference_resolution (burgers 0.005, kdv 0.005, ns 0.01)
  scheme:
    type: string
    enum: [etdrk4, ifrk4]
    default: etdrk4
    description: time stepping of the spectral solvers (ETDRK4 with full-circle contour, or integrating-factor RK4)
  picard_iterations:
    type: integer
    minimum: 1
    default: 1
    description: Picard iterations per implicit-Euler step of the fd method (1 = linearised implicit Euler)
  chunk:
    type: integer
    minimum: 1
    default: 64
    description: parameter samples solved together in one batched call (memory bound)
additionalProperties: false
