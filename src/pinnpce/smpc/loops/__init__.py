"""Loops: the plant and the closed loop that runs a controller against it.

* :mod:`~pinnpce.smpc.loops.plant`: the high-fidelity plant at a batch of ξ;
* :mod:`~pinnpce.smpc.loops.loop`: the closed loop (measure, estimate, learn, solve, apply),
  one function, and what it records; the paper-verification loop is its case without
  feedback;
* :mod:`~pinnpce.smpc.loops.open_loop`: the best open-loop sequence and the whole-run cost.

May import :mod:`pinnpce.smpc.control`, :mod:`~pinnpce.smpc.estimation`,
:mod:`~pinnpce.smpc.prediction`.
"""
