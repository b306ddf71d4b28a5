"""Loops: the plant and the closed loops that run a controller against it.

* :mod:`~pinnpce.smpc.loops.plant`: the high-fidelity plant at a batch of ξ;
* :mod:`~pinnpce.smpc.loops.measured_loop`: the default loop, one per plant (measure,
  estimate, learn, solve, apply);
* :mod:`~pinnpce.smpc.loops.closed_loop`: the paper-verification loop (node states
  advanced by the surrogate) and the open-loop bound.

May import :mod:`pinnpce.smpc.control`, :mod:`~pinnpce.smpc.estimation`,
:mod:`~pinnpce.smpc.prediction`.
"""
