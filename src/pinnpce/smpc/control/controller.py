"""What the two receding-horizon SMPC controllers share (eq. smpc_pinn_pce_discrete).

Both controllers (:class:`~pinnpce.smpc.control.qp_controller.QPController` for affine maps,
:class:`~pinnpce.smpc.control.gradient_controller.GradientController` for any map) have one
interface, ``solve(reference, warm) -> SolveResult``, and share what is here: the
problem data and horizon (:class:`HorizonController`), move blocking v = B θ
(eq. NS_SMPC_cost, :func:`blocking_matrix`), warm starts from the shifted previous plan
(:func:`warm_moves`), the cost of a plan as predicted (:func:`evaluate_plan`) and the
result of one update (:class:`SolveResult`, with the optimizer's iterations and the
number of cost evaluations it took).

Both soften the chance constraints with slacks s ≥ 0 and handle a failed or
infeasible solve the same way: it is logged, the previous plan is shifted and
clipped, and the loop goes on.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from pinnpce.smpc.control.problem import ChanceConstraints, InputSet, MoveBlocking, TrackingCost
from pinnpce.smpc.prediction.predictor import MomentPredictor

__all__ = ["SolveResult", "HorizonController", "UPDATE_ROUTES", "blocking_matrix", "warm_moves",
           "moves_to_inputs", "evaluate_plan", "route_counts"]


@dataclass(frozen=True)
class SolveResult:
    """One SMPC update.

    Attributes:
        v: (N, m) planned inputs over the horizon (v[0] is applied first).
        cost: J at the returned plan (eq. smpc_cost, tracking form of problem.py).
        status: ``"optimal"``, ``"fallback"`` (previous plan shifted) or the solver's word.
        solve_seconds: wall time of this update (problem setup + solver + unpacking).
        slack_max: largest chance-constraint violation g_ij > 0 of the returned plan
            as predicted (0 when the constraints hold or there are none).
        iterations: optimizer iterations (or cost evaluations where iterations are not reported).
        evaluations: calls of the controller's cost-and-gradient function J(θ), ∂J/∂θ in
            this update (the gradient controller's nfev with L-BFGS-B or SLSQP; 0 for the QP
            controller and the Gauss–Newton update, which evaluate the model otherwise).
        qp_softened: QP subproblems of this update that were infeasible (or ran out of
            iterations) and were solved in the soft exact-penalty form instead
            (:mod:`pinnpce.smpc.control.active_set_qp`); the update's status is ``"softened"`` where
            its plan still violates a chance row.
        route: the code path that solved it (:data:`UPDATE_ROUTES`; ``""`` where a
            controller does not say), counted per loop in the ``smpc`` artifact.
        rows_linearized: chance rows' Jacobian rows the SQP formed in this update, summed
            over its linearisations (fewer than p per linearisation with
            ``smpc.row_screening``; 0 for the other routes).
    """

    v: np.ndarray
    cost: float
    status: str
    solve_seconds: float
    slack_max: float
    iterations: int
    evaluations: int
    qp_softened: int = 0
    route: str = ""
    rows_linearized: int = 0


#: The code paths of one update, as :attr:`SolveResult.route` names them: ``dense`` the
#: precomputed condensed QP of :class:`~pinnpce.smpc.control.qp_controller.DenseUpdate` (the fast
#: route), ``dense_rebound`` the same QP after the map handed out a new gain array found equal
#: up to rounding, ``dense_rebuilt`` a condensed QP built anew (a new gain: new nodes or a new
#: horizon length), ``dense_sqp`` the chance-constrained condensed QP by SQP passes over the
#: dual active-set method, ``cvxpy`` the cvxpy QP/SOCP, and the gradient controller's
#: optimizers ``lbfgsb``, ``newton``, ``gauss_newton``, ``box_sqp`` (bounds only, the
#: discretized map), ``sqp`` (chance constraints), ``slsqp``.
UPDATE_ROUTES = ("dense", "dense_rebound", "dense_rebuilt", "dense_sqp", "cvxpy", "lbfgsb",
                 "newton", "gauss_newton", "box_sqp", "sqp", "slsqp")


def route_counts(routes: Iterable[str]) -> dict[str, int]:
    """Updates per route of :data:`UPDATE_ROUTES` (every route, 0 where none took it).

    ``routes``: the :attr:`SolveResult.route` of each update; a route outside the tuple (or
    ``""``) is counted as ``other``.
    """
    counts = dict.fromkeys((*UPDATE_ROUTES, "other"), 0)
    for route in routes:
        counts[route if route in UPDATE_ROUTES else "other"] += 1
    return counts


_BLOCKING_CACHE: dict[tuple[int | None, int, int], np.ndarray] = {}


def blocking_matrix(blocking: MoveBlocking, n_steps: int, m: int) -> np.ndarray:
    """(N·m, n_moves·m) matrix with vec(v) = B vec(θ) (C order: step-major, channel-minor)."""
    key = (blocking.n_moves, n_steps, m)
    if key not in _BLOCKING_CACHE:
        _BLOCKING_CACHE[key] = np.kron(blocking.matrix(n_steps), np.eye(m))
    return _BLOCKING_CACHE[key]


def warm_moves(warm: np.ndarray | None, n_moves: int, m: int, inputs: InputSet) -> np.ndarray:
    """θ0 (n_moves, m): the warm plan's first moves, padded with its last one, clipped."""
    theta = np.zeros((n_moves, m))
    if warm is not None and len(warm):
        warm = np.asarray(warm, dtype=np.float64).reshape(-1, m)
        n = min(n_moves, len(warm))
        theta[:n] = warm[:n]
        theta[n:] = warm[n - 1]
    return inputs.clip(theta)


