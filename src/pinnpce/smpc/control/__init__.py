"""Control: the optimal control problem and its solvers.

* :mod:`~pinnpce.smpc.control.problem`: cost (eq. smpc_cost), input set, tightened chance
  constraints (eq. smpc_chance_tightened), move blocking;
* :mod:`~pinnpce.smpc.control.chance_quantile`: the back-off of the chance constraints;
* :mod:`~pinnpce.smpc.control.controller`: what the controllers share (``SolveResult``,
  warm starts);
* :mod:`~pinnpce.smpc.control.qp_controller` with :mod:`~pinnpce.smpc.control.box_qp`: the QP of
  an affine map; :mod:`~pinnpce.smpc.control.gradient_controller` with
  :mod:`~pinnpce.smpc.control.projected_newton` and :mod:`~pinnpce.smpc.control.gauss_newton`;
* :mod:`~pinnpce.smpc.control.sqp` over the condensed QPs with rows of
  :mod:`~pinnpce.smpc.control.daqp_qp` (DAQP) or :mod:`~pinnpce.smpc.control.active_set_qp`
  (``smpc.qp_backend``).

May import :mod:`pinnpce.smpc.estimation` and :mod:`pinnpce.smpc.prediction`.
"""
