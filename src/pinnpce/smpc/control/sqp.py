"""Sequential quadratic programming for the chance-constrained SMPC update on any one-step map.

The update minimises the cost J(θ) of eq. smpc_cost over the free moves θ (K,) subject to
the input box l ≤ θ ≤ u (eq. smpc_input) and the tightened chance rows
g(θ) ≤ 0 (eq. smpc_chance_tightened, g (p,) = (N·q,), step-major). Each iteration at θ_k
solves the condensed QP

    min_d ½ dᵀ H d + ∇J(θ_k)ᵀ d   s.t.  l − θ_k ≤ d ≤ u − θ_k,   g(θ_k) + G(θ_k) d ≤ 0,

G = ∂g/∂θ the exact Jacobian of the rows (through the map and the back-off; the ``pce``
back-off is linear in the row's expansion with weights fixed on each piece, so G is its
exact derivative there) and H the Gauss–Newton Hessian of J (J = ‖r(θ)‖², H = 2 JᵣᵀJᵣ:
the map's ``gauss_newton_hessian`` for the shift map, the exact Jacobian of the node
states otherwise), by a warm-started dual active-set method: DAQP
(:mod:`pinnpce.smpc.control.daqp_qp`) or the own one of
:mod:`pinnpce.smpc.control.active_set_qp` (``smpc.qp_backend``). Where that QP is
infeasible (no input satisfies the linearised rows) or its iteration cap runs out, the
soft form (slacks with the exact l1 penalty ρ = ``smpc.slack_penalty``) is solved
instead, by the same backend, and counted. The step is globalised by a backtracking
(Armijo) line search on the l1 exact-penalty merit
φ(θ) = J(θ) + μ Σ max(g(θ), 0), μ ≥ 1.1 max λ (the QP multipliers; never decreased), and
the iteration stops when the predicted merit decrease falls below ``tol``·max(|J|, 1).
For an affine map with linear rows (the NS amplitude map with the ``pce`` back-off) the
QP is the update itself: the first step is exact and the second confirms it.
With ``smpc.row_screening`` τ > 0 the models that say ``screens_rows`` (the discretized
map's :class:`AdjointModel`, one adjoint cotangent per row) linearise only a working set W
of the rows (g > −τ, and those kept before), the QP carrying G_W alone; the exact values of
all rows at every trial point guard it (:func:`sqp_solve`), so the update still stops at
a KKT point of the full problem.

Models (what one iteration needs from the map), :class:`CallbackModel` (J, ∇J and g, G
from the controller's exact evaluations, a fixed H: the shift map) and
:class:`JacobianModel` (everything from one exact linearisation of the node states:
the discretized map's batched tangent rollout, or the gain of an affine map).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce.smpc.control.active_set_qp import ActiveSetQP, ActiveSetQPResult, soften
from pinnpce.smpc.control.daqp_qp import CondensedQP, DaqpQP, condensed_qp
from pinnpce.smpc.control.problem import ChanceConstraints
from pinnpce.smpc.control.row_screening import RowScreen
from pinnpce.smpc.tracking_cost import TrackingCost

__all__ = ["SQPPoint", "SQPResult", "CallbackModel", "JacobianModel", "AdjointModel",
           "AffineMomentsModel", "sqp_solve",
           "shift_working_set"]

#: Armijo constant and the most step halvings of the line search
ARMIJO = 1e-4
MAX_HALVINGS = 30


@dataclass
class SQPPoint:
    """J, ∇J (K,), g (p,), G (p, K) or its screened rows G_W (|W|, K) and the QP at θ (K,).

    Attributes:
        theta: θ (K,).
        value: J(θ).
        gradient: ∇J (K,) (None until linearised).
        rows: g (p,), every row (the exact evaluation).
        jacobian: G (p, K), or G_W (|W|, K) the rows ``row_index`` only (None until
            linearised).
        row_index: W (|W|,) the ascending indices of the linearised rows (None: all p).
        qp: the QP object of H (K, K): :class:`~pinnpce.smpc.control.daqp_qp.DaqpQP` or
            :class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQP`.
        data: what the model keeps to linearise at this point without recomputing.
    """

    theta: np.ndarray
    value: float
    rows: np.ndarray
    gradient: np.ndarray | None = None
    jacobian: np.ndarray | None = None
    qp: CondensedQP | None = None
    data: Any = None
    row_index: np.ndarray | None = None


@dataclass(frozen=True)
class SQPResult:
    """The SQP update: θ (K,), J(θ), iterations, QP dual steps, soft QPs, final working set.

    ``softened``: QP subproblems solved in soft form (slack fallbacks); ``infeasible``:
    the returned plan still violates a row by more than 1e-8 (the exact-penalty minimiser
    of an infeasible linearisation); ``working_set`` (|W|,) the last QP's, indices into
    [G; I; −I] of all p rows (the warm start of the next update); ``rows_linearized``:
    the chance rows' Jacobian rows formed over the update's ``linearizations`` (p each
    without row screening); ``screen_resolves``: QPs re-solved at the same point after the
    screening safeguard added rows (:func:`sqp_solve`).
    """

    x: np.ndarray
    fun: float
    nit: int
    qp_iterations: int
    softened: int
    infeasible: bool
    success: bool
    message: str
    working_set: np.ndarray
    max_violation: float
    rows_linearized: int = 0
    linearizations: int = 0
    screen_resolves: int = 0


class CallbackModel:
    """J, ∇J and g, G from callbacks and one fixed Hessian (the shift map's Gauss–Newton H).

    Args:
        objective: θ (K,) -> (J, ∇J (K,)).
        rows: θ (K,) -> (g (p,), a function returning G (p, K) at the same θ, or, called
            with W (|W|,) ascending row indices, G_W (|W|, K) those rows only).
        hessian: H (K, K), positive definite, or its QP object (ActiveSetQP or DaqpQP).
        qp_backend: ``smpc.qp_backend`` of the QP of an H given as an array (None: only a
            QP object is accepted).
        screens_rows: whether :func:`sqp_solve`'s row screening applies (the Jacobian
            function then takes W). The controller leaves it off for the shift map: its G
            costs little beside g and the back-off, and screening measured no faster there
            (Burgers 5.8 ms either way, KdV 3.4 -> 3.6 ms per constrained update).
    """

    def __init__(self, objective: Callable[[np.ndarray], tuple[float, np.ndarray]],
                 rows: Callable[[np.ndarray], tuple[np.ndarray, Callable[..., np.ndarray]]],
                 hessian: np.ndarray | CondensedQP, qp_backend: str | None = None,
                 screens_rows: bool = False) -> None:
        self._objective, self._rows = objective, rows
        self.qp = hessian if isinstance(hessian, (ActiveSetQP, DaqpQP)) else condensed_qp(
            hessian, qp_backend)
        self.screens_rows = bool(screens_rows)

    def evaluate(self, theta: np.ndarray) -> SQPPoint:
        """J and g at ``theta`` θ (K,) (the line search's trial point)."""
        value, grad = self._objective(theta)
        g, jacobian = self._rows(theta)
        return SQPPoint(theta, float(value), np.asarray(g), data=(grad, jacobian))

    def linearize(self, point: SQPPoint, rows: np.ndarray | None = None) -> SQPPoint:
        """Fill ∇J (K,), G (p, K) and the QP of an evaluated point; ``rows`` W (|W|,)
        ascending: G_W (|W|, K) only (the rows callback's Jacobian function is then called
        with W)."""
        point.gradient, jacobian = point.data
        point.jacobian = jacobian() if rows is None else jacobian(rows)
        point.row_index = rows
        point.qp = self.qp
        return point


class JacobianModel:
    """Everything from the node states z(θ) (N, S, n) and their exact Jacobian (N, S, n, K).

    J = ‖r‖², r = [√(w q) ⊙ (μ − ref); √(ρ' w q) ⊙ d; R½ θ] (eq. smpc_cost, the residual
    form of :class:`~pinnpce.smpc.control.qp_controller.QPController`), ∇J = 2 Jᵣᵀ r and
    H = 2 JᵣᵀJᵣ (Gauss–Newton; exact for an affine map); g, G through the moment map and
    :meth:`~pinnpce.smpc.control.problem.ChanceConstraints.evaluate`.

    Args:
        nodes: θ (K,) -> (z (N, S, n), handle): the predicted node states and what
            ``jacobian`` needs.
        jacobian: handle -> ∂z/∂θ (N, S, n, K).
        moments: the moment map (``mean``, ``deviations`` over the member axis).
        cost: the tracking cost (Q diag (n,), R diag (m,), ρ', terminal factor).
        reference: (N, n) r at t_{k+1..k+N}.
        r_half: R½ (n_r, K), the input residual r_v = R½ θ.
        constraints: the chance constraints (rows C (q, n)).
        hessian_cache: a dict the model may keep the last QP object in, keyed by the
            Jacobian's identity (an affine map hands out one read-only gain).
        qp_backend: ``smpc.qp_backend``, the backend of the QPs this model forms
            (:func:`~pinnpce.smpc.control.daqp_qp.condensed_qp`; None in the subclasses
            that are given their QP).
    """

    def __init__(self, nodes: Callable[[np.ndarray], tuple[np.ndarray, Any]],
                 jacobian: Callable[[Any], np.ndarray], moments: Any, cost: TrackingCost,
                 reference: np.ndarray, r_half: np.ndarray, constraints: ChanceConstraints,
                 hessian_cache: dict | None = None, qp_backend: str | None = None) -> None:
        self._nodes, self._jacobian, self.moments = nodes, jacobian, moments
        self.qp_backend = qp_backend
        self.reference = np.asarray(reference, dtype=np.float64)
        self.scale_mean, self.scale_dev = cost.residual_scales(*self.reference.shape)  # (N, n)
        self.r_half = np.asarray(r_half, dtype=np.float64)
        self.constraints = constraints
        self.c_rows = np.atleast_2d(np.asarray(constraints.rows, dtype=np.float64))
        self._cache = {} if hessian_cache is None else hessian_cache

    def evaluate(self, theta: np.ndarray) -> SQPPoint:
        """J and g at ``theta`` θ (K,) (one forward prediction)."""
        z, handle = self._nodes(theta)
        mean, dev = self.moments.mean(z), self.moments.deviations(z)
        res_mean = self.scale_mean * (mean - self.reference)
        res_dev = self.scale_dev[:, None, :] * dev
        res_v = self.r_half @ theta
        value = float(np.sum(res_mean**2) + np.sum(res_dev**2) + res_v @ res_v)
        g, _, dg_dev = self.constraints.evaluate(mean @ self.c_rows.T, dev @ self.c_rows.T)
        return SQPPoint(theta, value, g.reshape(-1),
                        data=(handle, res_mean, res_dev, res_v, dg_dev))

    def linearize(self, point: SQPPoint) -> SQPPoint:
        """Fill ∇J (K,), G (p, K) and the QP of H (K, K) at an evaluated point."""
        handle, res_mean, res_dev, res_v, dg_dev = point.data
        jac = self._jacobian(handle)                                   # (N, S, n, K)
        jt = np.moveaxis(jac, -1, 1)                                   # (N, K, S, n)
        mean_gain = np.moveaxis(self.moments.mean(jt), 1, -1)          # (N, n, K)
        dev_gain = np.moveaxis(self.moments.deviations(jt), 1, -1)     # (N, n_dev, n, K)
        k = jac.shape[-1]
        a = np.vstack([(self.scale_mean[:, :, None] * mean_gain).reshape(-1, k),
                       (self.scale_dev[:, None, :, None] * dev_gain).reshape(-1, k),
                       self.r_half])
        r = np.concatenate([res_mean.reshape(-1), res_dev.reshape(-1), res_v])
        point.gradient = 2.0 * (a.T @ r)
        cached = self._cache.get("qp")
        if cached is not None and cached[0] is jac:
            point.qp = cached[1]
        else:
            point.qp = condensed_qp(2.0 * (a.T @ a), self.qp_backend)
            if not jac.flags.writeable:  # only a read-only Jacobian is safe to key by identity
                self._cache["qp"] = (jac, point.qp)
        k_mean = np.einsum("qn,ink->iqk", self.c_rows, mean_gain)      # (N, q, K)
        k_dev = np.einsum("qn,iank->iaqk", self.c_rows, dev_gain)      # (N, n_dev, q, K)
        point.jacobian = (k_mean + np.einsum("iaq,iaqk->iqk", dg_dev, k_dev)).reshape(-1, k)
        return point


class AdjointModel(JacobianModel):
    """:class:`JacobianModel` with a fixed Hessian and ∇J, G from one batched adjoint rollout.

    For a map whose full node-state Jacobian costs K tangent rollouts (the discretized
    map): the QP's H is a fixed positive definite matrix (the exact Gauss–Newton Hessian
    of the map's linear part, :class:`~pinnpce.smpc.control.gauss_newton.LinearPartHessian`,
    either of 𝓛 alone or of the constant-coefficient linearisation about the update's
    first rollout, built then by ``hessian(handle)`` and kept for the update), and
    the cost gradient and the p = N·q constraint rows' gradients are the exact
    vector–Jacobian products of 1 + p cotangents (N, 1 + p, S, n), one adjoint rollout.
    The SQP then converges to the same KKT point (exact ∇J and G), in more iterations of
    lower cost.

    Args:
        nodes: θ (K,) -> (z (N, S, n), handle) as :class:`JacobianModel`.
        adjoint: (handle, cotangents (N, B, S, n)) -> (N, B, m) the batched VJP in v.
        hessian: the QP of H (K, K), or handle -> that QP (called once, at the first
            linearised point).
        blocking: B (N·m, K) with vec(v) = B θ.
        moments, cost, constraints: as :class:`JacobianModel`.
        reference: (N, n) r at t_{k+1..k+N}.
        r_half: R½ (n_r, K).
    """

    def __init__(self, nodes: Callable[[np.ndarray], tuple[np.ndarray, Any]],
                 adjoint: Callable[[Any, np.ndarray], np.ndarray],
                 hessian: CondensedQP | Callable[[Any], CondensedQP],
                 blocking: np.ndarray, moments: Any, cost: TrackingCost,
                 reference: np.ndarray, r_half: np.ndarray,
                 constraints: ChanceConstraints) -> None:
        super().__init__(nodes, lambda _: np.zeros(0), moments, cost, reference, r_half,
                         constraints)
        self._adjoint, self.blocking = adjoint, np.asarray(blocking)
        self.qp: CondensedQP | None = hessian if isinstance(hessian, (ActiveSetQP, DaqpQP)) \
            else None
        self._hessian_of = hessian

    #: G costs one adjoint cotangent per row: the row screening of :func:`sqp_solve` applies
    screens_rows = True

    def linearize(self, point: SQPPoint, rows: np.ndarray | None = None) -> SQPPoint:
        """Fill ∇J (K,), G (p, K) (one batched adjoint) and the fixed QP at a point;
        ``rows`` W (|W|,) ascending: G_W (|W|, K), only those rows' cotangents batched."""
        handle, res_mean, res_dev, res_v, dg_dev = point.data
        n_steps, n_rows = dg_dev.shape[0], dg_dev.shape[2]
        z_cost = (self.moments.mean_adjoint(2.0 * self.scale_mean * res_mean)
                  + self.moments.deviations_adjoint(2.0 * self.scale_dev[:, None, :] * res_dev))
        weights = (self.moments.mean_adjoint(np.ones((n_steps, n_rows)))
                   + self.moments.deviations_adjoint(dg_dev))               # (N, S, q)
        n_members, n = z_cost.shape[1], z_cost.shape[2]
        index = np.arange(n_steps * n_rows) if rows is None else np.asarray(rows)
        step, row = np.divmod(index, n_rows)
        # batch: the cost, then the rows of the last step first (ordered by last non-zero
        # step, descending: the adjoint sweep skips those not started)
        order = np.lexsort((row, -step))
        cot = np.zeros((n_steps, 1 + index.size, n_members, n))
        cot[:, 0] = z_cost
        cot[step[order], 1 + np.arange(index.size)] = (weights[step[order], :, row[order], None]
                                                       * self.c_rows[row[order]][:, None, :])
        out = self._adjoint(handle, cot)                                     # (N, B, m)
        b = self.blocking
        point.gradient = b.T @ out[:, 0].reshape(-1) + 2.0 * (self.r_half.T @ res_v)
        rows_v = np.empty((index.size, out.shape[0] * out.shape[2]))         # (|W|, N·m)
        rows_v[order] = np.moveaxis(out[:, 1:], 1, 0).reshape(rows_v.shape)
        point.jacobian = rows_v @ b
        point.row_index = rows
        if self.qp is None:
            self.qp = self._hessian_of(handle)
        point.qp = self.qp
        return point


class AffineMomentsModel(JacobianModel):
    """:class:`JacobianModel` of a map affine in θ, given its moments' offsets and gains.

    μ(θ) = μ₀ + M θ, d(θ) = d₀ + D θ (the condensed data of
    :class:`~pinnpce.smpc.control.qp_controller.QPController`); J = ‖r‖² is then exactly quadratic
    and H = 2 AᵀA exact, A the stacked residual gains; only the back-off's linear
    weights (``pce``) or its curvature (``gaussian``, ``cantelli``) are re-linearised.

    Args:
        mean0: μ₀ (N, n); mean_gain: M (N, n, K); dev0: d₀ (N, n_dev, n);
        dev_gain: D (N, n_dev, n, K); qp: the QP of H = 2 AᵀA (K, K) (kept by the caller
        while the gains hold; None: the caller sets it from :meth:`hessian` before solving);
        cost, reference (N, n), r_half (n_r, K), constraints: as
        :class:`JacobianModel`.
    """

    #: H is the exact Hessian of J and the ``pce`` rows are affine while the back-off's
    #: weights hold: :func:`sqp_solve` may stop after a full step that is a KKT point
    exact_qp = True

    def __init__(self, mean0: np.ndarray, mean_gain: np.ndarray, dev0: np.ndarray,
                 dev_gain: np.ndarray, qp: CondensedQP | None, cost: TrackingCost,
                 reference: np.ndarray, r_half: np.ndarray,
                 constraints: ChanceConstraints) -> None:
        super().__init__(lambda th: (th, None), lambda _: np.zeros(0), None, cost, reference,
                         r_half, constraints)
        self.mean0, self.mean_gain, self.dev0, self.dev_gain = mean0, mean_gain, dev0, dev_gain
        self.qp = qp
        self.k_mean = np.einsum("qn,ink->iqk", self.c_rows, mean_gain)    # (N, q, K)
        self.k_dev = np.einsum("qn,iank->iaqk", self.c_rows, dev_gain)    # (N, n_dev, q, K)
        k = mean_gain.shape[-1]
        self._a = np.vstack([(self.scale_mean[:, :, None] * mean_gain).reshape(-1, k),
                             (self.scale_dev[:, None, :, None] * dev_gain).reshape(-1, k),
                             self.r_half])

    def evaluate(self, theta: np.ndarray) -> SQPPoint:
        """J and g at ``theta`` θ (K,)."""
        mean = self.mean0 + self.mean_gain @ theta
        dev = self.dev0 + self.dev_gain @ theta
        res_mean = self.scale_mean * (mean - self.reference)
        res_dev = self.scale_dev[:, None, :] * dev
        res_v = self.r_half @ theta
        value = float(np.sum(res_mean**2) + np.sum(res_dev**2) + res_v @ res_v)
        g, _, dg_dev = self.constraints.evaluate(mean @ self.c_rows.T, dev @ self.c_rows.T)
        return SQPPoint(theta, value, g.reshape(-1), data=(None, res_mean, res_dev, res_v,
                                                           dg_dev))

    def linearize(self, point: SQPPoint) -> SQPPoint:
        """Fill ∇J (K,), G (p, K) and the (fixed) QP at an evaluated point."""
        _, res_mean, res_dev, res_v, dg_dev = point.data
        r = np.concatenate([res_mean.reshape(-1), res_dev.reshape(-1), res_v])
        point.gradient = 2.0 * (self._a.T @ r)
        k = self.mean_gain.shape[-1]
        point.jacobian = (self.k_mean + np.einsum("iaq,iaqk->iqk", dg_dev, self.k_dev)
                          ).reshape(-1, k)
        point.qp = self.qp
        return point

    def hessian(self) -> np.ndarray:
        """H = 2 AᵀA (K, K) of the exact quadratic cost."""
        return 2.0 * (self._a.T @ self._a)


#: relative KKT residual under which a full step of an exact QP is taken as the solution
KKT_TOL = 1e-10


def _kkt_holds(before: SQPPoint, after: SQPPoint, lam: np.ndarray, bound_lam: np.ndarray,
               lower: np.ndarray, upper: np.ndarray) -> bool:
    """Whether the linearised point ``after`` is a KKT point of the update's problem with the
    multipliers λ (p,) and bound multipliers ν (K,) (positive at an upper bound) of the QP
    solved at ``before``: the rows' linearisation unchanged (G bitwise equal: the ``pce``
    back-off's weights held), ∇J + Gᵀλ + ν = 0, g ≤ 0, λ_j > 0 only on rows with g_j = 0
    and ν_i ≠ 0 only at a bound, each to :data:`KKT_TOL` relative; l, u (K,) the bounds.

    For a model whose QP is the problem itself where G holds (``exact_qp``: H the exact
    Hessian of a quadratic J), the next SQP iteration would then solve for d = 0 and stop.
    """
    assert before.jacobian is not None and after.jacobian is not None
    assert after.gradient is not None
    if not np.array_equal(after.jacobian, before.jacobian):
        return False
    row_force = after.jacobian.T @ lam
    residual = after.gradient + row_force + bound_lam
    scale = max(1.0, float(np.max(np.abs(after.gradient))), float(np.max(np.abs(row_force))),
                float(np.max(np.abs(bound_lam))))
    if float(np.max(np.abs(residual))) > KKT_TOL * scale:
        return False
    rows = after.rows
    row_tol = KKT_TOL * (1.0 + float(np.max(np.abs(rows), initial=0.0)))
    if float(np.max(rows, initial=0.0)) > row_tol or np.any((lam > 0) & (rows < -row_tol)):
        return False
    theta = after.theta
    gap = KKT_TOL * (1.0 + np.abs(theta))
    return not (np.any((bound_lam > 0) & (theta < upper - gap))
                or np.any((bound_lam < 0) & (theta > lower + gap)))


def _violation(rows: np.ndarray) -> float:
    return float(np.sum(np.maximum(rows, 0.0)))


def _solve_subproblem(point: SQPPoint, rows: np.ndarray, lower: np.ndarray,
                      upper: np.ndarray, penalty: float, working_set: np.ndarray | None,
                      max_qp_iter: int | None
                      ) -> tuple[np.ndarray, np.ndarray, ActiveSetQPResult, bool]:
    """(d (K,), λ (|W|,), the QP result, softened) of one SQP iteration on the rows g_W
    (|W|,) = ``rows`` of ``point.jacobian`` G_W (|W|, K)."""
    assert point.qp is not None and point.gradient is not None and point.jacobian is not None
    lo, hi = lower - point.theta, upper - point.theta
    res = point.qp.solve(point.gradient, lo, hi, point.jacobian, -rows, working_set,
                         max_qp_iter)
    if res.optimal:
        return res.x, res.multipliers, res, False
    k, p = point.theta.size, rows.size
    h_y, g_y, l_y, u_y, a_y = soften(point.qp.hessian, point.gradient, lo, hi, point.jacobian,
                                     penalty)
    soft = type(point.qp)(h_y).solve(g_y, l_y, u_y, a_y, -rows, None,  # same backend
                                     None if max_qp_iter is None else 4 * max_qp_iter)
    # the soft problem's bounds are indexed over (x, s): map x's back, drop the slacks'
    ws = soft.working_set
    n_y = k + p
    mapped = np.concatenate([ws[ws < p],
                             ws[(ws >= p) & (ws < p + k)],
                             ws[(ws >= p + n_y) & (ws < p + n_y + k)] - n_y + k])
    soft_res = ActiveSetQPResult(soft.x[:k], soft.multipliers, soft.bound_multipliers[:k],
                                 mapped.astype(np.int64), res.iterations + soft.iterations,
                                 soft.status)
    if not soft.optimal:
        raise np.linalg.LinAlgError(f"soft QP: {soft.status}")
    return soft.x[:k], soft.multipliers, soft_res, True


def _line_search(model: CallbackModel | JacobianModel, point: SQPPoint, d: np.ndarray,
                 slope: float, mu: float, viol: float, lower: np.ndarray, upper: np.ndarray,
                 track_rows: bool = False) -> tuple[SQPPoint | None, np.ndarray]:
    """The Armijo backtracking on φ = J + μ Σ max(g, 0) along d (K,) from ``point`` (the first
    trial with φ ≤ φ(θ) + ARMIJO·α·slope, α = 1, ½, …), or None after MAX_HALVINGS; and,
    with ``track_rows``, the largest g (p,) of each row over the trials evaluated."""
    merit = point.value + mu * viol
    alpha = 1.0
    worst = np.full(point.rows.shape, -np.inf)
    for _ in range(MAX_HALVINGS):
        candidate = model.evaluate(np.clip(point.theta + alpha * d, lower, upper))
        if track_rows:
            np.maximum(worst, candidate.rows, out=worst)
        if candidate.value + mu * _violation(candidate.rows) <= merit + ARMIJO * alpha * slope:
            return candidate, worst
        alpha *= 0.5
    return None, worst


class _Linearizer:
    """The model's linearisation on the working set of a :class:`RowScreen` (rule (a) of
    :func:`sqp_solve`: the rows with g > −τ at the point join W first), counted."""

    def __init__(self, model: CallbackModel | JacobianModel, screen: RowScreen) -> None:
        self.model, self.screen = model, screen
        self.rows, self.calls = 0, 0

    def __call__(self, point: SQPPoint) -> SQPPoint:
        self.calls += 1
        if not self.screen.on:
            self.rows += point.rows.size
            return self.model.linearize(point)
        self.screen.grow(self.screen.near_outside(point.rows))
        index = self.screen.index()
        assert index is not None
        self.rows += index.size
        return self.model.linearize(point, index)  # type: ignore[call-arg]


def sqp_solve(model: CallbackModel | JacobianModel, theta0: np.ndarray, lower: np.ndarray,
              upper: np.ndarray, *, penalty: float, tol: float, max_iter: int,
              working_set: np.ndarray | None = None, max_qp_iter: int | None = None,
              row_screening: float | None = None) -> SQPResult:
    """The SQP update of the module docstring from the warm start θ₀ (K,).

    Row screening (``row_screening`` τ > 0, models with ``screens_rows``): the QPs carry
    the rows of a working set W only (:class:`~pinnpce.smpc.control.row_screening.RowScreen`;
    W starts with the warm working set's rows and only grows), G_W (|W|, K) formed for them
    alone. Every evaluation still gives all p rows' exact g, and: (a) before each
    linearisation, every row with g > −τ at the point joins W; (b) where the line search
    fails, or the step it accepts violates a row outside W (g > 0), the rows outside W with
    g > −τ at some trial join W and the QP is re-solved at the same point instead of
    stepping (W grows each time, so at most p re-solves, not counted in ``max_iter``);
    (c) the update stops only when the screened QP's test holds and every row outside W is
    strictly inactive, g ≤ −τ < 0 (by (a), true at every linearised point). Then the
    result is a KKT point of the full problem to the same tolerance: the screened QP's
    stationarity ∇J + G_Wᵀλ_W + ν ≈ 0, feasibility and complementarity on W are those of
    the full problem with λ_j = 0 for j ∉ W, since such a row adds nothing to the
    stationarity, is feasible (g_j ≤ −τ) and complementary (λ_j g_j = 0); and as g_j stays
    negative within τ/‖∇g_j‖ of the point, a local minimiser of the W-problem there is
    one of the full problem. The merit and the infeasibility flag always use all p rows.

    Args:
        model: :class:`CallbackModel` or :class:`JacobianModel`.
        theta0: θ₀ (K,), clipped into the box.
        lower, upper: bounds l, u (K,).
        penalty: ρ > 0 of the soft QP (``smpc.slack_penalty``).
        tol: stop when the predicted merit decrease is below tol·max(|J|, 1).
        max_iter: SQP iterations at most.
        working_set: the first QP's warm working set (|W|,) (e.g. :func:`shift_working_set`
            of the previous update's).
        max_qp_iter: dual steps per QP (default that of the active-set solver).
        row_screening: τ of the screening (``smpc.row_screening``; None or 0: every row).

    Returns:
        :class:`SQPResult`. Raises ``numpy.linalg.LinAlgError`` only if the soft QP, which
        is always feasible, also fails (the controller then applies the shifted plan).
    """
    theta = np.clip(np.asarray(theta0, dtype=np.float64), lower, upper)
    first = model.evaluate(theta)
    screen = RowScreen(first.rows.size, theta.size,
                       row_screening if getattr(model, "screens_rows", False) else None)
    screen.add_working_rows(working_set)
    linearize = _Linearizer(model, screen)
    point = linearize(first)
    mu, softened, qp_iterations, nit, resolves = 0.0, 0, 0, 0, 0
    message, success = "iteration limit", False
    ws = working_set
    while nit < max_iter:
        nit += 1
        rows_w, rows_out = screen.restrict(point.rows)
        d, lam, qp_res, soft = _solve_subproblem(point, rows_w, lower, upper, penalty,
                                                 screen.to_qp(ws), max_qp_iter)
        softened += soft
        qp_iterations += qp_res.iterations
        ws = screen.from_qp(qp_res.working_set)
        mu = max(mu, 1.1 * float(np.max(lam, initial=0.0)))
        viol = _violation(point.rows)
        assert point.gradient is not None and point.jacobian is not None
        slope = float(point.gradient @ d) + mu * (_violation(rows_w + point.jacobian @ d)
                                                  + _violation(rows_out) - viol)
        if -slope <= tol * max(abs(point.value), 1.0) and screen.inactive_outside(point.rows):
            message, success = "converged", True
            break
        trial, worst = _line_search(model, point, d, slope, mu, viol, lower, upper, screen.on)
        added = screen.safeguard(None if trial is None else trial.rows, worst)
        if added is not None:
            screen.grow(added)
            point, nit, resolves = linearize(point), nit - 1, resolves + 1
            continue
        if trial is None:
            message = "line search failed"  # no merit decrease along d (round-off or Maratos)
            break
        new = linearize(trial)
        if getattr(model, "exact_qp", False) and not soft and not screen.on and _kkt_holds(
                point, new, lam, qp_res.bound_multipliers, lower, upper):
            point, message, success = new, "converged", True  # the confirming QP skipped
            break
        point = new
    max_violation = float(np.max(point.rows, initial=0.0))
    return SQPResult(point.theta.copy(), point.value, nit, qp_iterations, softened,
                     max_violation > 1e-8, success, message,
                     np.asarray(ws if ws is not None else [], dtype=np.int64), max_violation,
                     linearize.rows, linearize.calls, resolves)


def shift_working_set(working_set: np.ndarray, n_rows_old: int, k_old: int, n_rows: int, k: int,
                      row_shift: int, move_shift: int) -> np.ndarray:
    """``working_set`` (|W|,) of [G; I; −I] moved on by an update: rows j -> j − ``row_shift``,
    moves i -> i − ``move_shift``, those that leave the horizon dropped, re-indexed for the
    new sizes (p = ``n_rows``, K = ``k``) -> (|W'|,)."""
    ws = np.asarray(working_set, dtype=np.int64).reshape(-1)
    rows = ws[ws < n_rows_old] - row_shift
    upper = ws[(ws >= n_rows_old) & (ws < n_rows_old + k_old)] - n_rows_old - move_shift
    lower = ws[ws >= n_rows_old + k_old] - n_rows_old - k_old - move_shift
    rows = rows[(rows >= 0) & (rows < n_rows)]
    upper = upper[(upper >= 0) & (upper < k)]
    lower = lower[(lower >= 0) & (lower < k)]
    return np.concatenate([rows, n_rows + upper, n_rows + k + lower]).astype(np.int64)
