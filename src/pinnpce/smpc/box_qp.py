"""Dense primal active-set solver for small box-constrained convex QPs.

Solves

    min_θ  ½ θᵀ H θ + gᵀ θ   subject to   l ≤ θ ≤ u,

H (K, K) symmetric positive definite, K small (the condensed SMPC problem of
:class:`pinnpce.smpc.controller.QPController` has K = N_c·m free moves). This is
the condensed form of eq. smpc_cost for an affine prediction map with input
bounds only (no chance constraint): with the mean and deviation maps
μ = A_μ θ + c_μ, dev = A_d θ + c_d, H = 2(A_μᵀA_μ + A_dᵀA_d + R½ᵀR½) and
g = 2(A_μᵀc_μ + A_dᵀc_d), so the work per update is two matrix–vector products and a
K × K active-set solve, whatever the number of samples or nodes behind A_d.

Method (Nocedal & Wright, Numerical Optimization, Alg. 16.3, specialised to
bounds): start from the feasible point clip(θ₀); on the working set W of
variables held at a bound, take the Newton step of the free variables; if it
leaves the box, stop at the first bound (a blocking variable joins W), else check
the multipliers of W (∂/∂θ_i ≥ 0 at a lower bound, ≤ 0 at an upper bound) and
release the most violated one. With H positive definite every iterate is
feasible, the objective never increases and the method ends at the unique
minimiser in finitely many steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BoxQPResult", "solve_box_qp"]


@dataclass(frozen=True)
class BoxQPResult:
    """Minimiser ``x (K,)``, active-set iterations, and whether the KKT check passed."""

    x: np.ndarray
    iterations: int
    converged: bool


def solve_box_qp(hessian: np.ndarray, gradient: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, start: np.ndarray | None = None,
                 max_iter: int | None = None) -> BoxQPResult:
    """Minimise ½θᵀHθ + gᵀθ over l ≤ θ ≤ u (module docstring).

    Args:
        hessian: H (K, K), symmetric positive definite.
        gradient: g (K,).
        lower, upper: bounds (K,) with l ≤ u (±inf allowed).
        start: warm start θ₀ (K,), clipped into the box (default: the clipped zero).
        max_iter: active-set iterations allowed (default 10·K + 10).

    Returns:
        :class:`BoxQPResult`; ``converged`` is False only if ``max_iter`` ran out.
    """
    h = np.asarray(hessian, dtype=np.float64)
    g = np.asarray(gradient, dtype=np.float64)
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    k = g.size
    if h.shape != (k, k) or lo.shape != (k,) or hi.shape != (k,):
        raise ValueError(f"solve_box_qp: H {h.shape}, g {g.shape}, l {lo.shape}, u {hi.shape} "
                         "must be (K, K), (K,), (K,), (K,)")
    if np.any(lo > hi):
        raise ValueError("solve_box_qp: every lower bound must be <= its upper bound")
    x = np.clip(np.zeros(k) if start is None else np.asarray(start, dtype=np.float64), lo, hi)
    at_lower, at_upper = x <= lo, (x >= hi) & ~(x <= lo)
    scale = max(float(np.max(np.abs(g), initial=0.0)), float(np.max(np.abs(h), initial=0.0)),
                1e-300)
    tol = 1e-12 * scale * (1.0 + float(np.max(np.abs(np.where(np.isfinite(x), x, 0.0)),
                                              initial=0.0)))
    limit = 10 * k + 10 if max_iter is None else int(max_iter)
    for it in range(limit):
        grad = h @ x + g
        free = ~(at_lower | at_upper)
        step = np.zeros(k)
        if free.any():
            step[free] = np.linalg.solve(h[np.ix_(free, free)], -grad[free])
        if np.max(np.abs(step), initial=0.0) <= 1e-14 * (1.0 + np.max(np.abs(x))):
            wrong = np.where(at_lower, -grad, 0.0) + np.where(at_upper, grad, 0.0)
            worst = int(np.argmax(wrong))
            if wrong[worst] <= tol:
                return BoxQPResult(x, it, True)
            at_lower[worst] = at_upper[worst] = False  # its multiplier has the wrong sign
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(step < 0, (lo - x) / step, np.where(step > 0, (hi - x) / step,
                                                                 np.inf))
        room = np.where(free, room, np.inf)
        blocking = int(np.argmin(room))
        alpha = min(1.0, float(room[blocking]))
        x = np.clip(x + alpha * step, lo, hi)
        if alpha < 1.0:
            if step[blocking] < 0:
                x[blocking], at_lower[blocking] = lo[blocking], True
            else:
                x[blocking], at_upper[blocking] = hi[blocking], True
    return BoxQPResult(x, limit, False)