def moves_to_inputs(theta: np.ndarray, blocking: MoveBlocking, n_steps: int, m: int) -> np.ndarray:
    """``theta`` θ (n_moves·m,) (or (n_moves, m)) -> v (n_steps, m): step i takes move
    min(i, n_moves − 1)."""
    theta = np.asarray(theta, dtype=np.float64).reshape(-1, m)
    idx = np.minimum(np.arange(n_steps), theta.shape[0] - 1)
    return theta[idx]


class HorizonController:
    """What both SMPC updates share: the problem data, N_p and the input count m."""

    predictor: MomentPredictor
    horizon: int

    def _set_problem(self, predictor: MomentPredictor, cost: TrackingCost, inputs: InputSet,
                     horizon: int, blocking: MoveBlocking | None,
                     constraints: ChanceConstraints | None) -> None:
        """Store the problem (N_p = ``horizon`` ≥ 1, else ValueError naming smpc.horizon)."""
        if int(horizon) < 1:
            raise ValueError(f"smpc.horizon must be >= 1, got {horizon}")
        self.predictor = predictor
        self.cost = cost
        self.inputs = inputs
        self.horizon = int(horizon)
        self.blocking = blocking or MoveBlocking()
        self.constraints = constraints

    @property
    def m(self) -> int:
        """Number of actuators m of the prediction map."""
        return int(self.predictor.map.n_inputs)

    def horizon_now(self) -> int:
        """N_p, shortened to the steps the map still covers (``steps_available``)."""
        available = self.predictor.map.steps_available()
        return self.horizon if available is None else min(self.horizon, int(available))


def evaluate_plan(
    predictor: MomentPredictor,
    cost: TrackingCost,
    constraints: ChanceConstraints | None,
    v: np.ndarray,
    reference: np.ndarray,
) -> tuple[float, float]:
    """(J, max_ij max(g_ij, 0)) of a plan v (N, m) against reference (N, n) as predicted."""
    pm = predictor.predict(v)
    value = cost.evaluate(pm.mean, pm.deviations, reference, v)[0]
    if constraints is None:
        return value, 0.0
    rows = np.atleast_2d(constraints.rows)
    g = constraints.evaluate(pm.mean @ rows.T, pm.deviations @ rows.T)[0]
    return value, float(max(0.0, np.max(g)))
