"""Experiments: what the ``smpc``, ``actuator_sweep`` and ``mc_smpc_baseline`` stages run.

* :mod:`~pinnpce.smpc.experiments.settings`: the validated ``smpc`` and ``baseline`` sections;
* :mod:`~pinnpce.smpc.experiments.builders`: one case's SMPC problem from its PINN-PCE fields;
* :mod:`~pinnpce.smpc.experiments.plant_batch`: the plant batch both experiments run (true
  draws, state views, the labels of the constrained runs, the δ sweep);
* :mod:`~pinnpce.smpc.experiments.measured_experiment`, :mod:`~pinnpce.smpc.experiments.experiment`:
  the measured-state experiment (default) and the paper-verification experiment;
* :mod:`~pinnpce.smpc.experiments.metrics`, :mod:`~pinnpce.smpc.experiments.measured_metrics`,
  :mod:`~pinnpce.smpc.experiments.closed_loop_artifact`,
  :mod:`~pinnpce.smpc.experiments.measured_artifact`: their metrics and ``closed_loop.h5``;
* :mod:`~pinnpce.smpc.experiments.actuator_sweep`, :mod:`~pinnpce.smpc.experiments.baseline`:
  the actuator sweep and the Monte Carlo SMPC baseline.

The top layer of :mod:`pinnpce.smpc`: may import every other subpackage.
"""
