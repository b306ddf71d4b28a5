"""The gradient SMPC update for any one-step map: L-BFGS-B, Newton, Gauss–Newton or SLSQP.

For bound-only problems scipy L-BFGS-B with the exact gradient (predictor VJP; the
map's fused objective where it is a
:class:`~pinnpce.smpc.prediction.predictor.FusedObjectiveMap`, preconditioned by the Cholesky
factor of a :class:`~pinnpce.smpc.prediction.predictor.GaussNewtonHessianMap`), or, for a
:class:`~pinnpce.smpc.prediction.predictor.NewtonObjectiveMap` (the shift map of the uniform input),
the projected Newton update of :mod:`pinnpce.smpc.control.projected_newton` on its exact
separable cost, or, for a
:class:`~pinnpce.smpc.prediction.predictor.LinearizableMap` (the ``discretized`` map) with PCE
moments, the bounded Gauss–Newton real-time iteration of :mod:`pinnpce.smpc.control.gauss_newton`
or the SQP of :mod:`pinnpce.smpc.control.sqp` with no chance rows (``box_sqp``: box QPs of
the fixed Galerkin or linear-part Hessian, the exact gradient by one adjoint, no tangent
rollout; ``auto``'s choice where N·m <= GALERKIN_MAX_INPUTS and the nonlinearity is a
reaction, Allen–Cahn) (``smpc.optimizer``).
With chance constraints (``smpc.constrained_optimizer``): ``sqp``
(default), the SQP update of :mod:`pinnpce.smpc.control.sqp` (Gauss–Newton QPs on the rows
linearised with their exact Jacobian, solved by a warm-started dual active-set method,
DAQP or :mod:`pinnpce.smpc.control.active_set_qp` by ``smpc.qp_backend``, l1-merit line
search, the soft QP counted where a linearisation is infeasible), for the shift map (its
Gauss–Newton Hessian), the discretized map (its exact batched tangent rollout) and affine
maps; or ``slsqp``, scipy
SLSQP with exact constraint Jacobians (a :class:`~pinnpce.smpc.prediction.predictor.RowsJacobianMap`
gives them cheaply), also the route of a map with neither.
Move blocking, box bounds and warm starts as in :mod:`pinnpce.smpc.control.controller`; a
failed solve applies the shifted previous plan.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from pinnpce.smpc.control.controller import (
    HorizonController,
    SolveResult,
    blocking_matrix,
    evaluate_plan,
    moves_to_inputs,
    warm_moves,
)
from pinnpce.smpc.control.daqp_qp import QP_BACKENDS, CondensedQP, condensed_qp
from pinnpce.smpc.control.gauss_newton import (
    FixedHessianBoxModel,
    GaussNewtonResult,
    LinearPartHessian,
    TrackingResiduals,
    galerkin_linear_hessian,
    gauss_newton_solve,
    start_point,
)
from pinnpce.smpc.control.problem import ChanceConstraints, InputSet, MoveBlocking, TrackingCost
from pinnpce.smpc.control.projected_newton import projected_newton
from pinnpce.smpc.control.row_screening import screening_tau
from pinnpce.smpc.control.sqp import (
    AdjointModel,
    CallbackModel,
    JacobianModel,
    shift_working_set,
    sqp_solve,
)
from pinnpce.smpc.prediction.moments import ProjectionMoments
from pinnpce.smpc.prediction.predictor import (
    AffineMap,
    FusedObjectiveMap,
    GaussNewtonHessianMap,
    LinearizableMap,
    MomentPredictor,
    NewtonObjectiveMap,
    RowsJacobianMap,
)

__all__ = ["GradientController", "OPTIMIZERS", "CONSTRAINED_OPTIMIZERS"]

#: ``smpc.optimizer`` choices of the update without chance constraints
OPTIMIZERS = ("auto", "lbfgsb", "gauss_newton", "newton", "box_sqp")
#: ``smpc.constrained_optimizer`` choices of the update with chance constraints
CONSTRAINED_OPTIMIZERS = ("sqp", "slsqp")
#: the SQP's QP Hessian on the discretized map: "gauss_newton" (exact, one batched tangent
#: rollout of K directions per iteration), "linear_part" (the fixed exact Gauss–Newton
#: Hessian of the map's linear part 𝓛; ∇J and G by one batched adjoint rollout),
#: "galerkin" (the Gauss–Newton Hessian of the linearisation 𝓛 + 𝓜 g'(ū(x)) about the
#: update's first rollout, ū its mean over the horizon, Galerkin-projected on the low Fourier
#: modes: built once per update, kept for its iterations; for Allen–Cahn it sees the
#: reaction's damping 1 − 3u² that 𝓛 = ε∂² + 1 alone misses) or "auto" ("galerkin" where
#: N·m <= GALERKIN_MAX_INPUTS, else "linear_part"). All but "gauss_newton" keep the exact
#: ∇J and G, so the SQP converges to the same KKT point; only the iterations change.
SQP_DISCRETIZED_HESSIAN = "auto"
#: the largest N·m for which "auto" builds the Galerkin Hessian (its cost grows as N (N·m)²:
#: 4 ms CPU per update at N·m = 25·5, Allen–Cahn nx 256)
GALERKIN_MAX_INPUTS = 200
#: the Galerkin basis: the wave numbers 0..max(GALERKIN_MIN_MODE, 2 × the actuators' highest)
GALERKIN_MIN_MODE = 8

logger = logging.getLogger(__name__)


def _take_rows(jacobian: np.ndarray, index: np.ndarray | None) -> np.ndarray:
    """The rows W (|W|,) of G (p, K) -> (|W|, K) (all of them for None)."""
    return jacobian if index is None else jacobian[index]


def _box_sqp_wins(step_map: LinearizableMap, n_inputs: int) -> bool:
    """Whether ``auto`` takes ``box_sqp`` on the discretized map: the Galerkin Hessian is
    built (N·m = ``n_inputs`` <= GALERKIN_MAX_INPUTS) and the nonlinearity enters without a
    transport term (the flux factor 𝓜̂ (nk,) real: a reaction, Allen–Cahn's 𝓜 = 1).

    Measured (paper config): Allen–Cahn (25 × 5) 2.8-3.1 -> 2.2-2.5 s CPU per plant loop;
    KdV with 4 Fourier actuators (20 × 4, 𝓜 = −∂ₓ) slower (solve median 456 -> 703 ms,
    load 15) and its tracking 0.17 % worse, the transported state making the fixed
    Hessian about the horizon's mean state a poorer model than Gauss–Newton's."""
    if n_inputs > GALERKIN_MAX_INPUTS:
        return False
    flux = step_map.linear_step().flux
    return flux is not None and not np.any(np.imag(flux))


def _resolve_optimizer(optimizer: str, predictor: MomentPredictor, cost: TrackingCost,
                       n_inputs: int) -> str:
    """``smpc.optimizer`` checked against what the map allows (``auto`` resolved; on the
    discretized map ``box_sqp`` where :func:`_box_sqp_wins` for the horizon's inputs
    N·m = ``n_inputs``, else ``gauss_newton``)."""
    if optimizer not in OPTIMIZERS:
        raise ValueError(f"smpc.optimizer must be one of {', '.join(OPTIMIZERS)}, "
                         f"got {optimizer!r}")
    gn_capable = (isinstance(predictor.map, LinearizableMap)
                  and isinstance(predictor.moments, ProjectionMoments))
    newton_capable = (isinstance(predictor.map, NewtonObjectiveMap)
                      and predictor.map.fused_objective_applies(cost, predictor.moments))
    if optimizer == "auto":
        optimizer = (("box_sqp" if _box_sqp_wins(predictor.map, n_inputs) else "gauss_newton")
                     if gn_capable else "newton" if newton_capable else "lbfgsb")
    if optimizer in ("gauss_newton", "box_sqp") and not gn_capable:
        raise ValueError(f"smpc.optimizer: {optimizer!r} needs the discretized map "
                         "(smpc.map: discretized, or a non-uniform smpc.actuators.kind) and "
                         "PCE moments; use optimizer: lbfgsb for this map")
    if optimizer == "newton" and not newton_capable:
        raise ValueError("smpc.optimizer: 'newton' needs the shift map (the uniform input, "
                         "smpc.map: surrogate) with a uniform state weight and a scalar "
                         "input weight; use optimizer: lbfgsb for this map")
    return optimizer


class GradientController(HorizonController):
    """SMPC update by L-BFGS-B or Gauss–Newton (bounds only), SLSQP (chance constraints); exact
    derivatives throughout.

    Args:
        predictor: moment predictor (any one-step map; its optional abilities are the
            Protocols of :mod:`pinnpce.smpc.prediction.predictor`).
        cost, inputs, horizon, blocking, constraints: as :class:`QPController`.
        max_iter: optimizer iteration limit per update.
        tol: ``ftol`` of the optimizer (relative reduction of J).
        fast_path: use the map's exact fused ``tracking_objective`` where it is a
            :class:`~pinnpce.smpc.prediction.predictor.FusedObjectiveMap` that applies to the cost.
        precondition: precondition L-BFGS-B by the Gauss–Newton Hessian of a
            :class:`~pinnpce.smpc.prediction.predictor.GaussNewtonHessianMap` (shift map).
        optimizer: ``"lbfgsb"`` (scipy L-BFGS-B), ``"newton"`` (projected Newton on the exact
            separable cost of a :class:`~pinnpce.smpc.prediction.predictor.NewtonObjectiveMap`,
            the shift map) or ``"gauss_newton"`` (the bounded
            Gauss–Newton / real-time iteration of :mod:`pinnpce.smpc.control.gauss_newton`, for a
            :class:`~pinnpce.smpc.prediction.predictor.LinearizableMap`, i.e. the ``discretized``
            map,
            and :class:`~pinnpce.smpc.prediction.moments.ProjectionMoments`), ``"box_sqp"``
            (the same map: :meth:`_box_sqp`); ``"auto"``: on the discretized map box_sqp
            where :func:`_box_sqp_wins`, else gauss_newton; newton
            where the map allows it, else lbfgsb.
            Either way ``constrained_optimizer`` takes over when chance constraints are active.
        gn_max_iter, gn_cg_iter, gn_tol: Gauss–Newton iterations per update, CG products
            per iteration, and the relative reduction of J below which it stops.
        constrained_optimizer: ``"sqp"`` (:mod:`pinnpce.smpc.control.sqp`; ``max_iter`` SQP
            iterations, stop when the predicted merit decrease is below ``tol``·max(|J|, 1))
            or ``"slsqp"`` (scipy; ``max_iter``, ``ftol`` = ``tol``); a map that has neither
            a Gauss–Newton Hessian nor an exact linearisation takes SLSQP.
        slack_penalty: ρ of the soft QP where an SQP linearisation is infeasible.
        qp_backend: ``smpc.qp_backend``, the solver of the SQP's condensed QPs (``daqp``:
            :class:`~pinnpce.smpc.control.daqp_qp.DaqpQP`, ``active_set``:
            :class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQP`).
        row_screening: ``smpc.row_screening``, τ of the SQP's chance-row screening (only the
            rows with g > −τ and those kept before get Jacobian rows and QP rows, with the
            safeguard of :func:`~pinnpce.smpc.control.sqp.sqp_solve`; None or 0: all rows).
    """

    def __init__(
        self,
        predictor: MomentPredictor,
        cost: TrackingCost,
        inputs: InputSet,
        horizon: int,
        blocking: MoveBlocking | None = None,
        constraints: ChanceConstraints | None = None,
        *,
        max_iter: int,
        tol: float,
        optimizer: str,
        gn_max_iter: int,
        gn_cg_iter: int,
        gn_tol: float,
        constrained_optimizer: str,
        slack_penalty: float,
        qp_backend: str,
        row_screening: float | None = None,
        fast_path: bool = True,
        precondition: bool = True,
    ) -> None:
        self._set_problem(predictor, cost, inputs, horizon, blocking, constraints)
        if constrained_optimizer not in CONSTRAINED_OPTIMIZERS:
            raise ValueError("smpc.constrained_optimizer must be one of "
                             f"{', '.join(CONSTRAINED_OPTIMIZERS)}, got {constrained_optimizer!r}")
        if not float(slack_penalty) > 0:
            raise ValueError(f"smpc.slack_penalty must be > 0, got {slack_penalty}")
        self.constrained_optimizer = str(constrained_optimizer)
        self.slack_penalty = float(slack_penalty)
        if qp_backend not in QP_BACKENDS:
            raise ValueError(f"smpc.qp_backend must be one of {QP_BACKENDS}, got {qp_backend!r}")
        self.qp_backend = str(qp_backend)
        self.row_screening = screening_tau(row_screening)
        self._sqp_state: tuple | None = None  # (time index, p, K, working set) of the last SQP
        self._optimizer_choice = str(optimizer)
        optimizer = _resolve_optimizer(optimizer, predictor, cost, self.horizon * self.m)
        if min(int(gn_max_iter), int(gn_cg_iter)) < 1 or float(gn_tol) < 0:
            raise ValueError("smpc.gn_max_iter and smpc.gn_cg_iter must be >= 1 and smpc.gn_tol "
                             f">= 0, got {gn_max_iter}, {gn_cg_iter}, {gn_tol}")
        self.optimizer = optimizer
        # auto on the discretized map: box_sqp or gauss_newton chosen again for each solve's
        # horizon (best_open_loop solves the whole run with this controller)
        self._auto_discretized = (self._optimizer_choice == "auto"
                                  and optimizer in ("box_sqp", "gauss_newton"))
        self.gn_max_iter, self.gn_cg_iter, self.gn_tol = int(gn_max_iter), int(gn_cg_iter), \
            float(gn_tol)
        self._gn_precond: dict[tuple[int, int], tuple[TrackingCost, object]] = {}
        self._box_qp: dict[tuple[int, int], tuple[TrackingCost, CondensedQP]] = {}
        self._box_state: tuple | None = None  # (time index, K, working set) of the last box SQP
        self._linear_hessian: LinearPartHessian | None = None  # of the map's linear part
        self.n_evaluations = 0  # calls of objective() so far (SolveResult.evaluations)
        self._bounds: dict[int, tuple] = {}  # n_moves -> (lower, upper, scipy bounds)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        fused = (isinstance(predictor.map, FusedObjectiveMap)
                 and predictor.map.fused_objective_applies(cost, predictor.moments))
        self.fast_path = bool(fast_path and fused)
        self.precondition = bool(precondition)

    def optimizer_for(self, n_steps: int) -> str:
        """The bound-only optimizer of a solve over ``n_steps`` steps: ``auto`` on the
        discretized map re-resolved for N·m = n_steps·m (:func:`_box_sqp_wins`), else the
        resolved :attr:`optimizer`."""
        if not self._auto_discretized:
            return self.optimizer
        return "box_sqp" if _box_sqp_wins(self.predictor.map, n_steps * self.m) \
            else "gauss_newton"

    def optimizer_options(self) -> dict[str, object]:
        """The optimizer settings (keyword arguments of the constructor), to build a controller
        with the same options for another predictor (the Monte Carlo baseline)."""
        return {"max_iter": self.max_iter, "tol": self.tol, "optimizer": self.optimizer,
                "gn_max_iter": self.gn_max_iter, "gn_cg_iter": self.gn_cg_iter,
                "gn_tol": self.gn_tol, "constrained_optimizer": self.constrained_optimizer,
                "slack_penalty": self.slack_penalty, "qp_backend": self.qp_backend,
                "row_screening": self.row_screening}

    def objective(self, theta: np.ndarray, reference: np.ndarray, n_steps: int
                  ) -> tuple[float, np.ndarray]:
        """J(θ) and the exact ∂J/∂θ (chain rule through cost, moments and the map).

        ``theta``: the moves ``(n_moves·m,)`` (flattened), ``reference``: ``(N, n)`` at
        t_{k+1..k+N}, N = ``n_steps``; returns ``(J, ∂J/∂θ (n_moves·m,))``.
        """
        self.n_evaluations += 1
        v = moves_to_inputs(theta, self.blocking, n_steps, self.m)
        if self.fast_path:
            value, grad_v = self.predictor.map.tracking_objective(
                v, reference, self.cost, self.predictor.moments)
        else:
            pm = self.predictor.predict(v)
            value, g_mean, g_dev, g_v = self.cost.evaluate(pm.mean, pm.deviations, reference, v)
            grad_v = self.predictor.vjp(v, g_mean, g_dev) + g_v  # (N, m)
        if self.blocking.moves(n_steps) == n_steps:
            return value, grad_v.reshape(-1)
        b = blocking_matrix(self.blocking, n_steps, self.m)
        return value, b.T @ grad_v.reshape(-1)

    def constraint_values(self, theta: np.ndarray, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """g (N·q,) of eq. smpc_chance_tightened and its Jacobian (N·q, K) in ``theta`` θ (K,),
        exactly.

        The Jacobian of the rows C z at every member comes from the map's
        ``rows_jacobian`` when it has one (cheap, e.g. the shift map), otherwise
        from one VJP per (step, row).
        """
        assert self.constraints is not None
        rows = np.atleast_2d(self.constraints.rows)
        v = moves_to_inputs(theta, self.blocking, n_steps, self.m)
        pm = self.predictor.predict(v)
        row_mean = pm.mean @ rows.T  # (N, q)
        row_dev = pm.deviations @ rows.T  # (N, n_dev, q)
        g, _, dg_dev = self.constraints.evaluate(row_mean, row_dev)
        b = blocking_matrix(self.blocking, n_steps, self.m)
        jac_members = self._rows_jacobian(v, rows)  # (N, S, q, N·m)
        moments = self.predictor.moments
        jt = np.moveaxis(jac_members, -1, 1)  # (N, L, S, q)
        jac_mean = np.moveaxis(moments.mean(jt), 1, -1)  # (N, q, L)
        jac_dev = np.moveaxis(moments.deviations(jt), 1, -1)  # (N, n_dev, q, L)
        jac = jac_mean + np.einsum("iaq,iaql->iql", dg_dev, jac_dev)
        return g.reshape(-1), jac.reshape(-1, jac.shape[-1]) @ b

    def _rows_jacobian(self, v: np.ndarray, rows: np.ndarray) -> np.ndarray:
        step_map = self.predictor.map
        if isinstance(step_map, RowsJacobianMap):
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
                and isinstance(step_map, GaussNewtonHessianMap)):
            return scipy.optimize.minimize(fun, theta0, jac=True, method="L-BFGS-B",
                                           bounds=bounds, options=options)
        b = blocking_matrix(self.blocking, n_steps, self.m)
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

    def _newton(self, theta0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                reference: np.ndarray, n_steps: int):  # noqa: ANN202
        """The projected Newton update on the map's exact separable cost
        (:mod:`pinnpce.smpc.control.projected_newton`), warm-started from the shifted previous plan;
        with move blocking v = Bθ, ∇ = Bᵀ∇_v and H = Bᵀ H_v B. Each evaluation of J, ∇J
        and the curvature counts in ``n_evaluations``."""
        objective = self.predictor.map.newton_objective(reference, self.cost,
                                                        self.predictor.moments)
        blocked = self.blocking.moves(n_steps) < n_steps
        b = blocking_matrix(self.blocking, n_steps, self.m) if blocked else None

        def evaluate(theta: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
            self.n_evaluations += 1
            value, grad, curvature = objective.evaluate(theta if b is None else b @ theta)
            return value, grad if b is None else b.T @ grad, curvature

        def lift(hessian):  # noqa: ANN001, ANN202
            return (lambda aux: hessian(aux)) if b is None else (lambda aux: b.T @ hessian(aux) @ b)

        return projected_newton(evaluate, lift(objective.hessian), lift(objective.convex_hessian),
                                theta0, lower, upper, tol=self.tol, max_iter=self.max_iter)

    def _slsqp(self, fun, theta0, bounds, lower, upper, n_steps):  # noqa: ANN001, ANN202
        """SLSQP with the chance constraints; preconditioned like :meth:`_lbfgsb` where the map
        has a Gauss–Newton Hessian H = L Lᵀ: θ = L⁻ᵀ y, the constraints' Jacobian J L⁻ᵀ and
        the box bounds as linear rows of L⁻ᵀ (SLSQP starts from an identity Hessian, which is
        then the right scale: Burgers N = 100, 28 -> 4 iterations per update, same optimum).
        """
        cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

        def cons(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            key = th.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = self.constraint_values(th, n_steps)
            return cache[key]

        options = {"maxiter": self.max_iter, "ftol": self.tol}
        step_map = self.predictor.map
        if not (self.precondition and self.fast_path
                and isinstance(step_map, GaussNewtonHessianMap)):
            return scipy.optimize.minimize(
                fun, theta0, jac=True, method="SLSQP", bounds=bounds,
                constraints=[{"type": "ineq", "fun": lambda th: -cons(th)[0],
                              "jac": lambda th: -cons(th)[1]}], options=options)
        b = blocking_matrix(self.blocking, n_steps, self.m)
        hess = b.T @ step_map.gauss_newton_hessian(n_steps, self.cost, self.predictor.moments) @ b
        chol = np.linalg.cholesky(hess)
        inv_t = scipy.linalg.solve_triangular(chol, np.eye(chol.shape[0]), lower=True,
                                              trans="T")            # L⁻ᵀ: θ = L⁻ᵀ y

        def fun_y(y: np.ndarray) -> tuple[float, np.ndarray]:
            value, grad = fun(inv_t @ y)
            return value, inv_t.T @ grad

        constraints = [{"type": "ineq", "fun": lambda y: -cons(inv_t @ y)[0],
                        "jac": lambda y: -cons(inv_t @ y)[1] @ inv_t}]
        box = np.isfinite(lower) | np.isfinite(upper)
        if np.any(box):
            low, high = np.where(np.isfinite(lower), lower, -1e300), np.where(
                np.isfinite(upper), upper, 1e300)
            rows = inv_t[box]
            constraints.append({"type": "ineq",
                                "fun": lambda y: np.concatenate([rows @ y - low[box],
                                                                 high[box] - rows @ y]),
                                "jac": lambda y: np.concatenate([rows, -rows])})
        res = scipy.optimize.minimize(fun_y, chol.T @ theta0, jac=True, method="SLSQP",
                                      constraints=constraints, options=options)
        res.x = inv_t @ res.x
        return res

    def sqp_capable(self) -> bool:
        """Whether the SQP update applies to this map: the shift map's Gauss–Newton Hessian
        (fused objective), an exact linearisation (the discretized map) or an affine map."""
        step_map = self.predictor.map
        return bool((self.fast_path and isinstance(step_map, GaussNewtonHessianMap))
                    or isinstance(step_map, LinearizableMap | AffineMap))

    def _constraint_rows(self, theta: np.ndarray, n_steps: int
                         ) -> tuple[np.ndarray, Callable[[], np.ndarray]]:
        """g (N·q,) of eq. smpc_chance_tightened at θ (K,) and a function giving its Jacobian
        G (N·q, K) at the same θ (as :meth:`constraint_values`), or given W (|W|,) the rows W
        only (the SQP's row screening); the rows' node values from
        the map's ``rows_linearization`` where it has one (the shift map: no full
        prediction, and G contracted over the members before it is formed)."""
        assert self.constraints is not None
        step_map = self.predictor.map
        if not hasattr(step_map, "rows_linearization"):
            rows = np.atleast_2d(self.constraints.rows)
            pm = self.predictor.predict(moves_to_inputs(theta, self.blocking, n_steps, self.m))
            g = self.constraints.evaluate(pm.mean @ rows.T, pm.deviations @ rows.T)[0]
            return g.reshape(-1), lambda index=None: _take_rows(
                self.constraint_values(theta, n_steps)[1], index)
        v = moves_to_inputs(theta, self.blocking, n_steps, self.m)
        members, contract = step_map.rows_linearization(
            v, np.atleast_2d(self.constraints.rows))  # (N, S, q), W -> (N, q, N·m)
        moments = self.predictor.moments
        g, dg_mean, dg_dev = self.constraints.evaluate(moments.mean(members),
                                                       moments.deviations(members))

        def jacobian(index: np.ndarray | None = None) -> np.ndarray:
            # ∂g_iq/∂(C z_i^(j)): the moment maps' adjoints of ∂g/∂(Cμ) and ∂g/∂(C d)
            weights = moments.mean_adjoint(dg_mean) + moments.deviations_adjoint(dg_dev)
            jac = _take_rows(contract(weights).reshape(n_steps * self.constraints.n_rows, -1),
                             index)
            if self.blocking.moves(n_steps) == n_steps:
                return jac
            return jac @ blocking_matrix(self.blocking, n_steps, self.m)

        return g.reshape(-1), jacobian

    def _sqp_model(self, reference: np.ndarray, n_steps: int) -> CallbackModel | JacobianModel:
        """The SQP's model of this update (:mod:`pinnpce.smpc.control.sqp`): the shift map through
        the controller's exact evaluations and its Gauss–Newton Hessian Bᵀ H B, else the
        node states' exact Jacobian (tangent rollout, or the affine gain)."""
        step_map, m = self.predictor.map, self.m
        b = blocking_matrix(self.blocking, n_steps, m)
        assert self.constraints is not None
        if self.fast_path and isinstance(step_map, GaussNewtonHessianMap):
            hess = step_map.gauss_newton_hessian(n_steps, self.cost, self.predictor.moments)
            if b.shape[0] != b.shape[1]:  # move blocking (B = I otherwise: Bᵀ H B = H)
                hess = b.T @ hess @ b
            return CallbackModel(lambda th: self.objective(th, reference, n_steps),
                                 lambda th: self._constraint_rows(th, n_steps),
                                 condensed_qp(hess, self.qp_backend))
        r_half = self.cost.input_residual(n_steps, m, b)  # (N·m, K): Σ R v², v = Bθ

        if isinstance(step_map, LinearizableMap):
            directions = np.ascontiguousarray(b.T.reshape(b.shape[1], n_steps, m))

            def nodes(theta: np.ndarray) -> tuple[np.ndarray, object]:
                self.n_evaluations += 1
                lin = step_map.linearize(moves_to_inputs(theta, self.blocking, n_steps, m))
                return lin.states, lin

            def jacobian(lin: object) -> np.ndarray:
                return np.moveaxis(lin.jvp(directions), 0, -1)  # (N, S, n, K)

            if SQP_DISCRETIZED_HESSIAN in ("linear_part", "galerkin", "auto"):
                return AdjointModel(nodes, lambda lin, cot: lin.vjp(cot),
                                    self._sqp_linear_hessian(n_steps, b), b,
                                    self.predictor.moments, self.cost, reference, r_half,
                                    self.constraints)
        else:
            offset, gain = step_map.affine(n_steps)
            gain_b = gain @ b  # (N, S, n, K)
            gain_b.flags.writeable = False

            def nodes(theta: np.ndarray) -> tuple[np.ndarray, object]:
                self.n_evaluations += 1
                return offset + gain_b @ theta, None

            def jacobian(_: object) -> np.ndarray:
                return gain_b
        return JacobianModel(nodes, jacobian, self.predictor.moments, self.cost, reference,
                             r_half, self.constraints, qp_backend=self.qp_backend)

    def _sqp_linear_hessian(self, n_steps: int, b: np.ndarray, keep: dict | None = None
                            ) -> CondensedQP | Callable[[Any], CondensedQP]:
        """The QP of Bᵀ H B (K, K) for :class:`~pinnpce.smpc.control.sqp.AdjointModel`
        (B (N·m, K) the move blocking): H of the map's linear part (``linear_part``), or
        rollout -> the QP of the Galerkin Hessian about it (``galerkin``; see
        SQP_DISCRETIZED_HESSIAN)."""
        step_map, moments = self.predictor.map, self.predictor.moments
        kind = SQP_DISCRETIZED_HESSIAN
        if kind == "auto":
            kind = "galerkin" if n_steps * self.m <= GALERKIN_MAX_INPUTS else "linear_part"
        if self._linear_hessian is None:
            self._linear_hessian = LinearPartHessian(step_map.linear_step())
        step = self._linear_hessian.step
        if kind == "linear_part" or step.flux is None:
            key = (n_steps, b.shape[1])
            kept = None if keep is None else keep.get(key)
            if kept is not None and kept[0] is self.cost:
                return kept[1]
            qp = condensed_qp(b.T @ self._linear_hessian.hessian(n_steps, self.cost, moments)
                              @ b, self.qp_backend)
            if keep is not None:
                keep[key] = (self.cost, qp)
            return qp
        shapes = np.fft.irfft(step.shapes_hat, n=step.n_state, axis=-1)  # (m, nx)
        acted = np.flatnonzero(np.max(np.abs(step.shapes_hat), axis=0)
                               > 1e-12 * np.max(np.abs(step.shapes_hat)))
        max_mode = min(step.n_state // 2 - 1, max(GALERKIN_MIN_MODE, 2 * int(acted.max())))

        def about(lin: Any) -> CondensedQP:
            h = galerkin_linear_hessian(step.symbol, step.flux, lin.mean_nonlinearity_derivative(),
                                        shapes, step.h * step.substeps, n_steps, max_mode,
                                        self.cost, moments)
            return condensed_qp(b.T @ h @ b, self.qp_backend)

        return about

    def _sqp(self, theta0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
             reference: np.ndarray, n_steps: int):  # noqa: ANN202
        """The SQP update, warm-started from the shifted plan and the previous update's
        working set moved on by the steps since
        (:func:`pinnpce.smpc.control.sqp.shift_working_set`)."""
        assert self.constraints is not None
        n_rows = n_steps * self.constraints.n_rows
        k = theta0.size
        now = int(self.predictor.map.time_index)
        working_set = None
        if self._sqp_state is not None and now >= self._sqp_state[0]:
            then, rows_then, k_then, ws = self._sqp_state
            shift = now - then
            blocked = self.blocking.moves(n_steps) < n_steps
            working_set = shift_working_set(ws, rows_then, k_then, n_rows, k,
                                            shift * self.constraints.n_rows,
                                            0 if blocked else shift * self.m)
        res = sqp_solve(self._sqp_model(reference, n_steps), theta0, lower, upper,
                        penalty=self.slack_penalty, tol=self.tol, max_iter=self.max_iter,
                        working_set=working_set, row_screening=self.row_screening)
        self._sqp_state = (now, n_rows, k, res.working_set)
        if res.softened:
            logger.info("SQP update at k = %d: %d QP(s) infeasible, solved in soft form "
                        "(slack penalty %g)", now, res.softened, self.slack_penalty)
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
        b = blocking_matrix(self.blocking, n_steps, m) if blocked else None
        key = (n_steps, self.blocking.moves(n_steps))
        cached = self._gn_precond.get(key)
        precond = cached[1] if cached is not None and cached[0] is self.cost else None
        if precond is None:
            if self._linear_hessian is None:
                self._linear_hessian = LinearPartHessian(step_map.linear_step())
            if b is None:
                precond = self._linear_hessian.preconditioner(n_steps, self.cost, moments)
            else:
                h_lin = self._linear_hessian.hessian(n_steps, self.cost, moments)
                factor = scipy.linalg.cho_factor(b.T @ h_lin @ b, lower=True)
                precond = lambda x: scipy.linalg.cho_solve(factor, x)  # noqa: E731
            self._gn_precond[key] = (self.cost, precond)
        residuals = TrackingResiduals(step_map, moments, self.cost, reference)
        return gauss_newton_solve(
            residuals, theta0, lower, upper,
            to_inputs=lambda th: moves_to_inputs(th, self.blocking, n_steps, m),
            to_moves=(lambda g: g.reshape(-1)) if b is None else (lambda g: b.T @ g.reshape(-1)),
            precond=precond,
            max_iter=max(self.gn_max_iter, 20) if cold else self.gn_max_iter,
            cg_max_iter=max(self.gn_cg_iter, 20) if cold else self.gn_cg_iter,
            tol=min(self.gn_tol, 1e-8) if cold else self.gn_tol)

    def _box_sqp(self, theta0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 reference: np.ndarray, n_steps: int, cold: bool = False):  # noqa: ANN202
        """The bound-only update by :func:`~pinnpce.smpc.control.sqp.sqp_solve` with no rows
        (:class:`~pinnpce.smpc.control.gauss_newton.FixedHessianBoxModel`: box QPs of a fixed
        Hessian, exact gradient), warm-started from the shifted plan and the previous
        update's active bounds moved on by the steps since."""
        m = self.m
        blocked = self.blocking.moves(n_steps) < n_steps
        b = blocking_matrix(self.blocking, n_steps, m)
        residuals = TrackingResiduals(self.predictor.map, self.predictor.moments, self.cost,
                                      reference)
        to_inputs = lambda th: moves_to_inputs(th, self.blocking, n_steps, m)  # noqa: E731
        to_moves = (lambda g: b.T @ g.reshape(-1)) if blocked else (lambda g: g.reshape(-1))
        theta, first = start_point(residuals, to_inputs, theta0, lower, upper)
        if not np.isfinite(first.value):
            raise FloatingPointError("non-finite prediction at the warm and the zero plan")
        model = FixedHessianBoxModel(residuals, to_inputs, to_moves,
                                     self._sqp_linear_hessian(n_steps, b, self._box_qp), first)
        now, k = int(self.predictor.map.time_index), theta.size
        working_set = None
        if self._box_state is not None and now >= self._box_state[0] and not cold:
            then, k_then, ws = self._box_state
            working_set = shift_working_set(ws, 0, k_then, 0, k, 0,
                                            0 if blocked else (now - then) * m)
        res = sqp_solve(model, theta, lower, upper, penalty=self.slack_penalty, tol=self.tol,
                        max_iter=self.max_iter, working_set=working_set)
        self._box_state = (now, k, res.working_set)
        return res

    def _optimize(self, theta0: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  bounds: list, reference: np.ndarray, n_steps: int, cold: bool
                  ) -> tuple[bool, str, object]:
        """(ok, status, result) of the update's optimizer from θ₀ (K,) in the box l, u (K,)
        (``bounds`` scipy's pairs), reference (N, n); ``cold``: no warm plan."""
        fun = lambda th: self.objective(th, reference, n_steps)  # noqa: E731
        try:
            optimizer = self.optimizer_for(n_steps)
            if self.constraints is None and optimizer == "newton":
                res = self._newton(theta0, lower, upper, reference, n_steps)
            elif self.constraints is None and optimizer == "box_sqp":
                res = self._box_sqp(theta0, lower, upper, reference, n_steps, cold=cold)
            elif self.constraints is None and optimizer == "gauss_newton":
                res = self._gauss_newton(theta0, lower, upper, reference, n_steps, cold=cold)
            elif self.constraints is None:
                res = self._lbfgsb(fun, theta0, bounds, lower, upper, n_steps)
            elif self.constrained_optimizer == "sqp" and self.sqp_capable():
                res = self._sqp(theta0, lower, upper, reference, n_steps)
            else:
                res = self._slsqp(fun, theta0, bounds, lower, upper, n_steps)
            ok = bool(np.all(np.isfinite(res.x)) and np.isfinite(res.fun))
            status = "optimal" if res.success else f"stopped: {res.message}"
            if getattr(res, "infeasible", False):
                status = "softened"  # the exact-penalty minimiser of infeasible rows
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as err:
            logger.warning("gradient SMPC solve failed: %s", err)
            return False, "error", None
        return ok, status, res

    def solve(self, reference: np.ndarray, warm: np.ndarray | None = None) -> SolveResult:
        """One update: reference (N, n) at t_{k+1..k+N}; returns the optimal plan (N, m).

        ``warm``: ``(N', m)`` the previous plan, any length (None or empty: a cold start).
        """
        start = time.perf_counter()
        evaluations_before = self.n_evaluations
        n_steps = self.horizon_now()
        reference = np.asarray(reference, dtype=np.float64)[:n_steps]
        n_moves = self.blocking.moves(n_steps)
        theta0 = warm_moves(warm, n_moves, self.m, self.inputs).reshape(-1)
        if n_moves not in self._bounds:
            lower = np.tile(np.atleast_1d(self.inputs.lower), n_moves)
            upper = np.tile(np.atleast_1d(self.inputs.upper), n_moves)
            self._bounds[n_moves] = (lower, upper, list(zip(lower, upper, strict=True)))
        lower, upper, bounds = self._bounds[n_moves]
        ok, status, res = self._optimize(theta0, lower, upper, bounds, reference, n_steps,
                                         cold=warm is None or not len(warm))
        if ok and res is not None:
            v = moves_to_inputs(self.inputs.clip(res.x.reshape(-1, self.m)), self.blocking,
                                 n_steps, self.m)
            iterations = int(getattr(res, "nit", 0) or 0)
        else:
            logger.warning("applying the shifted previous plan (%s)", status)
            v = moves_to_inputs(warm_moves(warm, n_steps, self.m, self.inputs),
                                 MoveBlocking(), n_steps, self.m)
            status, iterations = "fallback", 0
        if self.fast_path and self.constraints is None and status != "fallback":
            cost, slack_max = float(res.fun), 0.0
        elif status != "fallback" and hasattr(res, "max_violation"):  # SQP: J, g at the plan
            cost, slack_max = float(res.fun), max(0.0, float(res.max_violation))
        else:
            cost, slack_max = evaluate_plan(self.predictor, self.cost, self.constraints, v,
                                            reference)
        route = self.optimizer_for(n_steps) if self.constraints is None else (
            "sqp" if self.constrained_optimizer == "sqp" and self.sqp_capable() else "slsqp")
        return SolveResult(v, cost, status, time.perf_counter() - start, slack_max, iterations,
                           self.n_evaluations - evaluations_before,
                           int(getattr(res, "softened", 0) or 0) if res is not None else 0,
                           route=route,
                           rows_linearized=int(getattr(res, "rows_linearized", 0) or 0))
