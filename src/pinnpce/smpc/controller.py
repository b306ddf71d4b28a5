"""Receding-horizon solvers of the SMPC problem eq. smpc_pinn_pce_discrete (one update each).

Two controllers with one interface, ``solve(reference, warm) -> SolveResult``:

* :class:`QPController` — for maps whose prediction is affine in the inputs
  (:class:`~pinnpce.smpc.predictor.AffineMap`, e.g. the Taylor–Green amplitude).
  The cost eq. smpc_cost is then a convex quadratic in the free moves θ and
  the tightened chance constraint eq. smpc_chance_tightened is a second-order
  cone constraint,

      C_j μ_i(θ) + Φ⁻¹(1 − δ_j) ‖(C_j d_{α,i}(θ))_α‖₂ + ‖C_j‖ ε_P − b_j ≤ s_{ij},

  so one update is a QP/SOCP solved by cvxpy with the solver named explicitly
  (CLARABEL by default; OSQP only without cone constraints). The problem is
  compiled once (cvxpy DPP parameters for everything that depends on the
  current state) and re-solved with new parameter values at every update.
* :class:`GradientController` — any map: scipy L-BFGS-B with the exact
  gradient (predictor VJP) for bound-only problems, or for the ``discretized``
  map the bounded Gauss–Newton real-time iteration of
  :mod:`pinnpce.smpc.gauss_newton` (``smpc.optimizer``); SLSQP with exact
  constraint Jacobians when chance constraints are active.

Both use move blocking (v = B θ, eq. NS_SMPC_cost), box input bounds
(eq. smpc_input), warm starts from the shifted previous plan, and soften the
chance constraints with slacks s ≥ 0 (penalty ``slack_penalty``·Σs in the QP;
SLSQP falls back to the best feasible-or-not iterate): a failed or infeasible
solve is logged, the previous plan is shifted and clipped, and the loop goes on.
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from pinnpce.smpc.box_qp import solve_box_qp
from pinnpce.smpc.gauss_newton import GaussNewtonResult, TrackingResiduals, gauss_newton_solve
from pinnpce.smpc.predictor import MomentPredictor
from pinnpce.smpc.problem import ChanceConstraints, InputSet, MoveBlocking, TrackingCost

__all__ = ["SolveResult", "QPController", "GradientController", "QP_SOLVERS"]

logger = logging.getLogger(__name__)

#: cvxpy solvers accepted by :class:`QPController` (no ECOS; OSQP has no cone support).
QP_SOLVERS = ("CLARABEL", "OSQP", "SCS", "dense")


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
    """

    v: np.ndarray
    cost: float
    status: str
    solve_seconds: float
    slack_max: float
    iterations: int


_BLOCKING_CACHE: dict[tuple[int | None, int, int], np.ndarray] = {}


def _blocking_matrix(blocking: MoveBlocking, n_steps: int, m: int) -> np.ndarray:
    """(N·m, n_moves·m) matrix with vec(v) = B vec(θ) (C order: step-major, channel-minor)."""
    key = (blocking.n_moves, n_steps, m)
    if key not in _BLOCKING_CACHE:
        _BLOCKING_CACHE[key] = np.kron(blocking.matrix(n_steps), np.eye(m))
    return _BLOCKING_CACHE[key]


def _warm_moves(warm: np.ndarray | None, n_moves: int, m: int, inputs: InputSet) -> np.ndarray:
    """θ0 (n_moves, m): the warm plan's first moves, padded with its last one, clipped."""
    theta = np.zeros((n_moves, m))
    if warm is not None and len(warm):
        warm = np.asarray(warm, dtype=np.float64).reshape(-1, m)
        n = min(n_moves, len(warm))
        theta[:n] = warm[:n]
        theta[n:] = warm[n - 1]
    return inputs.clip(theta)


def _moves_to_inputs(theta: np.ndarray, blocking: MoveBlocking, n_steps: int, m: int) -> np.ndarray:
    theta = np.asarray(theta, dtype=np.float64).reshape(-1, m)
    idx = np.minimum(np.arange(n_steps), theta.shape[0] - 1)
    return theta[idx]


class _HorizonController:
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


