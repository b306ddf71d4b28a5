# <case>.baseline: the Monte Carlo SMPC baseline (pinnpce.stages.baseline): the same problem,
# horizon, optimizer and plant as <case>.smpc, with moments from Monte Carlo samples.
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  mc_samples:
    type: integer
    minimum: 2
    default: 10000
    description: Monte Carlo samples of xi per moment prediction (the paper's 10 000)
  sample_counts:
    type: array
    items: {type: integer, minimum: 2}
    default: [100, 1000, 10000]
    description: "sample counts N of the speedup-vs-samples sweep: every variant is timed again with N samples on the same updates (mc_samples is always included and is what the metrics use); written to mc_smpc.h5 as n_samples, solve_ms_median_<v>; [] = mc_samples only"
  variants:
    type: array
    items: {type: string, enum: [a, b, c]}
    uniqueItems: true
    default: [a, b, c]
    description: "a: the paper's solvers per sample (FD upwind + implicit Euler where the case has the UpwindBurgersForm - Burgers, else the spectral solver - KdV, the amplitude ODE for an amplitude case - NS); b: the PCE-SMPC's own predictor over the samples; c: Monte Carlo moments precomputed offline (where the shift map holds)"
  timed_updates:
    type: integer
    minimum: 1
    default: 3
    description: SMPC updates timed per variant (the first ones of the closed loop); longer runs are extrapolated from them and labelled so
  chunk:
    type: integer
    minimum: 1
    default: 2000
    description: samples per chunk of the streaming Monte Carlo cost
  fd_substeps:
    type: integer
    minimum: 1
    default: 1
    description: variant a, Burgers - upwind implicit-Euler steps per control step
additionalProperties: false
