"""Experiments: what the ``smpc``, ``actuator_sweep`` and ``mc_smpc_baseline`` stages run.

* :mod:`~pinnpce.smpc.experiments.settings`: the validated ``smpc`` and ``baseline`` sections;
* :mod:`~pinnpce.smpc.experiments.builders`: one case's SMPC problem from its PINN-PCE fields;
* :mod:`~pinnpce.smpc.experiments.feedback`: the sensors and the measurement model of
  ``smpc.measurement``;
* :mod:`~pinnpce.smpc.experiments.model_error`: ε_P and σ_m, the surrogate's error against
  the reference solver;
* :mod:`~pinnpce.smpc.experiments.plant_batch`: the plant batch (true draws, state views, the
  labels of the constrained runs, the δ sweep);
* :mod:`~pinnpce.smpc.experiments.experiment`: the experiment of the ``smpc`` stage (the
  closed loops, with feedback or, the paper-verification case, without);
* :mod:`~pinnpce.smpc.experiments.metrics`, :mod:`~pinnpce.smpc.experiments.closed_loop_artifact`:
  its metrics and ``closed_loop.h5``;
* :mod:`~pinnpce.smpc.experiments.conformal_margin`: the split-conformal ε_P;
* :mod:`~pinnpce.smpc.experiments.actuator_sweep`, :mod:`~pinnpce.smpc.experiments.baseline`:
  the actuator sweep and the Monte Carlo SMPC baseline.

The top layer of :mod:`pinnpce.smpc`: may import every other subpackage.
"""
