"""Receding-horizon closed loop (Algorithm alg:pinn_pce_smpc, lines 5–11) and the open-loop optimum.

At update times k = 0, r, 2r, … (r = ``update_every``) the controller solves
the SMPC problem over the horizon from the current predicted node states,
the first r inputs of the plan are applied to the plant (zero-order hold
over each step Δt) and to the predictor's node states (the state estimate
of line 10: the node states advanced by the surrogate with the applied
inputs, as the paper does; the plant's ξ is unknown to the controller), and
the next update is warm-started from the plan shifted by r steps.

:mod:`pinnpce.smpc.loops.measured_loop` is the measured-state alternative (``smpc.feedback:
measured``, the default): one loop per plant, the state measured at every update.

:func:`best_open_loop` solves the same cost over the whole horizon at once
from t = 0 (what no receding-horizon controller can beat for this model),
so the closed loop can be compared with it on equal terms
(:func:`closed_loop_cost`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinnpce.progress import Progress
from pinnpce.smpc.control.controller import SolveResult
from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.control.qp_controller import QPController

__all__ = ["ClosedLoopResult", "run_closed_loop", "closed_loop_cost", "best_open_loop",
           "fallback_count", "softened_count"]

logger = logging.getLogger(__name__)

ReferenceFn = Callable[[np.ndarray], np.ndarray]


@dataclass
class ClosedLoopResult:
    """One closed-loop run over K steps.

    Attributes:
        inputs: (K, m) applied inputs v_k on [t_k, t_{k+1}).
        plant_states: (K + 1, B, n) plant states at t_0..t_K (B = true draws + nodes).
        predicted_mean: (K + 1, n) the controller's predicted mean μ_k (PINN-PCE).
        predicted_std: (K + 1, n) its standard deviation √diag Σ_k.
        update_steps: (U,) k of every update.
        solve_seconds: (U,) wall time of every update.
        costs: (U,) J of every update's plan; slack: (U,) predicted constraint excess.
        statuses: status word of every update; routes: the code path of every update's
            solve (:attr:`~pinnpce.smpc.control.controller.SolveResult.route`).
    """

    inputs: np.ndarray
    plant_states: np.ndarray
    predicted_mean: np.ndarray
    predicted_std: np.ndarray
    update_steps: np.ndarray
    solve_seconds: np.ndarray
    costs: np.ndarray
    slack: np.ndarray
    statuses: list[str] = field(default_factory=list)
    wall_seconds: float = 0.0
    routes: list[str] = field(default_factory=list)


class _LoopRecord:
    """The trajectories of one closed loop, filled update by update (algorithm lines 8–10).

    ``states``: plant states (B, n) at t_0, t_1, …; ``means``/``stds``: the controller's
    predicted μ_k, √diag Σ_k (n,); one entry per update in ``updates`` (k), ``seconds``,
    ``costs``, ``slack`` and ``statuses``; ``inputs`` (K, m) the applied inputs.
    """

    def __init__(self, n_steps: int, m: int, plant_states: np.ndarray, mean: np.ndarray,
                 std: np.ndarray) -> None:
        self.start = time.perf_counter()
        self.inputs = np.zeros((n_steps, m))
        self.states = [plant_states]
        self.means, self.stds = [mean], [std]
        self.updates: list[int] = []
        self.seconds: list[float] = []
        self.costs: list[float] = []
        self.slack: list[float] = []
        self.statuses: list[str] = []
        self.routes: list[str] = []

    def apply(self, predictor: Any, plant: Any, result: SolveResult, k: int, n_apply: int
              ) -> tuple[np.ndarray, int]:
        """Apply the first ``n_apply`` inputs of ``result.v`` from step k to the predictor's
        node states and to the plant and record them. Returns (the rest of the plan, the
        number applied)."""
        apply = result.v[:n_apply]
        applied = predictor.predict(apply)  # moments at t_{k+1..k+r} before moving on
        self.means.extend(applied.mean)
        self.stds.extend(np.sqrt(applied.variance()))
        predictor.map.advance(apply)
        self.states.extend(plant.advance(apply))
        self.inputs[k : k + len(apply)] = apply
        self.updates.append(k)
        self.seconds.append(result.solve_seconds)
        self.costs.append(result.cost)
        self.slack.append(result.slack_max)
        self.statuses.append(result.status)
        self.routes.append(result.route)
        return result.v[len(apply):], len(apply)

    def result(self) -> ClosedLoopResult:
        """The :class:`ClosedLoopResult` of what was recorded (wall time since creation)."""
        return ClosedLoopResult(
            inputs=self.inputs,
            plant_states=np.asarray(self.states),
            predicted_mean=np.asarray(self.means),
            predicted_std=np.asarray(self.stds),
            update_steps=np.asarray(self.updates),
            solve_seconds=np.asarray(self.seconds),
            costs=np.asarray(self.costs),
            slack=np.asarray(self.slack),
            statuses=self.statuses,
            wall_seconds=time.perf_counter() - self.start,
            routes=self.routes,
        )


def run_closed_loop(
    controller: QPController | GradientController,
    plant: Any,
    reference: ReferenceFn,
    n_steps: int,
    update_every: int,
    progress: bool = False,
    desc: str = "closed loop",
) -> ClosedLoopResult:
    """Run the receding-horizon loop for ``n_steps`` control steps from the map's current state.

    Args:
        controller: solves one update from the predictor's current node states.
        plant: ``states() -> (B, n)``, ``advance(v (r, m)) -> (r, B, n)``.
        reference: k (N,) integer step indices -> r (N, n), the target at t_k.
        n_steps: K, control steps to simulate.
        update_every: r, steps between re-solves (the first r inputs of each plan are applied).
        progress: show a tqdm bar when stderr is a terminal; the loop's ETA lines
            (:class:`pinnpce.progress.Progress`, every 10 % of the steps or minute) go to the
            stage log either way.
        desc: what the progress lines call the loop.

    Returns:
        The :class:`ClosedLoopResult`.
    """
    if int(update_every) < 1:
        raise ValueError(f"smpc.update_every must be >= 1, got {update_every}")
    predictor = controller.predictor
    step_map = predictor.map
    now = predictor.current()
    record = _LoopRecord(n_steps, step_map.n_inputs, plant.states(), now.mean[0],
                         np.sqrt(now.variance()[0]))
    plan: np.ndarray | None = None
    k = 0
    bar = Progress(max(int(n_steps), 1), desc, "step", terminal=None if progress else False,
                   quiet_seconds=5.0)
    while k < n_steps:
        k0 = step_map.time_index
        horizon = controller.horizon_now()
        if horizon < 1:
            raise ValueError(
                f"the prediction map covers no step beyond k = {k0}; the closed loop needs "
                f"{n_steps} steps (extend the surrogate's time grid)"
            )
        result: SolveResult = controller.solve(reference(k0 + 1 + np.arange(horizon)), plan)
        plan, n_applied = record.apply(predictor, plant, result, k,
                                       min(update_every, n_steps - k))
        k += n_applied
        bar.update(n_applied)
    bar.close()
    return record.result()


def closed_loop_cost(
    predictor: Any, cost: Any, inputs: np.ndarray, reference: ReferenceFn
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
    from pinnpce.smpc.control.problem import MoveBlocking, TrackingCost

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


def fallback_count(result: Any) -> int:
    """Number of updates of one closed loop whose solve failed (status ``"fallback"``)."""
    return sum(status == "fallback" for status in result.statuses)


def softened_count(result: Any) -> int:
    """Number of updates of one closed loop whose plan is the soft (exact-penalty) QP's:
    no input met the chance rows (status ``"softened"``)."""
    return sum(status == "softened" for status in result.statuses)
