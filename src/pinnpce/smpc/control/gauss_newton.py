"""Gauss–Newton (real-time-iteration style) SMPC update for the ``discretized`` map.

The tracking cost of :class:`~pinnpce.smpc.control.problem.TrackingCost` on PCE moments
(eqs. smpc_cost, smpc_coeff_dyn) is a sum of squares of residuals that are
linear in the node states z (N, S, n):

    J(v) = Σ_t w_t [ ‖Q^½(Π₀ z_t − r_t)‖² + ρ' Σ_{α≠0} ‖Q^½ Π_α z_t‖² ] + Σ_i v_iᵀ R v_i,

so with the exact Jacobian ∂z/∂v of the rollout (tangents and adjoints of
:class:`~pinnpce.smpc.prediction.discretized_map.LinearizedRollout`) the Gauss–Newton
model of J around the current plan v is the quadratic

    J(v + d) ≈ J + gᵀd + ½ dᵀ H d,   g = ∇J (exact),  H = 2 Jzᵀ W Jz + 2R,

whose Hessian-vector products cost one tangent plus one adjoint rollout. Each
Gauss–Newton iteration solves the model over the box lower ≤ v + d ≤ upper by
preconditioned conjugate gradients on the free variables (those not held at a
bound by the gradient), preconditioned by the exact Hessian of the map's linear
part (:class:`LinearPartHessian`, one Cholesky for every horizon), then takes the
projected step with an Armijo backtracking line search on the true J. Warm-started
from the shifted previous plan, one to three iterations per update suffice
(real-time iteration).

Move blocking v = B θ (eq. NS_SMPC_cost) is supported (the preconditioner is then
Bᵀ H_lin B). Shapes: θ (K·m,) flattened step-major; v (N, m).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
import scipy.sparse.csgraph

from pinnpce.smpc.control.sqp import SQPPoint

if TYPE_CHECKING:  # the map module imports torch; this one stays numpy/scipy only
    from pinnpce.smpc.prediction.discretized_map import LinearStep

__all__ = ["GaussNewtonResult", "TrackingResiduals", "gauss_newton_solve", "LinearPartHessian",
           "galerkin_linear_hessian", "FixedHessianBoxModel", "start_point"]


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
        d = cost.coefficient_weights(proj.shape[0], zero)
        self._m = proj.T @ (d[:, None] * proj)  # M = Πᵀ D Π (S, S)
        self.reference = np.asarray(reference, dtype=np.float64)
        self._wq = cost.state_weights(self.reference.shape[0], step_map.n_state)  # (N, n)
        self._vw = float(cost.variance_weight)
        self._r = cost.input_weights(step_map.n_inputs)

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


def _hessian_product(residuals: TrackingResiduals, pt: _Point,
                     to_inputs: Callable[[np.ndarray], np.ndarray],
                     to_moves: Callable[[np.ndarray], np.ndarray]
                     ) -> Callable[[np.ndarray], np.ndarray]:
    """p (K·m,) -> the Gauss–Newton product H p (K·m,) at ``pt`` (tangent + adjoint)."""
    def apply_h(p: np.ndarray) -> np.ndarray:
        return to_moves(residuals.gauss_newton_product(pt, to_inputs(p)))
    return apply_h


def start_point(residuals: TrackingResiduals, to_inputs: Callable[[np.ndarray], np.ndarray],
                 theta0: np.ndarray, lower: np.ndarray, upper: np.ndarray
                 ) -> tuple[np.ndarray, _Point]:
    """(θ (K·m,), its point): ``theta0`` (K·m,) clipped to ``lower``, ``upper`` (K·m,), or
    v = 0 where the warm plan blows the prediction up (the point's J is then still
    non-finite if v = 0 does too); ``to_inputs`` maps θ (K·m,) to v (N, m)."""
    theta = np.clip(np.asarray(theta0, dtype=np.float64), lower, upper)
    with np.errstate(all="ignore"):
        pt = residuals.point(to_inputs(theta))
    if not np.isfinite(pt.value):  # the warm plan blows the prediction up: start from v = 0
        theta = np.clip(np.zeros_like(theta), lower, upper)
        pt = residuals.point(to_inputs(theta))
    return theta, pt


def _projected_line_search(residuals: TrackingResiduals,
                           to_inputs: Callable[[np.ndarray], np.ndarray], pt: _Point,
                           theta: np.ndarray, step: np.ndarray, grad: np.ndarray,
                           lower: np.ndarray, upper: np.ndarray
                           ) -> tuple[np.ndarray | None, _Point | None]:
    """(θ' (K·m,), its point) of the projected Armijo search along ``step`` from θ (the first
    clip(θ + α step) with J ≤ J(θ) + 1e-4 ∇Jᵀ(θ' − θ), α = 1, ½, …), or (None, None)."""
    alpha = 1.0
    for _ in range(30):
        trial = np.clip(theta + alpha * step, lower, upper)
        predicted = float(grad @ (trial - theta))
        if predicted < 0.0:
            with np.errstate(all="ignore"):  # a blown-up trial is rejected (NaN > J)
                cand = residuals.point(to_inputs(trial))
            if cand.value <= pt.value + 1e-4 * predicted:
                return trial, cand
        alpha *= 0.5
    return None, None


def gauss_newton_solve(
    residuals: TrackingResiduals,
    theta0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    to_inputs: Callable[[np.ndarray], np.ndarray],
    to_moves: Callable[[np.ndarray], np.ndarray],
    precond: Callable[[np.ndarray], np.ndarray],
    *,
    max_iter: int,
    cg_max_iter: int,
    tol: float,
    cg_tol: float = 1e-3,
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
    theta, pt = start_point(residuals, to_inputs, theta0, lower, upper)
    if not np.isfinite(pt.value):
        return GaussNewtonResult(theta, pt.value, 0, 0, False, "non-finite prediction")
    grad = to_moves(residuals.gradient(pt))
    n_products, nit, message, success = 0, 0, "iteration limit", False
    for nit in range(1, max_iter + 1):  # noqa: B007
        free = ~(((theta <= lower) & (grad > 0)) | ((theta >= upper) & (grad < 0)))
        step, used = _pcg(_hessian_product(residuals, pt, to_inputs, to_moves), precond, -grad,
                          free, cg_max_iter, cg_tol)
        n_products += used
        trial, new = _projected_line_search(residuals, to_inputs, pt, theta, step, grad, lower,
                                            upper)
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


class FixedHessianBoxModel:
    """The bound-only update as an SQP model with no rows (:func:`~pinnpce.smpc.control.sqp
    .sqp_solve`): each iteration the box QP

        min_d ½ dᵀ H d + ∇J(θ)ᵀ d   s.t.  l − θ ≤ d ≤ u − θ,

    ∇J exact (one adjoint rollout, :meth:`TrackingResiduals.gradient`), H a fixed positive
    definite model of the Gauss–Newton Hessian (K, K): that of the map's linear part, or of
    the Galerkin linearisation about the update's first rollout, built once at the first
    linearised point and kept. A fixed H changes the iterations, not the stationary point
    (exact ∇J), and costs no tangent rollout, where Gauss–Newton's CG takes one tangent and
    one adjoint per product.

    Args:
        residuals: the cost through the rollout.
        to_inputs: θ (K,) -> v (N, m); to_moves: ∂J/∂v (N, m) -> ∂J/∂θ (K,) (Bᵀ).
        hessian: the QP object of H, or rollout -> that QP object (called once).
        first: the already evaluated point of the start θ (reused by the first ``evaluate``).
    """

    def __init__(self, residuals: TrackingResiduals, to_inputs: Callable[[np.ndarray], np.ndarray],
                 to_moves: Callable[[np.ndarray], np.ndarray], hessian: object,
                 first: _Point | None = None) -> None:
        self.residuals, self.to_inputs, self.to_moves = residuals, to_inputs, to_moves
        self._hessian_of = hessian
        self.qp = None if callable(hessian) and not hasattr(hessian, "solve") else hessian
        self._first = first

    def evaluate(self, theta: np.ndarray) -> SQPPoint:
        """J at ``theta`` θ (K,) (one forward rollout, kept for the gradient); no rows."""
        first, self._first = self._first, None
        if first is not None and np.array_equal(first.v, self.to_inputs(theta)):
            pt = first
        else:
            with np.errstate(all="ignore"):  # a blown-up trial is rejected (NaN merit)
                pt = self.residuals.point(self.to_inputs(theta))
        return SQPPoint(theta, pt.value, np.zeros(0), data=pt)

    def linearize(self, point: SQPPoint, rows: np.ndarray | None = None) -> SQPPoint:
        """Fill ∇J (K,) (one adjoint), the empty row Jacobian (0, K) and the fixed QP
        (``rows`` W (0,) or None: there are no rows to screen)."""
        pt = point.data
        point.gradient = self.to_moves(self.residuals.gradient(pt))
        point.jacobian = np.zeros((0, point.theta.size))
        if self.qp is None:
            self.qp = self._hessian_of(pt.lin)
        point.qp = self.qp
        return point


class LinearPartHessian:
    """The exact Gauss–Newton Hessian of the linear part of a ``discretized``-map step, and
    the preconditioner built from it (one Cholesky per actuator group, for every horizon).

    Args:
        step: the map's linear step (:meth:`~pinnpce.smpc.prediction.discretized_map.SpectralStepMap
            .linear_step`): per-node symbol, integrating factors, actuator spectra.

    The factors are cached per cost and moment map (keyed by their values); the first,
    longest horizon is factored and shorter ones use its leading block.
    """

    def __init__(self, step: LinearStep) -> None:
        self.step = step
        self._cache: dict[tuple, tuple[np.ndarray, list]] = {}

    def hessian(self, n_steps: int, cost: object, moments: object) -> np.ndarray:
        """Gauss–Newton Hessian H_lin (N·m, N·m) of the tracking cost for the linear part only.

        With the flux term dropped, node j's Fourier mode κ responds to v_{i,k} at step
        t > i by G_j(κ, t−1−i) b̂_k(κ), G(l) = a^l β (a = one control step of the linear
        symbol, β the step's response to a constant unit forcing; IF-RK4: per substep
        e^{hL} and h/6 (e^{hL} + 4 e^{hL/2} + 1)). With M = Πᵀ diag(1, ρ', …) Π (S, S),
        q̄ the mean state weight, c_κ the half-spectrum Parseval weights and w_t the
        time weights,

            H_lin = 2 q̄/n Σ_κ c_κ Re[conj(b̂_k(κ)) b̂_k'(κ) T_κ(i, i')] + 2 R,
            T_κ(i, i') = Σ_{t > max(i, i')} w_t Σ_{jj'} M_jj' conj(G_j(κ, t−1−i)) G_j'(κ, t−1−i').

        T depends on (N − i, N − i') only, so the matrix of the longest horizon, ordered by
        steps-to-go, holds every shorter one as its leading block (one Cholesky for all;
        see :meth:`preconditioner`). Independent of the state and the inputs: a
        fixed preconditioner of the Gauss–Newton controller.
        """
        chol_order = self._lin_hessian_full(n_steps, cost, moments)[0]
        nm = n_steps * self.step.n_inputs
        perm = self._reverse_perm(n_steps)
        return chol_order[:nm, :nm][np.ix_(perm, perm)]

    def preconditioner(self, n_steps: int, cost: object, moments: object
                       ) -> Callable[[np.ndarray], np.ndarray]:
        """x ↦ H_lin⁻¹ x (N·m,) for a horizon of n_steps.

        H_lin couples two actuators only where their shapes share a Fourier mode, so it is
        block diagonal over the groups of actuators connected that way (Fourier modes: the
        cos/sin pair of one wavenumber; bumps: one group). Each group's block is factored
        once for the longest horizon in steps-to-go order; a shorter horizon uses the
        leading block of the same factor.
        """
        _, blocks = self._lin_hessian_full(n_steps, cost, moments)
        m = self.step.n_inputs
        perm = self._reverse_perm(n_steps)
        inverse = np.empty_like(perm)
        inverse[perm] = np.arange(perm.size)
        parts = []
        for comp, chol in blocks:
            idx = (np.arange(n_steps)[:, None] * m + comp[None, :]).reshape(-1)
            parts.append((idx, np.asfortranarray(chol[:idx.size, :idx.size])))

        def solve(x: np.ndarray) -> np.ndarray:
            ordered = np.asarray(x, dtype=np.float64)[inverse]
            y = np.empty_like(ordered)
            for idx, factor in parts:
                y[idx] = scipy.linalg.cho_solve((factor, True), ordered[idx], check_finite=False)
            return y[perm]

        return solve

    def _reverse_perm(self, n_steps: int) -> np.ndarray:
        """perm with natural[(i, k)] = ordered[perm[(i, k)]], ordered index (N−1−i)·m + k."""
        m = self.step.n_inputs
        i, k = np.divmod(np.arange(n_steps * m), m)
        return (n_steps - 1 - i) * m + k

    def _actuator_groups(self) -> list[np.ndarray]:
        """Actuator indices connected by a shared Fourier mode (connected components)."""
        mag = np.abs(self.step.shapes_hat)
        coupling = mag @ mag.T
        linked = coupling > 1e-12 * coupling.max()
        _, labels = scipy.sparse.csgraph.connected_components(linked, directed=False)
        return [np.flatnonzero(labels == g) for g in np.unique(labels)]

    def _lin_hessian_full(self, n_steps: int, cost: object, moments: object
                          ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        n_max = int(n_steps)  # the first (longest) horizon; a longer one recomputes
        key = (np.asarray(cost.state_weight, dtype=np.float64).tobytes(),
               np.asarray(cost.input_weight, dtype=np.float64).tobytes(),
               float(cost.variance_weight), float(cost.terminal_factor),
               np.asarray(moments.projection, dtype=np.float64).tobytes(),
               int(moments.basis.zero_index))
        cached = self._cache.get(key)
        if cached is not None and cached[0].shape[0] >= n_steps * self.step.n_inputs:
            return cached
        h_full = self._linear_hessian_ordered(n_max, cost, moments)
        m = self.step.n_inputs
        blocks = []
        for comp in self._actuator_groups():
            idx = (np.arange(n_max)[:, None] * m + comp[None, :]).reshape(-1)
            blocks.append((comp, np.linalg.cholesky(h_full[np.ix_(idx, idx)])))
        self._cache[key] = (h_full, blocks)
        return h_full, blocks

    def _linear_hessian_ordered(self, n_max: int, cost: object, moments: object) -> np.ndarray:
        step = self.step
        bhat = step.shapes_hat  # (m, nk)
        active = np.flatnonzero(np.sum(np.abs(bhat) ** 2, axis=0)
                                > 1e-24 * max(np.max(np.abs(bhat) ** 2), 1e-300))
        if step.scheme == "euler":
            a_sub, phi = 1.0 + step.h * step.symbol, step.h * np.ones_like(step.symbol)
        else:
            a_sub, phi = step.E, step.h / 6.0 * (step.E + 4.0 * step.E2 + 1.0)
        a_sub, phi = a_sub[:, active], phi[:, active]  # (S, K)
        a_step = a_sub ** step.substeps
        beta = phi * sum(a_sub ** p for p in range(step.substeps))
        lags = np.arange(n_max)
        g = a_step[:, :, None] ** lags * beta[:, :, None]  # (S, K, lag)
        proj = np.asarray(moments.projection, dtype=np.float64)
        zero = int(moments.basis.zero_index)
        d = cost.coefficient_weights(proj.shape[0], zero)
        lam, vec = np.linalg.eigh(proj.T @ (d[:, None] * proj))  # M = V Λ Vᵀ (S, S)
        lam = np.maximum(lam, 0.0)
        g_l = np.einsum("jl,jkt->lkt", vec * np.sqrt(lam), g)  # (S, K, lag)
        # P[l, κ, u, a] = G_l(κ, a−1−u) for u ≤ a−1 (u = steps before the end, a = steps to go)
        u = np.arange(n_max)[:, None]
        a = np.arange(1, n_max + 1)[None, :]
        lag = a - 1 - u
        valid = lag >= 0
        p = np.where(valid, g_l[:, :, np.clip(lag, 0, None)], 0.0)  # (S, K, u, a)
        w_end = np.asarray(cost.time_weights(n_max), dtype=np.float64)[::-1]  # w at u = 0, 1, …
        pw = p * np.sqrt(w_end)[None, None, :, None]
        t_mat = np.einsum("lkua,lkub->kab", pw.conj(), pw, optimize=True)  # (K, a, a')
        q_bar = float(np.mean(np.asarray(cost.state_weight, dtype=np.float64)))
        scale = 2.0 * q_bar / step.n_state * step.parseval[active]
        b = bhat[:, active]  # (m, K)
        h = np.einsum("k,kab,ck,dk->acbd", scale, t_mat, b.conj(), b, optimize=True).real
        m = step.n_inputs
        h = h.reshape(n_max * m, n_max * m)
        h[np.diag_indices_from(h)] += 2.0 * np.tile(cost.input_weights(m), n_max)
        return 0.5 * (h + h.T)


def _galerkin_step(symbol: np.ndarray, flux: np.ndarray, derivative: np.ndarray,
                   shapes: np.ndarray, dt: float, max_mode: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(F (S, d, d), Γ (S, d, m)): one control step δa' = F δa + Γ v of the linearisation
    δu_t = 𝓛 δu + 𝓜(ḡ'_j(x) δu) + Σ_k b_k v_k at each node j, Galerkin-projected on the real
    orthonormal Fourier basis Φ (nx, d) of the wave numbers 0..``max_mode`` (d = 2·max_mode+1),
    exactly integrated over dt with v held: exp(dt [[A, ΦᵀBᵀ], [0, 0]]).

    ``symbol`` (S, nk) L̂; ``flux`` (nk,) 𝓜̂; ``derivative`` (S, nx) ḡ'_j(x); ``shapes`` (m, nx).
    """
    nx = shapes.shape[1]
    x = 2.0 * np.pi * np.arange(nx) / nx
    kk = np.arange(1, max_mode + 1)
    phi = np.hstack([np.full((nx, 1), 1.0 / np.sqrt(nx)),
                     np.sqrt(2.0 / nx) * np.cos(np.outer(x, kk)),
                     np.sqrt(2.0 / nx) * np.sin(np.outer(x, kk))])  # (nx, d)
    lin = np.fft.irfft(symbol[:, :, None] * np.fft.rfft(phi, axis=0)[None], n=nx, axis=1)
    react = np.fft.irfft(flux[None, :, None] * np.fft.rfft(derivative[:, :, None] * phi[None],
                                                         axis=1), n=nx, axis=1)
    a = np.einsum("xa,sxb->sab", phi, lin + react)  # (S, d, d)
    d, m = phi.shape[1], shapes.shape[0]
    aug = np.zeros((a.shape[0], d + m, d + m))
    aug[:, :d, :d] = dt * a
    aug[:, :d, d:] = dt * (phi.T @ shapes.T)
    e = scipy.linalg.expm(aug)
    return e[:, :d, :d], e[:, :d, d:]


def galerkin_linear_hessian(symbol: np.ndarray, flux: np.ndarray, derivative: np.ndarray,
                            shapes: np.ndarray, dt: float, n_steps: int, max_mode: int,
                            cost: object, moments: object) -> np.ndarray:
    """Gauss–Newton Hessian H (N·m, N·m) (natural order i·m + k) of the tracking cost through
    the Galerkin linearisation of :func:`_galerkin_step`:

    Args:
        symbol: (S, nk) L̂ per node; flux: (nk,) 𝓜̂ (with its 2/3 mask).
        derivative: (S, nx) ḡ'_j(x), e.g. the rollout mean of g'(u).
        shapes: (m, nx) actuator shapes b_k; dt: the control step.
        n_steps: N; max_mode: the highest wave number of the basis (d = 2·max_mode + 1).
        cost, moments: the tracking cost (Q, R, ρ', terminal factor) and the moment map.

    Returns H:

        H = 2 q̄ Σ_t w_t Σ_{jj'} M_jj' (F_j^{t−i} Γ_j e_k)ᵀ (F_j'^{t−i'} Γ_j' e_k') + 2 R
            (sum over t ≥ max(i, i'), M = Πᵀ diag(1, ρ', …) Π (S, S), q̄ the mean state weight).

    Unlike :class:`LinearPartHessian` it keeps the x-dependence of g'(u) (for Allen–Cahn the
    reaction's 1 − 3u², damping where |u| > 1/√3) within the modes up to ``max_mode``.
    """
    f, gam = _galerkin_step(symbol, flux, derivative, shapes, dt, max_mode)
    g = np.empty((n_steps, *gam.shape))  # (lag, S, d, m)
    g[0] = gam
    for lag in range(1, n_steps):
        g[lag] = f @ g[lag - 1]
    proj = np.asarray(moments.projection, dtype=np.float64)
    dw = cost.coefficient_weights(proj.shape[0], int(moments.basis.zero_index))
    lam, vec = np.linalg.eigh(proj.T @ (dw[:, None] * proj))
    g = np.einsum("jl,tjak->tlak", vec * np.sqrt(np.maximum(lam, 0.0)), g)
    lags = np.arange(n_steps)[:, None] - np.arange(n_steps)[None, :]  # t − i
    p = np.where((lags >= 0)[:, :, None, None, None], g[np.clip(lags, 0, None)], 0.0)
    p *= np.sqrt(np.asarray(cost.time_weights(n_steps), dtype=np.float64))[:, None, None,
                                                                            None, None]
    p = np.moveaxis(p, 1, 3).reshape(-1, n_steps * shapes.shape[0])  # (t·S·d, i·m)
    q_bar = float(np.mean(np.asarray(cost.state_weight, dtype=np.float64)))
    h = 2.0 * q_bar * (p.T @ p)
    h[np.diag_indices_from(h)] += 2.0 * np.tile(cost.input_weights(shapes.shape[0]), n_steps)
    return 0.5 * (h + h.T)