class QPController(_HorizonController):
    """Convex QP/SOCP SMPC update for an affine prediction map (see module docstring).

    Args:
        predictor: moment predictor whose map provides ``affine(n_steps)``.
        cost: weights of eq. smpc_cost.
        inputs: box input set (eq. smpc_input).
        horizon: N (N_p); shortened where the map covers fewer steps.
        blocking: move blocking (N_c free moves).
        constraints: tightened chance constraints or ``None``.
        solver: one of :data:`QP_SOLVERS`: a cvxpy solver, or ``dense``: the condensed
            problem solved by :func:`pinnpce.smpc.box_qp.solve_box_qp` in numpy when there
            is no chance constraint (bounds only); with one, CLARABEL.
        slack_penalty: weight of Σ s in the cost (exact penalty of the softened constraints).
        per_move_penalty: charge R once per free move θ_c instead of once per horizon step
            (the paper's eq. NS_SMPC_cost charges every step: λ_a a_{k+min(i−1, N_c−1)}²).
    """

    def __init__(
        self,
        predictor: MomentPredictor,
        cost: TrackingCost,
        inputs: InputSet,
        horizon: int,
        blocking: MoveBlocking | None = None,
        constraints: ChanceConstraints | None = None,
        solver: str = "dense",
        slack_penalty: float = 1.0e4,
        per_move_penalty: bool = False,
    ) -> None:
        if not hasattr(predictor.map, "affine"):
            raise ValueError(
                "QPController needs an affine prediction map (with .affine(n_steps)); "
                "use GradientController (controller: lbfgsb) for this map"
            )
        if solver not in QP_SOLVERS:
            raise ValueError(f"smpc.qp_solver must be one of {QP_SOLVERS}, got {solver!r}")
        if solver == "OSQP" and constraints is not None and constraints.tightened:
            # not refused: every such solve fails inside cvxpy and takes the fallback path,
            # which is how the failure handling is exercised (tests/reliability)
            logger.warning("smpc.qp_solver: OSQP cannot handle the second-order-cone tightened "
                           "chance constraint; every update will fail and fall back to the "
                           "shifted previous plan (use CLARABEL or SCS)")
        self._set_problem(predictor, cost, inputs, horizon, blocking, constraints)
        self.solver = solver
        self._cvxpy_solver = "CLARABEL" if solver == "dense" else solver
        self.slack_penalty = float(slack_penalty)
        self.per_move_penalty = bool(per_move_penalty)
        self._compiled: dict[int, dict] = {}
        self._gain_moments: dict[int, tuple] = {}  # n_steps -> (gain, mean, dev, blocking)
        self.n_builds = 0  # cvxpy problems built (and canonicalised) so far

    # -- linear algebra of the affine prediction ------------------------------------------
    def _affine_moments(self, n_steps: int) -> tuple[np.ndarray, ...]:
        """Mean and deviations as affine maps of vec(θ)."""
        offset, gain = self.predictor.map.affine(n_steps)  # (N, S, n), (N, S, n, N·m)
        moments = self.predictor.moments
        cached = self._gain_moments.get(n_steps)
        if cached is not None and cached[0] is gain:  # the map returned the same gain array
            mean_gain, dev_gain, b = cached[1:]
        else:
            b = _blocking_matrix(self.blocking, n_steps, self.m)
            g_t = np.moveaxis(gain @ b, -1, 1)  # (N, K, S, n)
            mean_gain = np.moveaxis(moments.mean(g_t), 1, -1)  # (N, n, K)
            dev_gain = np.moveaxis(moments.deviations(g_t), 1, -1)  # (N, n_dev, n, K)
            if not gain.flags.writeable:  # only a read-only gain is safe to key by identity
                self._gain_moments[n_steps] = (gain, mean_gain, dev_gain, b)
        return moments.mean(offset), mean_gain, moments.deviations(offset), dev_gain, b

    def _build(self, n_steps: int, mean_gain: np.ndarray, dev_gain: np.ndarray,
               b: np.ndarray) -> dict:
        import cvxpy as cp

        n_moves = b.shape[1]
        n = mean_gain.shape[1]
        n_dev = dev_gain.shape[1]
        w = self.cost.time_weights(n_steps)
        q = np.broadcast_to(np.asarray(self.cost.state_weight, dtype=np.float64), (n,))
        scale_mean = np.sqrt(w[:, None] * q[None, :])  # (N, n)
        scale_dev = np.sqrt(self.cost.variance_weight) * scale_mean
        a_mean = (scale_mean[:, :, None] * mean_gain).reshape(n_steps * n, n_moves)
        a_dev = (scale_dev[:, None, :, None] * dev_gain).reshape(n_steps * n_dev * n, n_moves)
        r = np.broadcast_to(np.asarray(self.cost.input_weight, dtype=np.float64), (self.m,))
        if self.per_move_penalty:
            r_half = np.diag(np.sqrt(np.tile(r, n_moves // self.m)))
        else:
            r_half = np.sqrt(np.tile(r, n_steps))[:, None] * b  # (N·m, K)
        lower = np.tile(np.atleast_1d(self.inputs.lower), n_moves // self.m)
        upper = np.tile(np.atleast_1d(self.inputs.upper), n_moves // self.m)
        if self.solver == "dense" and self.constraints is None:
            # condensed: J = ||A_m θ + c_m||² + ||A_d θ + c_d||² + ||R½ θ||² (box_qp docstring)
            hessian = 2.0 * (a_mean.T @ a_mean + a_dev.T @ a_dev + r_half.T @ r_half)
            return {"dense": True, "hessian": 0.5 * (hessian + hessian.T),
                    "a_mean_t": np.ascontiguousarray(a_mean.T),
                    "a_dev_t": np.ascontiguousarray(a_dev.T), "lower": lower, "upper": upper,
                    "scale_mean": scale_mean, "scale_dev": scale_dev, "mean_gain": mean_gain,
                    "dev_gain": dev_gain}
        theta = cp.Variable(n_moves)
        c_mean = cp.Parameter(n_steps * n)
        c_dev = cp.Parameter(n_steps * n_dev * n)
        objective = (
            cp.sum_squares(a_mean @ theta + c_mean)
            + cp.sum_squares(a_dev @ theta + c_dev)
            + cp.sum_squares(r_half @ theta)
        )
        cons = [theta >= lower, theta <= upper]
        built = {"theta": theta, "c_mean": c_mean, "c_dev": c_dev, "scale_mean": scale_mean,
                 "scale_dev": scale_dev, "mean_gain": mean_gain, "dev_gain": dev_gain}
        if self.constraints is not None:
            rows = np.atleast_2d(self.constraints.rows)  # (q, n)
            n_rows = rows.shape[0]
            k_mean = np.einsum("qn,ink->iqk", rows, mean_gain).reshape(-1, n_moves)
            k_dev = np.einsum("qn,iank->iqak", rows, dev_gain).reshape(-1, n_moves)
            p_mean = cp.Parameter(n_steps * n_rows)
            p_dev = cp.Parameter(n_steps * n_rows * n_dev)
            slack = cp.Variable(n_steps * n_rows, nonneg=True)
            margin = cp.Parameter(n_steps * n_rows)  # b − ‖C‖ε_P (− C d with a disturbance)
            kappa = np.tile(self.constraints.quantile(), n_steps)
            lhs = k_mean @ theta + p_mean
            if np.any(kappa > 0):
                dev_expr = cp.reshape(k_dev @ theta + p_dev, (n_steps * n_rows, n_dev), order="C")
                lhs = lhs + cp.multiply(kappa, cp.norm(dev_expr, 2, axis=1))
            cons.append(lhs <= margin + slack)
            objective = objective + self.slack_penalty * cp.sum(slack)
            built.update(p_mean=p_mean, p_dev=p_dev, slack=slack, rows=rows, margin=margin)
        built["problem"] = cp.Problem(cp.Minimize(objective), cons)
        return built

    def solve(self, reference: np.ndarray, warm: np.ndarray | None = None) -> SolveResult:
        """One update: reference (N, n) at t_{k+1..k+N} (N ≥ horizon_now()); returns the plan."""
        start = time.perf_counter()
        n_steps = self.horizon_now()
        reference = np.asarray(reference, dtype=np.float64)[:n_steps]
        mean0, mean_gain, dev0, dev_gain, b = self._affine_moments(n_steps)
        built = self._compiled.get(n_steps)
        if built is None or not (
            (built["mean_gain"] is mean_gain and built["dev_gain"] is dev_gain)
            or (_same_gain(built["mean_gain"], mean_gain)
                and _same_gain(built["dev_gain"], dev_gain))
        ):
            built = self._build(n_steps, mean_gain, dev_gain, b)
            self._compiled[n_steps] = built
            self.n_builds += 1
        c_mean = (built["scale_mean"] * (mean0 - reference)).reshape(-1)
        c_dev = (built["scale_dev"][:, None, :] * dev0).reshape(-1)
        warm_moves = _warm_moves(warm, b.shape[1] // self.m, self.m, self.inputs).reshape(-1)
        if built.get("dense"):
            return _dense_update(self, built, c_mean, c_dev, warm, warm_moves, n_steps,
                                 reference, start)
        built["c_mean"].value = c_mean
        built["c_dev"].value = c_dev
        if self.constraints is not None:
            rows = built["rows"]
            built["p_mean"].value = (mean0 @ rows.T).reshape(-1)
            built["p_dev"].value = np.einsum("qn,ian->iqa", rows, dev0).reshape(-1)
            built["margin"].value = np.tile(
                self.constraints.bounds - self.constraints.error_margin(), n_steps)
        theta = built["theta"]
        theta.value = warm_moves
        problem = built["problem"]
        status = "error"
        try:
            with warnings.catch_warnings():  # "optimal_inaccurate" is reported as status
                warnings.simplefilter("ignore", UserWarning)
                problem.solve(solver=self._cvxpy_solver, warm_start=True)
            status = str(problem.status)
            if status == "optimal_inaccurate":
                logger.info("QP solve (%s): optimal_inaccurate, plan used", self._cvxpy_solver)
        except Exception as err:  # solver failure: logged, handled by the fallback below
            logger.warning("QP solve failed (%s): %s", self._cvxpy_solver, err)
        if status in ("optimal", "optimal_inaccurate") and theta.value is not None:
            v = _moves_to_inputs(self.inputs.clip(theta.value.reshape(-1, self.m)),
                                 self.blocking, n_steps, self.m)
            status = "optimal"
        else:
            logger.warning("QP status %s: applying the shifted previous plan", status)
            v = _moves_to_inputs(_warm_moves(warm, n_steps, self.m, self.inputs),
                                 MoveBlocking(), n_steps, self.m)
            status = "fallback"
        cost, slack_max = evaluate_plan(self.predictor, self.cost, self.constraints, v, reference)
        return SolveResult(v, cost, status, time.perf_counter() - start, slack_max,
                           int(problem.solver_stats.num_iters or 0)
                           if problem.solver_stats is not None else 0)


def _dense_update(qp: QPController, built: dict, c_mean: np.ndarray, c_dev: np.ndarray,
                  warm: np.ndarray | None, warm_moves: np.ndarray, n_steps: int,
                  reference: np.ndarray, start: float) -> SolveResult:
    """One update of the condensed bound-only QP (``solver="dense"``), fallback as for cvxpy."""
    gradient = 2.0 * (built["a_mean_t"] @ c_mean + built["a_dev_t"] @ c_dev)
    res = solve_box_qp(built["hessian"], gradient, built["lower"], built["upper"], warm_moves)
    if res.converged:
        v = _moves_to_inputs(res.x.reshape(-1, qp.m), qp.blocking, n_steps, qp.m)
        status = "optimal"
    else:
        logger.warning("dense QP: active set not settled in %d iterations: applying the "
                       "shifted previous plan", res.iterations)
        v = _moves_to_inputs(_warm_moves(warm, n_steps, qp.m, qp.inputs), MoveBlocking(),
                             n_steps, qp.m)
        status = "fallback"
    cost, slack_max = evaluate_plan(qp.predictor, qp.cost, qp.constraints, v, reference)
    return SolveResult(v, cost, status, time.perf_counter() - start, slack_max, res.iterations)


def _same_gain(compiled: np.ndarray, current: np.ndarray) -> bool:
    """Whether a compiled problem's gain matrix still holds, up to rounding.

    Maps whose gain is not one cached array recompute it every update; numpy's SIMD
    reductions can round the same sum differently depending on memory alignment, so
    bitwise equality would rebuild
    (and re-canonicalise, ~0.1 s) problems whose data has not changed.
    """
    if compiled.shape != current.shape:
        return False
    scale = max(float(np.max(np.abs(compiled), initial=0.0)), 1e-300)
    return bool(np.max(np.abs(compiled - current), initial=0.0) <= 1e-12 * scale)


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


class GradientController(_HorizonController):
    """SMPC update by L-BFGS-B or Gauss–Newton (bounds only), SLSQP (chance constraints); exact
    derivatives throughout.

    Args:
        predictor: moment predictor (any one-step map with ``vjp``).
        cost, inputs, horizon, blocking, constraints: as :class:`QPController`.
        max_iter: optimizer iteration limit per update.
        tol: ``ftol`` of the optimizer (relative reduction of J).
        fast_path: use the map's exact ``tracking_objective`` (Parseval form of the same J)
            where it has one and Q = q·I.
        precondition: precondition L-BFGS-B by the map's Gauss–Newton Hessian (shift map).
        optimizer: ``"lbfgsb"`` (scipy L-BFGS-B) or ``"gauss_newton"`` (the bounded
            Gauss–Newton / real-time iteration of :mod:`pinnpce.smpc.gauss_newton`, for maps
            with ``linearize`` and ``linear_preconditioner``, i.e. the ``discretized`` map,
            and PCE moments); ``"auto"``: gauss_newton where the map allows it, else lbfgsb.
            Either way SLSQP takes over when chance constraints are active.
        gn_max_iter, gn_cg_iter, gn_tol: Gauss–Newton iterations per update, CG products
            per iteration, and the relative reduction of J below which it stops.
    """

    def __init__(
        self,
        predictor: MomentPredictor,
        cost: TrackingCost,
        inputs: InputSet,
        horizon: int,
        blocking: MoveBlocking | None = None,
        constraints: ChanceConstraints | None = None,
        max_iter: int = 200,
        tol: float = 1e-10,
        fast_path: bool = True,
        precondition: bool = True,
        optimizer: str = "auto",
        gn_max_iter: int = 4,
        gn_cg_iter: int = 4,
        gn_tol: float = 1e-2,
    ) -> None:
        self._set_problem(predictor, cost, inputs, horizon, blocking, constraints)
        if optimizer not in ("auto", "lbfgsb", "gauss_newton"):
            raise ValueError("smpc.optimizer must be 'auto', 'lbfgsb' or 'gauss_newton', "
                             f"got {optimizer!r}")
        gn_capable = (hasattr(predictor.map, "linearize")
                      and hasattr(predictor.map, "linear_preconditioner")
                      and hasattr(predictor.moments, "projection"))
        if optimizer == "auto":
            optimizer = "gauss_newton" if gn_capable else "lbfgsb"
        if optimizer == "gauss_newton" and not gn_capable:
            raise ValueError("smpc.optimizer: 'gauss_newton' needs the discretized map "
                             "(smpc.map: discretized, or a non-uniform smpc.actuators.kind) and "
                             "PCE moments; use optimizer: lbfgsb for this map")
        if min(int(gn_max_iter), int(gn_cg_iter)) < 1 or float(gn_tol) < 0:
            raise ValueError("smpc.gn_max_iter and smpc.gn_cg_iter must be >= 1 and smpc.gn_tol "
                             f">= 0, got {gn_max_iter}, {gn_cg_iter}, {gn_tol}")
        self.optimizer = optimizer
        self.gn_max_iter, self.gn_cg_iter, self.gn_tol = int(gn_max_iter), int(gn_cg_iter), \
            float(gn_tol)
        self._gn_precond: dict[tuple[int, int], tuple[TrackingCost, object]] = {}
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        q = np.asarray(cost.state_weight, dtype=np.float64).reshape(-1)
        fused = hasattr(predictor.map, "tracking_objective")
        if fused and getattr(predictor.map, "fused_moments", None) == "projection":
            fused = hasattr(predictor.moments, "projection")
        elif fused:  # shift map: uniform Q and a scalar input
            fused = bool(np.all(q == q[0]) and np.asarray(cost.input_weight).size == 1)
        self.fast_path = bool(fast_path and fused)
        self.precondition = bool(precondition)

    def objective(self, theta: np.ndarray, reference: np.ndarray, n_steps: int
                  ) -> tuple[float, np.ndarray]:
        """J(θ) and the exact ∂J/∂θ (chain rule through cost, moments and the map)."""
        v = _moves_to_inputs(theta, self.blocking, n_steps, self.m)
        if self.fast_path:
            value, grad_v = self.predictor.map.tracking_objective(
                v, reference, self.cost, self.predictor.moments)
        else:
            pm = self.predictor.predict(v)
            value, g_mean, g_dev, g_v = self.cost.evaluate(pm.mean, pm.deviations, reference, v)
            grad_v = self.predictor.vjp(v, g_mean, g_dev) + g_v  # (N, m)
        if self.blocking.moves(n_steps) == n_steps:
            return value, grad_v.reshape(-1)
        b = _blocking_matrix(self.blocking, n_steps, self.m)
        return value, b.T @ grad_v.reshape(-1)

    def constraint_values(self, theta: np.ndarray, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """g (N·q,) of eq. smpc_chance_tightened and its Jacobian (N·q, K) in θ, exactly.

        The Jacobian of the rows C z at every member comes from the map's
        ``rows_jacobian`` when it has one (cheap, e.g. the shift map), otherwise
        from one VJP per (step, row).
        """
        assert self.constraints is not None
        rows = np.atleast_2d(self.constraints.rows)
        v = _moves_to_inputs(theta, self.blocking, n_steps, self.m)
        pm = self.predictor.predict(v)
        row_mean = pm.mean @ rows.T  # (N, q)
        row_dev = pm.deviations @ rows.T  # (N, n_dev, q)
        g, _, dg_dev = self.constraints.evaluate(row_mean, row_dev)
        b = _blocking_matrix(self.blocking, n_steps, self.m)
        jac_members = self._rows_jacobian(v, rows)  # (N, S, q, N·m)
        moments = self.predictor.moments
        jt = np.moveaxis(jac_members, -1, 1)  # (N, L, S, q)
        jac_mean = np.moveaxis(moments.mean(jt), 1, -1)  # (N, q, L)
        jac_dev = np.moveaxis(moments.deviations(jt), 1, -1)  # (N, n_dev, q, L)
        jac = jac_mean + np.einsum("iaq,iaql->iql", dg_dev, jac_dev)
        return g.reshape(-1), jac.reshape(-1, jac.shape[-1]) @ b

    def _rows_jacobian(self, v: np.ndarray, rows: np.ndarray) -> np.ndarray:
        step_map = self.predictor.map
        if hasattr(step_map, "rows_jacobian"):
            return step_map.rows_jacobian(v, rows)
        n_steps, m = v.shape
        s, n = step_map.n_members, step_map.n_state
        out = np.zeros((n_steps, s, rows.shape[0], n_steps * m))
        for i in range(n_steps):
            for j in range(s):
                for r in range(rows.shape[0]):
                    g = np.zeros((n_steps, s, n))
                    g[i, j] = rows[r]
                    out[i, j, r] = step_map.vjp(v, g).reshape(-1)
        return out

    def _lbfgsb(self, fun, theta0, bounds, lower, upper, n_steps):  # noqa: ANN001, ANN202
        """L-BFGS-B; preconditioned by the map's Gauss–Newton Hessian H where it has one and
        the inputs are unbounded: θ = L⁻ᵀ y with H = L Lᵀ (Cholesky). The optimum is the
        same; only the number of iterations changes (Burgers: 18 -> 3 cost evaluations
        per update). With bounds a diagonal scaling was tried and needed more iterations.
        """
        options = {"maxiter": self.max_iter, "ftol": self.tol, "gtol": 1e-12}
        step_map = self.predictor.map
        unbounded = bool(np.all(np.isinf(lower)) and np.all(np.isinf(upper)))
        if not (self.precondition and self.fast_path and unbounded
                and hasattr(step_map, "gauss_newton_hessian")):
            return scipy.optimize.minimize(fun, theta0, jac=True, method="L-BFGS-B",
                                           bounds=bounds, options=options)
        b = _blocking_matrix(self.blocking, n_steps, self.m)
        hess = b.T @ step_map.gauss_newton_hessian(n_steps, self.cost, self.predictor.moments) @ b
        chol = np.linalg.cholesky(hess)

        def fun_y(y: np.ndarray) -> tuple[float, np.ndarray]:
            theta = scipy.linalg.solve_triangular(chol, y, lower=True, trans="T")
            value, grad = fun(theta)
            return value, scipy.linalg.solve_triangular(chol, grad, lower=True)

        res = scipy.optimize.minimize(fun_y, chol.T @ theta0, jac=True, method="L-BFGS-B",
                                      options=options)
        res.x = scipy.linalg.solve_triangular(chol, res.x, lower=True, trans="T")
        return res

    def _gauss_newton(self, theta0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      reference: np.ndarray, n_steps: int, cold: bool = False
                      ) -> GaussNewtonResult:
        """The bounded Gauss–Newton update (real-time iteration from the warm start).

        ``cold`` (no warm plan, the loop's first update): iterate to convergence instead
        (≥ 20 iterations of ≥ 20 CG products, tol ≤ 1e-8), as real-time iteration schemes
        initialise; later updates start from its shifted plan.
        """
        step_map, moments = self.predictor.map, self.predictor.moments
        m = self.m
        blocked = self.blocking.moves(n_steps) < n_steps
        b = _blocking_matrix(self.blocking, n_steps, m) if blocked else None
        key = (n_steps, self.blocking.moves(n_steps))
        cached = self._gn_precond.get(key)
        precond = cached[1] if cached is not None and cached[0] is self.cost else None
        if precond is None:
            if b is None:
                precond = step_map.linear_preconditioner(n_steps, self.cost, moments)
            else:
                h_lin = step_map.linear_gauss_newton_hessian(n_steps, self.cost, moments)
                factor = scipy.linalg.cho_factor(b.T @ h_lin @ b, lower=True)
                precond = lambda x: scipy.linalg.cho_solve(factor, x)  # noqa: E731
            self._gn_precond[key] = (self.cost, precond)
        residuals = TrackingResiduals(step_map, moments, self.cost, reference)
        return gauss_newton_solve(
            residuals, theta0, lower, upper,
            to_inputs=lambda th: _moves_to_inputs(th, self.blocking, n_steps, m),
            to_moves=(lambda g: g.reshape(-1)) if b is None else (lambda g: b.T @ g.reshape(-1)),
            precond=precond,
            max_iter=max(self.gn_max_iter, 20) if cold else self.gn_max_iter,
            cg_max_iter=max(self.gn_cg_iter, 20) if cold else self.gn_cg_iter,
            tol=min(self.gn_tol, 1e-8) if cold else self.gn_tol)

    def solve(self, reference: np.ndarray, warm: np.ndarray | None = None) -> SolveResult:
        """One update: reference (N, n) at t_{k+1..k+N}; returns the optimal plan (N, m)."""
        start = time.perf_counter()
        n_steps = self.horizon_now()
        reference = np.asarray(reference, dtype=np.float64)[:n_steps]
        n_moves = self.blocking.moves(n_steps)
        theta0 = _warm_moves(warm, n_moves, self.m, self.inputs).reshape(-1)
        lower = np.tile(np.atleast_1d(self.inputs.lower), n_moves)
        upper = np.tile(np.atleast_1d(self.inputs.upper), n_moves)
        bounds = list(zip(lower, upper, strict=True))
        fun = lambda th: self.objective(th, reference, n_steps)  # noqa: E731
        try:
            if self.constraints is None and self.optimizer == "gauss_newton":
                res = self._gauss_newton(theta0, lower, upper, reference, n_steps,
                                         cold=warm is None or not len(warm))
            elif self.constraints is None:
                res = self._lbfgsb(fun, theta0, bounds, lower, upper, n_steps)
            else:
                cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

                def cons(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                    key = th.tobytes()
                    if key not in cache:
                        cache.clear()
                        cache[key] = self.constraint_values(th, n_steps)
                    return cache[key]

                res = scipy.optimize.minimize(
                    fun, theta0, jac=True, method="SLSQP", bounds=bounds,
                    constraints=[{"type": "ineq", "fun": lambda th: -cons(th)[0],
                                  "jac": lambda th: -cons(th)[1]}],
                    options={"maxiter": self.max_iter, "ftol": self.tol},
                )
            ok = bool(np.all(np.isfinite(res.x)) and np.isfinite(res.fun))
            status = "optimal" if res.success else f"stopped: {res.message}"
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as err:
            logger.warning("gradient SMPC solve failed: %s", err)
            ok, status, res = False, "error", None
        if ok and res is not None:
            v = _moves_to_inputs(self.inputs.clip(res.x.reshape(-1, self.m)), self.blocking,
                                 n_steps, self.m)
            iterations = int(getattr(res, "nit", 0) or 0)
        else:
            logger.warning("applying the shifted previous plan (%s)", status)
            v = _moves_to_inputs(_warm_moves(warm, n_steps, self.m, self.inputs),
                                 MoveBlocking(), n_steps, self.m)
            status, iterations = "fallback", 0
        if self.fast_path and self.constraints is None and status != "fallback":
            cost, slack_max = float(res.fun), 0.0
        else:
            cost, slack_max = evaluate_plan(self.predictor, self.cost, self.constraints, v,
                                            reference)
        return SolveResult(v, cost, status, time.perf_counter() - start, slack_max, iterations)
