"""Gauss–Newton (real-time-iteration style) SMPC update for the ``discretized`` map.

The tracking cost of :class:`~pinnpce.smpc.problem.TrackingCost` on PCE moments
(eqs. smpc_cost, smpc_coeff_dyn) is a sum of squares of residuals that are
linear in the node states z (N, S, n):

    J(v) = Σ_t w_t [ ‖Q^½(Π₀ z_t − r_t)‖² + ρ' Σ_{α≠0} ‖Q^½ Π_α z_t‖² ] + Σ_i v_iᵀ R v_i,

so with the exact Jacobian ∂z/∂v of the rollout (tangents and adjoints of
:class:`~pinnpce.smpc.discretized_map.LinearizedRollout`) the Gauss–Newton
model of J around the current plan v is the quadratic

    J(v + d) ≈ J + gᵀd + ½ dᵀ H d,   g = ∇J (exact),  H = 2 Jzᵀ W Jz + 2R,

whose Hessian-vector products cost one tangent plus one adjoint rollout. Each
Gauss–Newton iteration solves the model over the box lower ≤ v + d ≤ upper by
preconditioned conjugate gradients on the free variables (those not held at a
bound by the gradient), preconditioned by the exact Hessian of the map's linear
part (:meth:`~pinnpce.smpc.discretized_map.SpectralStepMap.linear_preconditioner`,
one Cholesky for every horizon), then takes the projected step with an Armijo
backtracking line search on the true J. Warm-started from the shifted previous
plan, one to three iterations per update suffice (real-time iteration).

Move blocking v = B θ (eq. NS_SMPC_cost) is supported (the preconditioner is then
Bᵀ H_lin B). Shapes: θ (K·m,) flattened step-major; v (N, m).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["GaussNewtonResult", "TrackingResiduals", "gauss_newton_solve"]


@dataclass(frozen=True)
class _Point:
    """A plan v (N, m), its rollout, J, mean error (N, n) and deviations (N, N_P − 1, n)."""

    v: np.ndarray
    lin: object
    value: float
    err: np.ndarray
    dev: np.ndarray


class TrackingResiduals:
    """J, ∇J and Gauss–Newton products of the tracking cost through a rollout.

    Args:
        step_map: a map with ``linearize(v)`` (:class:`SpectralStepMap`).
        moments: PCE moments with ``projection`` (N_P, S) and ``basis.zero_index``.
        cost: the :class:`TrackingCost` (Q diag (n,), R diag (m,), ρ', terminal factor).
        reference: (N, n) r_t at t_{k+1..k+N}.
    """

    def __init__(self, step_map: object, moments: object, cost: object,
                 reference: np.ndarray) -> None:
        self.map = step_map
        proj = np.asarray(moments.projection, dtype=np.float64)
        zero = int(moments.basis.zero_index)
        self._p0 = proj[zero]  # (S,)
        self._pd = np.delete(proj, zero, axis=0)  # (N_P − 1, S)
        d = np.full(proj.shape[0], float(cost.variance_weight))
        d[zero] = 1.0
        self._m = proj.T @ (d[:, None] * proj)  # M = Πᵀ D Π (S, S)
        self.reference = np.asarray(reference, dtype=np.float64)
        n_steps = self.reference.shape[0]
        n = step_map.n_state
        self._wq = (np.asarray(cost.time_weights(n_steps), dtype=np.float64)[:, None]
                    * np.broadcast_to(np.asarray(cost.state_weight, dtype=np.float64), (n,)))
        self._vw = float(cost.variance_weight)
        self._r = np.broadcast_to(np.asarray(cost.input_weight, dtype=np.float64),
                                  (step_map.n_inputs,))

    def point(self, v: np.ndarray) -> _Point:
        """J at v (N, m) with the linearized rollout kept (one forward rollout)."""
        lin = self.map.linearize(v)
        z = lin.states  # (N, S, n)
        err = np.einsum("j,ijn->in", self._p0, z) - self.reference
        dev = np.einsum("aj,ijn->ian", self._pd, z)
        value = float(np.sum(self._wq * err**2)
                      + self._vw * np.sum(self._wq[:, None] * dev**2) + np.sum(self._r * v * v))
        return _Point(np.asarray(v, dtype=np.float64), lin, value, err, dev)

    def gradient(self, pt: _Point) -> np.ndarray:
        """∂J/∂v (N, m) at a point, exactly (one adjoint rollout)."""
        zbar = 2.0 * self._wq[:, None] * (
            self._p0[:, None] * pt.err[:, None]
            + self._vw * np.einsum("aj,ian->ijn", self._pd, pt.dev))
        return pt.lin.vjp(zbar) + 2.0 * self._r * pt.v

    def gauss_newton_product(self, pt: _Point, dv: np.ndarray) -> np.ndarray:
        """H dv = 2 Jzᵀ W Jz dv + 2 R dv for dv (N, m), at a point (tangent + adjoint)."""
        dz = pt.lin.jvp(dv[None])[0]  # (N, S, n)
        zbar = 2.0 * self._wq[:, None] * np.einsum("jl,iln->ijn", self._m, dz)
        return pt.lin.vjp(zbar) + 2.0 * self._r * dv


@dataclass(frozen=True)
class GaussNewtonResult:
    """θ (K·m,), J(θ), Gauss–Newton iterations, Hessian-vector products, converged flag."""

    x: np.ndarray
    fun: float
    nit: int
    n_products: int
    success: bool
    message: str


def _pcg(apply_h: Callable[[np.ndarray], np.ndarray], precond: Callable[[np.ndarray], np.ndarray],
         rhs: np.ndarray, free: np.ndarray, max_iter: int, rel_tol: float
         ) -> tuple[np.ndarray, int]:
    """Solve H d = rhs on the free variables (d = 0 elsewhere) by preconditioned CG.

    Stops at ‖r‖_{P} ≤ rel_tol ‖rhs‖_{P} or after max_iter products; a direction of
    non-positive curvature (impossible for the Gauss–Newton H ⪰ 2R > 0 but guarded)
    ends the iteration with the current iterate.
    """
    d = np.zeros_like(rhs)
    r = np.where(free, rhs, 0.0)
    z = np.where(free, precond(r), 0.0)
    rz = float(r @ z)
    if rz <= 0.0:
        return d, 0
    stop = rel_tol**2 * rz
    p = z.copy()
    n_products = 0
    for _ in range(max_iter):
        hp = np.where(free, apply_h(p), 0.0)
        n_products += 1
        curvature = float(p @ hp)
        if curvature <= 0.0:
            break
        alpha = rz / curvature
        d += alpha * p
        r -= alpha * hp
        z = np.where(free, precond(r), 0.0)
        rz_new = float(r @ z)
        if rz_new <= stop:
            break
        p = z + (rz_new / rz) * p
        rz = rz_new
    return d, n_products


def gauss_newton_solve(
    residuals: TrackingResiduals,
    theta0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    to_inputs: Callable[[np.ndarray], np.ndarray],
    to_moves: Callable[[np.ndarray], np.ndarray],
    precond: Callable[[np.ndarray], np.ndarray],
    max_iter: int = 3,
    cg_max_iter: int = 20,
    cg_tol: float = 1e-3,
    tol: float = 1e-10,
) -> GaussNewtonResult:
    """Bounded Gauss–Newton on θ (see module docstring).

    Args:
        residuals: the cost through the rollout.
        theta0: (K·m,) start (the shifted previous plan, clipped).
        lower, upper: (K·m,) box bounds (±inf allowed).
        to_inputs: θ (K·m,) -> v (N, m) (move blocking B θ).
        to_moves: ∂J/∂v (N, m) -> ∂J/∂θ (K·m,) (Bᵀ).
        precond: x ↦ P⁻¹ x on (K·m,), P ≈ H (the linear-part Gauss–Newton Hessian).
        max_iter: Gauss–Newton iterations (each one model solve and line search).
        cg_max_iter, cg_tol: CG products per iteration and relative residual tolerance.
        tol: stop when an iteration reduces J by less than tol·|J|.
    """
    theta = np.clip(np.asarray(theta0, dtype=np.float64), lower, upper)
    with np.errstate(all="ignore"):
        pt = residuals.point(to_inputs(theta))
    if not np.isfinite(pt.value):  # the warm plan blows the prediction up: start from v = 0
        theta = np.clip(np.zeros_like(theta), lower, upper)
        pt = residuals.point(to_inputs(theta))
        if not np.isfinite(pt.value):
            return GaussNewtonResult(theta, pt.value, 0, 0, False, "non-finite prediction")
    grad = to_moves(residuals.gradient(pt))
    n_products, nit, message, success = 0, 0, "iteration limit", False
    for nit in range(1, max_iter + 1):  # noqa: B007
        free = ~(((theta <= lower) & (grad > 0)) | ((theta >= upper) & (grad < 0)))

        def apply_h(p: np.ndarray, pt: _Point = pt) -> np.ndarray:
            return to_moves(residuals.gauss_newton_product(pt, to_inputs(p)))

        step, used = _pcg(apply_h, precond, -grad, free, cg_max_iter, cg_tol)
        n_products += used
        alpha, new = 1.0, None
        for _ in range(30):
            trial = np.clip(theta + alpha * step, lower, upper)
            predicted = float(grad @ (trial - theta))
            if predicted < 0.0:
                with np.errstate(all="ignore"):  # a blown-up trial is rejected (NaN > J)
                    cand = residuals.point(to_inputs(trial))
                if cand.value <= pt.value + 1e-4 * predicted:
                    new = cand
                    break
            alpha *= 0.5
        if new is None:
            message, success = "line search found no decrease (stationary)", True
            break
        reduction = pt.value - new.value
        theta, pt = trial, new
        if reduction <= tol * max(abs(pt.value), 1e-300):
            message, success = "converged", True
            break
        if nit < max_iter:
            grad = to_moves(residuals.gradient(pt))
    return GaussNewtonResult(theta, pt.value, nit, n_products, success, message)
