"""The best open-loop input sequence and the whole-run cost a closed loop is compared with.

:func:`best_open_loop` solves the cost of the closed loop (:mod:`pinnpce.smpc.loops.loop`) over
the whole horizon at once from t = 0 (what no receding-horizon controller can beat for this
model), so the closed loop can be compared with it on equal terms (:func:`closed_loop_cost`).
"""

from __future__ import annotations

import numpy as np

from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.control.problem import MoveBlocking, TrackingCost
from pinnpce.smpc.control.qp_controller import QPController
from pinnpce.smpc.loops.loop import ReferenceFn
from pinnpce.smpc.prediction.predictor import MomentPredictor

__all__ = ["closed_loop_cost", "best_open_loop"]


def closed_loop_cost(
    predictor: MomentPredictor, cost: TrackingCost, inputs: np.ndarray, reference: ReferenceFn
) -> float:
    """J of an input sequence over the whole run, as the predictor sees it.

    Σ_{k=1}^{K} w_k [(μ_k − r_k)ᵀQ(μ_k − r_k) + ρ tr(QΣ_k)] + Σ_{k=0}^{K−1} v_kᵀRv_k with the
    moments predicted from k = 0 by the same map (the map is reset first and
    left at k = 0). The terminal weight is 1 at every step here (a whole-run
    sum, not a horizon). ``inputs``: v_0..v_{K−1} ``(K, m)``.
    """
    predictor.map.reset()
    pm = predictor.predict(np.asarray(inputs, dtype=np.float64))
    ref = reference(1 + np.arange(len(inputs)))
    value = cost.run_value(pm.mean, pm.deviations, ref, inputs)
    predictor.map.reset()
    return float(value)


def best_open_loop(
    controller: GradientController | QPController,
    reference: ReferenceFn,
    n_steps: int,
    warm: np.ndarray | None = None,
) -> np.ndarray:
    """The input sequence (K, m) minimising the whole-run cost of :func:`closed_loop_cost`.

    Solved from k = 0 with the controller's optimizer over all K steps at once
    (no move blocking, terminal weight 1). The map is reset before and after.
    ``warm``: ``(K', m)`` the optimizer's start (padded with its last move; None: cold).
    """
    step_map = controller.predictor.map
    step_map.reset()
    saved = (controller.horizon, controller.blocking, controller.cost, controller.constraints)
    c = controller.cost
    controller.horizon = int(n_steps)
    controller.blocking = MoveBlocking()
    controller.cost = TrackingCost(c.state_weight, c.input_weight, c.variance_weight, 1.0)
    controller.constraints = None
    if isinstance(controller, GradientController):
        max_iter = controller.max_iter
        controller.max_iter = max(2000, max_iter)
        gn = (controller.gn_max_iter, controller.gn_cg_iter, controller.gn_tol)
        # optimizer gauss_newton: iterate to convergence here (the real-time limits are
        # for the receding-horizon updates)
        controller.gn_max_iter, controller.gn_cg_iter, controller.gn_tol = 40, 60, 1e-10
    try:
        result = controller.solve(reference(1 + np.arange(n_steps)), warm)
    finally:
        controller.horizon, controller.blocking, controller.cost, controller.constraints = saved
        if isinstance(controller, GradientController):
            controller.max_iter = max_iter
            controller.gn_max_iter, controller.gn_cg_iter, controller.gn_tol = gn
        step_map.reset()
    if result.v.shape[0] != n_steps:
        raise ValueError(
            f"the map covers only {result.v.shape[0]} of the {n_steps} steps of the open-loop "
            "problem"
        )
    return result.v
