"""Dense primal active-set solver for small box-constrained convex QPs.

Solves

    min_θ  ½ θᵀ H θ + gᵀ θ   subject to   l ≤ θ ≤ u,

H (K, K) symmetric positive definite, K small (the condensed SMPC problem of
:class:`pinnpce.smpc.control.qp_controller.QPController` has K = N_c·m free moves; the
Newton steps of :mod:`pinnpce.smpc.control.projected_newton` have K = N). This is the
condensed form of eq. smpc_cost for an affine prediction map with input bounds only
(no chance constraint): with the mean and deviation maps μ = A_μ θ + c_μ,
dev = A_d θ + c_d, H = 2(A_μᵀA_μ + A_dᵀA_d + R½ᵀR½) and g = 2(A_μᵀc_μ + A_dᵀc_d), so
the work per update is a few matrix–vector products and a K × K active-set solve,
whatever the number of samples or nodes behind A_d.

Method (Nocedal & Wright, Numerical Optimization, Alg. 16.3, specialised to
bounds): start from the feasible point clip(θ₀) with the working set W of the
variables it holds at a bound (a warm start from the previous update's plan is a
warm start of the active set); on W compute the minimiser of the free variables
θ_F = −H_FF⁻¹(g_F + H_FW θ_W); if it leaves the box, stop at the first bound on the
way (a blocking variable joins W), else check the multipliers of W (∂/∂θ_i ≥ 0 at a
lower bound, ≤ 0 at an upper bound) and release the most violated one. With H
positive definite every iterate is feasible, the objective never increases and the
method ends at the unique minimiser in finitely many steps.

:class:`BoxQP` holds one H: the inverse H_FF⁻¹ of every working set it meets is
computed once (Cholesky) and kept, with the work arrays of that set, so an update that
meets a known working set (the usual case in a closed loop: the same bounds active as
before, or none) does a few matrix–vector products into preallocated arrays and
allocates only its result. :func:`solve_box_qp` is the one-shot form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BoxQP", "BoxQPResult", "solve_box_qp"]


@dataclass(frozen=True)
class BoxQPResult:
    """Minimiser ``x (K,)``, active-set iterations, and whether the KKT check passed."""

    x: np.ndarray
    iterations: int
    converged: bool


class _WorkingSet:
    """What one working set W needs: free/held indices, H_FF⁻¹, H_FW and work arrays."""

    def __init__(self, hessian: np.ndarray, held: np.ndarray) -> None:
        self.free = np.flatnonzero(~held)
        self.held = np.flatnonzero(held)
        all_free = not self.held.size
        h_ff = hessian.copy() if all_free else hessian[np.ix_(self.free, self.free)]
        if self.free.size:
            chol = np.linalg.cholesky(h_ff)  # LinAlgError: H is not positive definite
            inv_l = np.linalg.inv(chol)
            inverse = inv_l.T @ inv_l
            self.inverse = np.ascontiguousarray(0.5 * (inverse + inverse.T))
        else:
            self.inverse = np.zeros((0, 0))
        self.h_fw = np.zeros((self.free.size, 0)) if all_free else np.ascontiguousarray(
            hessian[np.ix_(self.free, self.held)])
        self.all_free = all_free  # W empty: x, l, u need no gathering
        self.rhs = np.empty(self.free.size)  # g_F + H_FW θ_W
        self.target = np.empty(self.free.size)  # the minimiser on W
        self.x_free = np.empty(self.free.size)
        self.x_held = np.empty(self.held.size)
        self.lo_free = np.empty(self.free.size)
        self.hi_free = np.empty(self.free.size)
        self.inside = np.empty(self.free.size, dtype=bool)


class BoxQP:
    """The box QP of one Hessian H (K, K), re-solved for new g, bounds and warm starts.

    Args:
        hessian: H (K, K), symmetric positive definite (symmetrised on entry).
        max_sets: working sets whose factorisation is kept (the oldest is dropped beyond).
    """

    def __init__(self, hessian: np.ndarray, max_sets: int = 64) -> None:
        h = np.asarray(hessian, dtype=np.float64)
        if h.ndim != 2 or h.shape[0] != h.shape[1]:
            raise ValueError(f"BoxQP: H must be (K, K), got {h.shape}")
        self.k = h.shape[0]
        self.max_sets = int(max_sets)
        self.set_hessian(h)
        self._x = np.empty(self.k)
        self._grad = np.empty(self.k)
        self._at_lower = np.empty(self.k, dtype=bool)
        self._at_upper = np.empty(self.k, dtype=bool)
        self._held = np.empty(self.k, dtype=bool)
        self._abs = np.empty(self.k)
        self._checked: tuple = (None, None)  # the bound arrays last checked (l ≤ u)

    def set_hessian(self, hessian: np.ndarray) -> None:
        """Replace H by ``hessian`` (K, K) of the same size (symmetrised on entry), dropping
        the kept factorisations; the work arrays stay (a learning loop's new nodes)."""
        h = np.asarray(hessian, dtype=np.float64)
        if h.shape != (self.k, self.k):
            raise ValueError(f"BoxQP.set_hessian: H must be ({self.k}, {self.k}), got {h.shape}")
        self.hessian = np.ascontiguousarray(0.5 * (h + h.T))
        self.scale_h = float(np.max(np.abs(self.hessian), initial=0.0))
        self._sets: dict[bytes, _WorkingSet] = {}

    @property
    def n_factorisations(self) -> int:
        """Working sets factorised so far (kept ones)."""
        return len(self._sets)

    def _working_set(self) -> _WorkingSet:
        np.logical_or(self._at_lower, self._at_upper, out=self._held)
        key = self._held.tobytes()
        found = self._sets.get(key)
        if found is None:
            if len(self._sets) >= self.max_sets:
                self._sets.pop(next(iter(self._sets)))
            found = self._sets[key] = _WorkingSet(self.hessian, self._held.copy())
        return found

    def solve(self, gradient: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              start: np.ndarray | None = None, max_iter: int | None = None) -> BoxQPResult:
        """Minimise ½θᵀHθ + gᵀθ over l ≤ θ ≤ u (module docstring).

        Args:
            gradient: g (K,).
            lower, upper: bounds (K,) with l ≤ u (±inf allowed).
            start: warm start θ₀ (K,), clipped into the box (default: the clipped zero); the
                variables it holds at a bound are the first working set.
            max_iter: active-set iterations allowed (default 10·K + 10).

        Returns:
            :class:`BoxQPResult` (``x`` a new array); ``converged`` is False only if
            ``max_iter`` ran out.
        """
        k = self.k
        g = np.asarray(gradient, dtype=np.float64)
        lo = np.asarray(lower, dtype=np.float64)
        hi = np.asarray(upper, dtype=np.float64)
        if g.shape != (k,) or lo.shape != (k,) or hi.shape != (k,):
            raise ValueError(f"solve_box_qp: H {self.hessian.shape}, g {g.shape}, l {lo.shape}, "
                             f"u {hi.shape} must be (K, K), (K,), (K,), (K,)")
        if lo is not self._checked[0] or hi is not self._checked[1]:  # once per bound arrays
            if np.any(lo > hi):
                raise ValueError("solve_box_qp: every lower bound must be <= its upper bound")
            self._checked = (lo, hi)
        x, grad = self._x, self._grad
        if start is None:
            x.fill(0.0)
        else:
            x[:] = start
        np.maximum(x, lo, out=x)
        np.minimum(x, hi, out=x)
        np.less_equal(x, lo, out=self._at_lower)
        np.greater_equal(x, hi, out=self._at_upper)
        np.logical_not(self._at_lower, out=self._held)
        self._at_upper &= self._held
        limit = 10 * k + 10 if max_iter is None else int(max_iter)
        tol = None
        for it in range(limit):
            ws = self._working_set()
            free, held = ws.free, ws.held
            if free.size:
                # the minimiser on W: θ_F = −H_FF⁻¹ (g_F + H_FW θ_W)
                if ws.all_free:
                    np.dot(ws.inverse, g, out=ws.target)
                    x_free, lo_f, hi_f = x, lo, hi
                else:
                    g.take(free, out=ws.rhs)
                    x.take(held, out=ws.x_held)
                    ws.rhs += ws.h_fw @ ws.x_held
                    np.dot(ws.inverse, ws.rhs, out=ws.target)
                    x_free = x.take(free, out=ws.x_free)
                    lo_f, hi_f = lo.take(free, out=ws.lo_free), hi.take(free, out=ws.hi_free)
                np.negative(ws.target, out=ws.target)
                alpha, blocking, to_upper = _ratio_test(ws, x_free, lo_f, hi_f)
                if alpha < 1.0:  # a bound blocks the way: it joins W
                    ws.target -= x_free
                    ws.target *= alpha
                    ws.target += x_free
                    x.put(free, ws.target)
                    np.maximum(x, lo, out=x)
                    np.minimum(x, hi, out=x)
                    if to_upper:
                        x[blocking], self._at_upper[blocking] = hi[blocking], True
                    else:
                        x[blocking], self._at_lower[blocking] = lo[blocking], True
                    continue
                x.put(free, ws.target)
            if ws.all_free:
                return BoxQPResult(x.copy(), it + 1, True)
            # the minimiser on W is feasible: check the multipliers of W
            np.dot(self.hessian, x, out=grad)
            grad += g
            if tol is None:  # x is finite: clipped from a finite start, then steps
                scale = max(float(np.abs(g, out=self._abs).max()), self.scale_h, 1e-300)
                tol = 1e-12 * scale * (1.0 + float(np.abs(x, out=self._abs).max()))
            worst, wrong = -1, tol
            for i in held:
                value = -grad[i] if self._at_lower[i] else grad[i]
                if value > wrong:
                    worst, wrong = int(i), float(value)
            if worst < 0:
                return BoxQPResult(x.copy(), it + 1, True)
            self._at_lower[worst] = self._at_upper[worst] = False  # wrong-signed multiplier
        return BoxQPResult(x.copy(), limit, False)


def _ratio_test(ws: _WorkingSet, x_free: np.ndarray, lo_f: np.ndarray, hi_f: np.ndarray
                ) -> tuple[float, int, bool]:
    """Largest α ≤ 1 with x_F + α(θ_F − x_F) in the box: (α, blocking index, at its upper)."""
    target, inside = ws.target, ws.inside
    if np.greater_equal(target, lo_f, out=inside).all() and \
            np.less_equal(target, hi_f, out=inside).all():
        return 1.0, -1, False
    step = target - x_free  # a bound blocks: the rare path may allocate
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(step < 0, (lo_f - x_free) / step,
                        np.where(step > 0, (hi_f - x_free) / step, np.inf))
    j = int(np.argmin(room))
    return min(1.0, max(0.0, float(room[j]))), int(ws.free[j]), bool(step[j] > 0)


def solve_box_qp(hessian: np.ndarray, gradient: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, start: np.ndarray | None = None,
                 max_iter: int | None = None) -> BoxQPResult:
    """Minimise ½θᵀHθ + gᵀθ over l ≤ θ ≤ u (module docstring); one-shot :class:`BoxQP`.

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
    k = np.asarray(gradient).size
    if h.shape != (k, k):
        raise ValueError(f"solve_box_qp: H {h.shape}, g {np.shape(gradient)}, l "
                         f"{np.shape(lower)}, u {np.shape(upper)} must be (K, K), (K,), (K,), "
                         "(K,)")
    return BoxQP(h).solve(gradient, lower, upper, start, max_iter)
