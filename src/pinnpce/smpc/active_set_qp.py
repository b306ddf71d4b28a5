"""Dense dual active-set (Goldfarb–Idnani) solver for small strictly convex QPs, warm-started.

Solves

    min_x  ½ xᵀ H x + gᵀ x   subject to   l ≤ x ≤ u,   A x ≤ b,

H (K, K) symmetric positive definite, K small (the condensed SMPC subproblem of
:mod:`pinnpce.smpc.sqp`: K = N_c·m free moves, the rows A the tightened chance
constraints of eq. smpc_chance_tightened linearised at the current plan). The bounds
are rows too: the constraint list is C = [A; I; −I], d = [b; u; −l] (infinite bounds
are never violated, so never enter), and a *working set* W is a list of indices into
it (0..p−1 the rows of A, p..p+K−1 the upper bounds, p+K..p+2K−1 the lower bounds).

Method (Goldfarb & Idnani, Math. Programming 27, 1983, the dual method of quadprog
and DAQP): start from the minimiser on W with multipliers λ_W ≥ 0 (dual feasible;
the unconstrained minimiser −H⁻¹g when W = ∅), pick the most violated constraint p
(c_pᵀx − d_p > 0) and raise its multiplier t: with S = C_W H⁻¹ C_Wᵀ the primal step is
x ← x − t z, z = H⁻¹c_p − H⁻¹C_Wᵀ S⁻¹ C_W H⁻¹ c_p, and λ_W ← λ_W − t S⁻¹C_W H⁻¹c_p; t
stops at the full step (c_pᵀx = d_p: p joins W) or at a partial step (a multiplier of W
reaches 0: it leaves W and p is tried again). Every step raises the dual objective,
so the method ends in finitely many steps, either at the optimum (no violated
constraint) or with a proof of infeasibility (p violated, z = 0 and no multiplier of
W can decrease: c_p is a non-negative combination of the active rows with the wrong
sign). H⁻¹ and H⁻¹Cᵀ are formed once per H (:class:`ActiveSetQP`); the Cholesky
factor of S is extended by one row when a constraint joins W (a triangular solve)
and refactorised when one leaves.

Warm start: the working set of the previous call (the SMPC's previous update or SQP
iteration) is the first W; its equality-constrained minimiser is computed, rows with a
negative multiplier (or linearly dependent on the others) are dropped, and the dual
method goes on from there, so an update whose active set has not changed takes no
iteration beyond the check. The primal warm start is that minimiser: the dual method
needs no feasible starting point.

Soft form (:func:`soften`): where the QP is infeasible (a linearisation of the chance
rows no input satisfies) or the iteration cap runs out, the caller re-solves the
always-feasible elastic problem with slacks s ≥ 0 on the rows of A,

    min ½ xᵀHx + gᵀx + ρ Σ s + ½ ε Σ s²   s.t.  l ≤ x ≤ u,  A x − s ≤ b,  s ≥ 0,

the exact l1 penalty ρ = ``smpc.slack_penalty`` of
:class:`~pinnpce.smpc.qp_controller.QPController`, with the small curvature ε =
:data:`SLACK_CURVATURE` · ρ that keeps the problem strictly convex (a violation s is
charged ρ (1 + ½·10⁻⁶ s) instead of ρ: the same minimiser to ~1e-6 relative in s).
Bound-only problems have the primal method of :mod:`pinnpce.smpc.box_qp`, which
keeps one factorisation per working set of the bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["ActiveSetQP", "ActiveSetQPResult", "SLACK_CURVATURE", "soften", "solve_qp"]

#: ε/ρ of the soft form's slack curvature ½ ε Σ s² (module docstring)
SLACK_CURVATURE = 1e-6

#: a constraint c_j counts as linearly dependent on the working set when the H⁻¹-projected
#: c_jᵀz is below this fraction of c_jᵀH⁻¹c_j (z = 0 in exact arithmetic)
DEPENDENCE_TOL = 1e-10


@dataclass(frozen=True)
class ActiveSetQPResult:
    """One solve.

    Attributes:
        x: ``(K,)`` the minimiser (the last iterate where not ``optimal``).
        multipliers: ``(p,)`` λ ≥ 0 of the rows A x ≤ b.
        bound_multipliers: ``(K,)`` of the bounds, positive at an active upper bound,
            negative at an active lower bound (Hx + g + Aᵀλ + ν = 0 at the optimum).
        working_set: ``(|W|,)`` the active constraints, indices into [A; I; −I]
            (module docstring): the warm start of the next call.
        iterations: dual steps (full and partial) taken.
        status: ``"optimal"``, ``"infeasible"`` (proved) or ``"iteration_limit"``.
    """

    x: np.ndarray
    multipliers: np.ndarray
    bound_multipliers: np.ndarray
    working_set: np.ndarray
    iterations: int
    status: str

    @property
    def optimal(self) -> bool:
        return self.status == "optimal"


class ActiveSetQP:
    """The QPs of one Hessian H (K, K), re-solved for new g, bounds, rows and warm starts.

    Args:
        hessian: H (K, K), symmetric positive definite (symmetrised on entry).

    Raises:
        ValueError: H is not square, not finite, or not positive definite.
    """

    def __init__(self, hessian: np.ndarray) -> None:
        h = np.asarray(hessian, dtype=np.float64)
        if h.ndim != 2 or h.shape[0] != h.shape[1]:
            raise ValueError(f"ActiveSetQP: H must be (K, K), got {h.shape}")
        if not np.all(np.isfinite(h)):
            raise ValueError("ActiveSetQP: H holds NaN or inf")
        self.hessian = 0.5 * (h + h.T)
        self.k = h.shape[0]
        try:
            factor = scipy.linalg.cho_factor(self.hessian, lower=True)
        except np.linalg.LinAlgError:
            raise ValueError("ActiveSetQP: H must be positive definite (a strictly convex QP); "
                             "add a small multiple of I to the Hessian") from None
        self._factor = factor
        self.inverse = scipy.linalg.cho_solve(factor, np.eye(self.k))
        self.inverse = 0.5 * (self.inverse + self.inverse.T)

    def solve(self, gradient: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              rows: np.ndarray | None = None, rhs: np.ndarray | None = None,
              working_set: np.ndarray | None = None, max_iter: int | None = None
              ) -> ActiveSetQPResult:
        """Minimise ½xᵀHx + gᵀx over l ≤ x ≤ u, A x ≤ b (module docstring).

        Args:
            gradient: g (K,).
            lower, upper: bounds (K,) with l ≤ u (±inf allowed).
            rows: A (p, K) (None: no rows, p = 0).
            rhs: b (p,).
            working_set: warm start W (|W|,), indices into [A; I; −I] (e.g. the previous
                result's ``working_set``); invalid or dependent entries are dropped.
            max_iter: dual steps allowed (default 10·(K + p) + 10).

        Returns:
            :class:`ActiveSetQPResult`.
        """
        k = self.k
        g = np.asarray(gradient, dtype=np.float64).reshape(-1)
        lo = np.asarray(lower, dtype=np.float64).reshape(-1)
        hi = np.asarray(upper, dtype=np.float64).reshape(-1)
        a = np.zeros((0, k)) if rows is None else np.atleast_2d(np.asarray(rows, np.float64))
        b = np.zeros(0) if rhs is None else np.asarray(rhs, dtype=np.float64).reshape(-1)
        if g.shape != (k,) or lo.shape != (k,) or hi.shape != (k,) or a.shape[1:] != (k,) \
                or b.shape != (a.shape[0],):
            raise ValueError(f"ActiveSetQP.solve: H {self.hessian.shape}, g {g.shape}, l "
                             f"{lo.shape}, u {hi.shape}, A {a.shape}, b {b.shape} must be "
                             "(K, K), (K,), (K,), (K,), (p, K), (p,)")
        if np.any(lo > hi):
            raise ValueError("ActiveSetQP.solve: every lower bound must be <= its upper bound")
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(a)) and not np.any(np.isnan(b))):
            raise ValueError("ActiveSetQP.solve: g, A, b must be finite")
        p = a.shape[0]
        limit = 10 * (k + p) + 10 if max_iter is None else int(max_iter)
        return _DualSolver(self, g, lo, hi, a, b).run(working_set, limit)


class _DualSolver:
    """The state of one Goldfarb–Idnani solve (module docstring)."""

    def __init__(self, qp: ActiveSetQP, g: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 a: np.ndarray, b: np.ndarray) -> None:
        k, p = qp.k, a.shape[0]
        self.k, self.p = k, p
        self.c = np.vstack([a, np.eye(k), -np.eye(k)])                  # (p + 2K, K)
        self.d = np.concatenate([b, hi, -lo])                            # (p + 2K,)
        self.u = np.hstack([qp.inverse @ a.T, qp.inverse, -qp.inverse])  # H⁻¹ Cᵀ (K, p + 2K)
        self.norm = np.linalg.norm(self.c, axis=1)
        self.x = -(qp.inverse @ g)
        self.scale = 1.0 + float(np.max(np.abs(np.where(np.isfinite(self.d), self.d, 0.0)),
                                        initial=0.0))
        self.w: list[int] = []
        self.lam = np.zeros(0)
        self.chol = np.zeros((0, 0))

    # -- the Cholesky factor of S = C_W H⁻¹ C_Wᵀ ----------------------------------------
    def _refactor(self) -> bool:
        if not self.w:
            self.chol = np.zeros((0, 0))
            return True
        idx = np.asarray(self.w)
        s = self.c[idx] @ self.u[:, idx]
        try:
            self.chol = np.linalg.cholesky(0.5 * (s + s.T))
        except np.linalg.LinAlgError:
            return False
        return True

    def _s_solve(self, rhs: np.ndarray) -> np.ndarray:
        if not self.w:
            return np.zeros(0)
        y = scipy.linalg.solve_triangular(self.chol, rhs, lower=True, check_finite=False)
        return scipy.linalg.solve_triangular(self.chol, y, lower=True, trans="T",
                                             check_finite=False)

    def _append(self, j: int, w_col: np.ndarray, depth: float) -> None:
        """Add j to W; ``w_col`` = C_W H⁻¹ c_j, ``depth`` = c_jᵀ z > 0 (the new pivot²)."""
        n = len(self.w)
        new = np.zeros((n + 1, n + 1))
        new[:n, :n] = self.chol
        if n:
            new[n, :n] = scipy.linalg.solve_triangular(self.chol, w_col, lower=True,
                                                       check_finite=False)
        new[n, n] = np.sqrt(depth)
        self.chol = new
        self.w.append(j)

    def _tol(self, j: int) -> float:
        return 1e-10 * (self.scale + self.norm[j] * float(np.max(np.abs(self.x), initial=0.0)))

    # -- warm start ------------------------------------------------------------------------
    def _warm(self, working_set: np.ndarray | None) -> None:
        if working_set is None:
            return
        n_c = self.c.shape[0]
        x0 = self.x.copy()
        for j in dict.fromkeys(int(i) for i in np.asarray(working_set).reshape(-1)):
            if not 0 <= j < n_c or not np.isfinite(self.d[j]):
                continue
            col = self.u[:, j]
            w_col = self.c[self.w] @ col if self.w else np.zeros(0)
            r = self._s_solve(w_col)
            z = col - (self.u[:, self.w] @ r if self.w else 0.0)
            depth = float(self.c[j] @ z)
            if len(self.w) < self.k and \
                    depth > DEPENDENCE_TOL * max(float(self.c[j] @ col), 1e-300):  # independent
                self._append(j, w_col, depth)
        while self.w:  # the minimiser on W and its multipliers; drop the negative ones
            idx = np.asarray(self.w)
            lam = self._s_solve(self.c[idx] @ x0 - self.d[idx])
            worst = int(np.argmin(lam))
            if lam[worst] >= 0.0:
                self.lam = lam
                self.x = x0 - self.u[:, idx] @ lam
                return
            del self.w[worst]
            self._refactor()
        self.lam = np.zeros(0)
        self.x = x0

    # -- the dual method -----------------------------------------------------------------------
    def run(self, working_set: np.ndarray | None, limit: int) -> ActiveSetQPResult:
        self._warm(working_set)
        iterations = 0
        status = "optimal"
        active = np.zeros(self.c.shape[0], dtype=bool)
        while True:
            active[:] = False
            active[self.w] = True
            with np.errstate(invalid="ignore"):
                violation = self.c @ self.x - self.d  # inf bounds: −inf, never violated
            violation[active] = -np.inf
            scaled = violation / np.maximum(self.norm, 1e-300)
            j = int(np.argmax(scaled))
            if not violation[j] > self._tol(j):
                break
            if iterations >= limit:
                status = "iteration_limit"
                break
            t_j = 0.0  # the multiplier of j raised so far
            while True:
                iterations += 1
                col = self.u[:, j]
                idx = self.w
                w_col = self.c[idx] @ col if idx else np.zeros(0)
                r = self._s_solve(w_col)
                z = col - (self.u[:, idx] @ r if idx else 0.0)
                depth = float(self.c[j] @ z)
                s_j = float(self.c[j] @ self.x - self.d[j])
                independent = len(idx) < self.k and \
                    depth > DEPENDENCE_TOL * max(float(self.c[j] @ col), 1e-300)
                full = s_j / depth if independent else np.inf  # z = 0: c_j depends on C_W
                partial, drop = np.inf, -1
                if idx:
                    positive = r > 1e-14 * max(float(np.max(np.abs(r))), 1e-300)
                    if np.any(positive):
                        ratios = np.where(positive, self.lam / np.where(positive, r, 1.0), np.inf)
                        drop = int(np.argmin(ratios))
                        partial = max(float(ratios[drop]), 0.0)
                if not np.isfinite(full) and not np.isfinite(partial):
                    status = "infeasible"
                    break
                step = min(full, partial)
                if np.isfinite(full):
                    self.x = self.x - step * z
                self.lam = self.lam - step * r if idx else self.lam
                t_j += step
                if full <= partial:  # j joins W
                    self._append(j, w_col, depth)
                    self.lam = np.append(self.lam, t_j)
                    break
                del self.w[drop]  # a multiplier of W reached 0: it leaves, j is tried again
                self.lam = np.delete(self.lam, drop)
                if not self._refactor():
                    status = "iteration_limit"  # numerically dependent rows: give up here
                    break
                if iterations >= limit:
                    status = "iteration_limit"
                    break
            if status != "optimal":
                break
        return self._result(iterations, status)

    def _result(self, iterations: int, status: str) -> ActiveSetQPResult:
        p, k = self.p, self.k
        full = np.zeros(self.c.shape[0])
        if self.w:
            full[np.asarray(self.w)] = self.lam
        return ActiveSetQPResult(self.x.copy(), full[:p].copy(), full[p:p + k] - full[p + k:],
                                 np.asarray(self.w, dtype=np.int64), iterations, status)


def soften(hessian: np.ndarray, gradient: np.ndarray, lower: np.ndarray, upper: np.ndarray,
           rows: np.ndarray, penalty: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The elastic (soft) form of the module docstring in the variables y = (x, s).

    Args:
        hessian: H (K, K); gradient: g (K,); lower, upper: l, u (K,); rows: A (p, K);
        penalty: ρ > 0, the exact-penalty weight of Σ s.

    Returns:
        ``(H_y (K + p, K + p), g_y (K + p,), l_y (K + p,), u_y (K + p,), A_y (p, K + p))``
        with H_y = diag(H, ε I), g_y = (g, ρ 1), l_y = (l, 0), u_y = (u, ∞), A_y = [A, −I]
        (the rows' right-hand side b is unchanged).
    """
    if not penalty > 0:
        raise ValueError(f"soften: the slack penalty (smpc.slack_penalty) must be > 0, got "
                         f"{penalty}")
    h = np.asarray(hessian, dtype=np.float64)
    a = np.atleast_2d(np.asarray(rows, dtype=np.float64))
    k, p = h.shape[0], a.shape[0]
    h_y = np.zeros((k + p, k + p))
    h_y[:k, :k] = h
    h_y[k:, k:] = np.eye(p) * SLACK_CURVATURE * float(penalty)
    g_y = np.concatenate([np.asarray(gradient, dtype=np.float64), np.full(p, float(penalty))])
    l_y = np.concatenate([np.asarray(lower, dtype=np.float64), np.zeros(p)])
    u_y = np.concatenate([np.asarray(upper, dtype=np.float64), np.full(p, np.inf)])
    return h_y, g_y, l_y, u_y, np.hstack([a, -np.eye(p)])


def solve_qp(hessian: np.ndarray, gradient: np.ndarray, lower: np.ndarray, upper: np.ndarray,
             rows: np.ndarray | None = None, rhs: np.ndarray | None = None,
             working_set: np.ndarray | None = None, max_iter: int | None = None
             ) -> ActiveSetQPResult:
    """Minimise ½xᵀHx + gᵀx over l ≤ x ≤ u, A x ≤ b; one-shot :class:`ActiveSetQP`.

    Args:
        hessian: H (K, K), symmetric positive definite.
        gradient: g (K,).
        lower, upper: bounds (K,) with l ≤ u (±inf allowed).
        rows: A (p, K) or None; rhs: b (p,).
        working_set: warm start (|W|,), indices into [A; I; −I].
        max_iter: dual steps allowed (default 10·(K + p) + 10).

    Returns:
        :class:`ActiveSetQPResult`.
    """
    return ActiveSetQP(hessian).solve(gradient, lower, upper, rows, rhs, working_set, max_iter)
