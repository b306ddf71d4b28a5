"""Dense dual active-set (Goldfarb–Idnani) solver for small strictly convex QPs, warm-started.

Solves

    min_x  ½ xᵀ H x + gᵀ x   subject to   l ≤ x ≤ u,   A x ≤ b,

H (K, K) symmetric positive definite, K small (the condensed SMPC subproblem of
:mod:`pinnpce.smpc.control.sqp`: K = N_c·m free moves, the rows A the tightened chance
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
sign). H⁻¹ is formed once per H (:class:`ActiveSetQP`), H⁻¹Cᵀ once per solve; S⁻¹ is
bordered when a constraint joins W and downdated when one leaves (O(|W|²) each),
refreshed from a Cholesky factorisation of S every few changes.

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
:class:`~pinnpce.smpc.control.qp_controller.QPController`, with the small curvature ε =
:data:`SLACK_CURVATURE` · ρ that keeps the problem strictly convex (a violation s is
charged ρ (1 + ½·10⁻⁶ s) instead of ρ: the same minimiser to ~1e-6 relative in s).
Bound-only problems have the primal method of :mod:`pinnpce.smpc.control.box_qp`, which
keeps one factorisation per working set of the bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

__all__ = ["ActiveSetQP", "ActiveSetQPResult", "SLACK_CURVATURE", "hessian_factor", "qp_data",
           "soften", "solve_qp"]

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


def hessian_factor(hessian: np.ndarray, who: str) -> tuple[np.ndarray, np.ndarray]:
    """The checked QP Hessian H (K, K), symmetrised ½(H + Hᵀ), and its lower Cholesky factor
    L (K, K), H = L Lᵀ (LAPACK's potrf directly: what ``cho_factor`` calls, lower, without
    its checks, H being checked finite here: one QP per update in a learning loop).

    Args:
        hessian: H (K, K).
        who: the class named in the error messages.

    Returns:
        (½(H + Hᵀ) (K, K), L (K, K)).

    Raises:
        ValueError: naming ``who``: H not square, not finite, or not positive definite.
    """
    h = np.asarray(hessian, dtype=np.float64)
    if h.ndim != 2 or h.shape[0] != h.shape[1]:
        raise ValueError(f"{who}: H must be (K, K), got {h.shape}")
    if not np.all(np.isfinite(h)):
        raise ValueError(f"{who}: H holds NaN or inf")
    symmetric = 0.5 * (h + h.T)
    factor, info = lapack.dpotrf(symmetric, lower=1, clean=0)
    if info != 0:
        raise ValueError(f"{who}: H must be positive definite (a strictly convex QP); "
                         "add a small multiple of I to the Hessian")
    return symmetric, factor


def qp_data(k: int, who: str, gradient: np.ndarray, lower: np.ndarray, upper: np.ndarray,
            rows: np.ndarray | None, rhs: np.ndarray | None) -> tuple[np.ndarray, ...]:
    """The checked data of one QP solve (one-line errors naming ``who``).

    Args:
        k: K, the number of variables; gradient: g (K,); lower, upper: l, u (K,), l ≤ u
            (±inf allowed); rows: A (p, K) or None (p = 0); rhs: b (p,) or None.
        who: the method named in the error messages.

    Returns:
        (g (K,), l (K,), u (K,), A (p, K) C-contiguous, b (p,)), float64.

    Raises:
        ValueError: wrong shapes, a lower bound above its upper bound, or g, A, b not finite
            (b may hold +inf: a row that never binds).
    """
    g = np.asarray(gradient, dtype=np.float64).reshape(-1)
    lo = np.asarray(lower, dtype=np.float64).reshape(-1)
    hi = np.asarray(upper, dtype=np.float64).reshape(-1)
    a = np.zeros((0, k)) if rows is None else np.ascontiguousarray(
        np.atleast_2d(np.asarray(rows, np.float64)))
    b = np.zeros(0) if rhs is None else np.asarray(rhs, dtype=np.float64).reshape(-1)
    if g.shape != (k,) or lo.shape != (k,) or hi.shape != (k,) or a.shape[1:] != (k,) \
            or b.shape != (a.shape[0],):
        raise ValueError(f"{who}: H {(k, k)}, g {g.shape}, l {lo.shape}, u {hi.shape}, A "
                         f"{a.shape}, b {b.shape} must be (K, K), (K,), (K,), (K,), (p, K), (p,)")
    if np.any(lo > hi):
        raise ValueError(f"{who}: every lower bound must be <= its upper bound")
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(a)) and not np.any(np.isnan(b))):
        raise ValueError(f"{who}: g, A, b must be finite")
    return g, lo, hi, a, b


class ActiveSetQP:
    """The QPs of one Hessian H (K, K), re-solved for new g, bounds, rows and warm starts.

    Args:
        hessian: H (K, K), symmetric positive definite (symmetrised on entry).

    Raises:
        ValueError: H is not square, not finite, or not positive definite.
    """

    def __init__(self, hessian: np.ndarray) -> None:
        self.hessian, factor = hessian_factor(hessian, "ActiveSetQP")
        self.k = self.hessian.shape[0]
        self._factor = (factor, True)
        inverse, _ = lapack.dpotrs(factor, np.eye(self.k), lower=1)
        self.inverse = 0.5 * (inverse + inverse.T)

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
        g, lo, hi, a, b = qp_data(k, "ActiveSetQP.solve", gradient, lower, upper, rows, rhs)
        p = a.shape[0]
        limit = 10 * (k + p) + 10 if max_iter is None else int(max_iter)
        return _DualSolver(self, g, lo, hi, a, b).run(working_set, limit)


class _DualSolver:
    """The state of one Goldfarb–Idnani solve (module docstring).

    Holds W, λ_W, U_W = H⁻¹C_Wᵀ (K, |W|) and S⁻¹ (|W|, |W|), S = C_W H⁻¹ C_Wᵀ: S⁻¹ is
    bordered when a constraint joins W (O(|W|²)), downdated by its Schur complement when
    one leaves, and recomputed from a Cholesky factorisation every :data:`REFRESH` changes
    (round-off of the updates).
    """

    REFRESH = 32

    def __init__(self, qp: ActiveSetQP, g: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 a: np.ndarray, b: np.ndarray) -> None:
        k, p = qp.k, a.shape[0]
        self.k, self.p = k, p
        # the finite constraints of [A; I; −I] (an infinite bound never enters W); ``index``
        # maps them to their place in the full list, ``position`` back (−1: not kept)
        up, down = np.flatnonzero(np.isfinite(hi)), np.flatnonzero(np.isfinite(lo))
        self.index = np.concatenate([np.arange(p), p + up, p + k + down])
        self.position = np.full(p + 2 * k, -1, dtype=np.int64)
        self.position[self.index] = np.arange(self.index.size)
        n_up, n_c = up.size, p + up.size + down.size
        self.c = np.zeros((n_c, k))                                       # [A; I_up; −I_down]
        self.c[:p] = a
        self.c[p + n_up:] = -0.0
        self.c[p + np.arange(n_up), up] = 1.0
        self.c[p + n_up + np.arange(down.size), down] = -1.0
        self.d = np.concatenate([b, hi[up], -lo[down]])                  # (n_c,)
        # U = H⁻¹Cᵀ (K, n_c) and c_jᵀH⁻¹c_j: the bounds' columns are ±columns of H⁻¹, the
        # rows' are formed when a row is first looked at (:meth:`_column`; few ever are)
        inverse = qp.inverse
        self.u = np.empty((k, n_c))
        self.u[:, p:p + n_up] = inverse[:, up]
        self.u[:, p + n_up:] = -inverse[:, down]
        self.self_dot = np.empty(n_c)
        diagonal = np.diag(inverse)
        self.self_dot[p:p + n_up] = diagonal[up]
        self.self_dot[p + n_up:] = diagonal[down]
        self._formed = np.zeros(n_c, dtype=bool)
        self._formed[p:] = True
        self._inverse = inverse
        self.norm = np.ones(n_c)  # ‖±e_i‖ = 1
        self.norm[:p] = np.linalg.norm(a, axis=1)
        self.x = -(qp.inverse @ g)
        self.x_free = self.x.copy()  # the unconstrained minimiser −H⁻¹g
        self.scale = 1.0 + float(np.max(np.abs(np.where(np.isfinite(self.d), self.d, 0.0)),
                                        initial=0.0))
        self.w: list[int] = []
        self.lam = np.zeros(0)
        self.uw = np.zeros((k, 0))
        self.s_inv = np.zeros((0, 0))
        self._changes = 0
        self._fresh = True

    def _column(self, j: int) -> np.ndarray:
        """U's column H⁻¹c_j (K,), formed on first use (and c_jᵀH⁻¹c_j with it)."""
        if not self._formed[j]:
            self.u[:, j] = self._inverse @ self.c[j]
            self.self_dot[j] = float(self.c[j] @ self.u[:, j])
            self._formed[j] = True
        return self.u[:, j]

    def _columns(self, w: list[int]) -> np.ndarray:
        """U's columns of ``w`` (K, |w|)."""
        missing = [j for j in w if not self._formed[j]]
        if missing:
            cols = self._inverse @ self.c[missing].T
            self.u[:, missing] = cols
            self.self_dot[missing] = np.einsum("ik,ki->i", self.c[missing], cols)
            self._formed[missing] = True
        return self.u[:, w]

    # -- S⁻¹ ---------------------------------------------------------------------------------
    def _set(self, w: list[int]) -> bool:
        """W = ``w`` with S⁻¹ from a Cholesky factorisation; False if S is not positive definite."""
        self.w = list(w)
        self._changes = 0
        self._fresh = True  # S⁻¹ of this W straight from its factorisation (no updates since)
        if not w:
            self.uw, self.s_inv = np.zeros((self.k, 0)), np.zeros((0, 0))
            return True
        self.uw = self._columns(w)
        s = self.c[w] @ self.uw
        # LAPACK's potrf/potrs directly: what cho_factor/cho_solve call, without their checks
        factor, info = lapack.dpotrf(0.5 * (s + s.T), lower=1, clean=0)
        if info != 0:
            return False  # S not positive definite
        inv, _ = lapack.dpotrs(factor, np.eye(len(w)), lower=1)
        self.s_inv = 0.5 * (inv + inv.T)
        return True

    def _direction(self, j: int) -> tuple[np.ndarray, np.ndarray, float]:
        """(z (K,), r (|W|,), c_jᵀz) of raising λ_j (module docstring)."""
        col = self._column(j)
        if not self.w:
            return col, np.zeros(0), float(self.self_dot[j])
        r = self.s_inv @ (self.uw.T @ self.c[j])
        z = col - self.uw @ r
        return z, r, float(self.c[j] @ z)

    def _independent(self, j: int, depth: float) -> bool:
        return len(self.w) < self.k and depth > DEPENDENCE_TOL * max(float(self.self_dot[j]),
                                                                    1e-300)

    def _append(self, j: int, r: np.ndarray, depth: float) -> None:
        """Add j to W (bordered S⁻¹); ``r`` = S⁻¹C_W H⁻¹c_j, ``depth`` = c_jᵀz > 0."""
        n = len(self.w)
        new = np.empty((n + 1, n + 1))
        new[:n, :n] = self.s_inv + np.outer(r, r) / depth
        new[:n, n] = new[n, :n] = -r / depth
        new[n, n] = 1.0 / depth
        self.s_inv = new
        self.uw = np.column_stack([self.uw, self._column(j)])
        self.w.append(j)
        self._changes += 1
        self._fresh = False
        if self._changes >= self.REFRESH:
            self._set(self.w)

    def _remove(self, i: int) -> bool:
        """Drop the i-th member of W (Schur downdate of S⁻¹)."""
        keep = np.delete(np.arange(len(self.w)), i)
        col = self.s_inv[keep, i]
        self.s_inv = self.s_inv[np.ix_(keep, keep)] - np.outer(col, col) / self.s_inv[i, i]
        self.uw = self.uw[:, keep]
        del self.w[i]
        self._changes += 1
        self._fresh = False
        if self._changes >= self.REFRESH:
            return self._set(self.w)
        return True

    def _tol(self, j: int) -> float:
        return 1e-10 * (self.scale + self.norm[j] * float(np.max(np.abs(self.x), initial=0.0)))

    # -- warm start ------------------------------------------------------------------------
    def _warm(self, working_set: np.ndarray | None) -> None:
        if working_set is None:
            return
        full = self.position.size
        wanted = [int(self.position[j]) for j in dict.fromkeys(
            int(i) for i in np.asarray(working_set).reshape(-1)) if 0 <= j < full]
        wanted = [j for j in wanted if j >= 0 and np.isfinite(self.d[j])]
        # (S⁻¹)_ii c_iᵀH⁻¹c_i = 1 / (the H⁻¹-projected depth of c_i off the others, relative)
        if len(wanted) > self.k or not self._set(wanted) or (wanted and np.max(
                np.diag(self.s_inv) * self.self_dot[wanted]) * DEPENDENCE_TOL > 1.0):
            self._set([])  # dependent rows: add them one by one, skipping the dependent ones
            for j in wanted:
                z, r, depth = self._direction(j)
                if self._independent(j, depth):
                    self._append(j, r, depth)
        x0 = self.x.copy()
        while self.w:  # the minimiser on W and its multipliers; drop the negative ones
            idx = self.w
            lam = self.s_inv @ (self.c[idx] @ x0 - self.d[idx])
            worst = int(np.argmin(lam))
            if lam[worst] >= 0.0:
                self.lam = lam
                self.x = x0 - self.uw @ lam
                return
            self._remove(worst)
        self.lam = np.zeros(0)
        self.x = x0

    # -- the dual method -----------------------------------------------------------------------
    def run(self, working_set: np.ndarray | None, limit: int) -> ActiveSetQPResult:
        """The dual method from the warm start ``working_set`` (|W|,), at most ``limit`` steps."""
        self._warm(working_set)
        iterations = 0
        status = "optimal"
        active = np.zeros(self.c.shape[0], dtype=bool)
        inv_norm = 1.0 / np.maximum(self.norm, 1e-300)
        while True:
            active[:] = False
            active[self.w] = True
            with np.errstate(invalid="ignore"):
                violation = self.c @ self.x - self.d  # inf bounds: −inf, never violated
            violation[active] = -np.inf
            j = int(np.argmax(violation * inv_norm))
            if not violation[j] > self._tol(j):
                break
            if iterations >= limit:
                status = "iteration_limit"
                break
            status, iterations = self._add(j, iterations, limit)
            if status != "optimal":
                break
        # no dual step after a warm start whose S⁻¹ is fresh: the warm start's minimiser is the
        # polished one already (the same factorisation, the same formulas)
        if status == "optimal" and self.w and not (iterations == 0 and self._fresh):
            self._polish()
        return self._result(iterations, status)

    def _step_lengths(self, j: int, r: np.ndarray, depth: float) -> tuple[float, float, int]:
        """(full step, partial step, the member of W a partial step drops) of raising λ_j."""
        s_j = float(self.c[j] @ self.x - self.d[j])
        full = s_j / depth if self._independent(j, depth) else np.inf
        partial, drop = np.inf, -1
        if self.w:
            positive = r > 1e-14 * max(float(np.max(np.abs(r))), 1e-300)
            if np.any(positive):
                ratios = np.where(positive, self.lam / np.where(positive, r, 1.0), np.inf)
                drop = int(np.argmin(ratios))
                partial = max(float(ratios[drop]), 0.0)
        return full, partial, drop

    def _add(self, j: int, iterations: int, limit: int) -> tuple[str, int]:
        """Raise λ_j until j joins W (full step) or the dual proves infeasibility; partial
        steps drop members of W on the way. Returns (status, iterations)."""
        t_j = 0.0  # the multiplier of j raised so far
        while True:
            iterations += 1
            z, r, depth = self._direction(j)
            full, partial, drop = self._step_lengths(j, r, depth)
            if not np.isfinite(full) and not np.isfinite(partial):
                return "infeasible", iterations
            step = min(full, partial)
            if np.isfinite(full):
                self.x = self.x - step * z
            if self.w:
                self.lam = self.lam - step * r
            t_j += step
            if full <= partial:  # j joins W
                self._append(j, r, depth)
                self.lam = np.append(self.lam, t_j)
                return "optimal", iterations
            self.lam = np.delete(self.lam, drop)  # a multiplier reached 0: it leaves W
            if not self._remove(drop):
                return "iteration_limit", iterations  # numerically dependent rows: give up
            if iterations >= limit:
                return "iteration_limit", iterations

    def _polish(self) -> None:
        """The minimiser on the final W from a fresh factorisation of S (the updates' round-off
        removed); kept where its multipliers are non-negative up to round-off."""
        x_free = self.x_free
        if not self._set(self.w):
            return
        idx = self.w
        lam = self.s_inv @ (self.c[idx] @ x_free - self.d[idx])
        if np.all(lam >= -1e-9 * max(1.0, float(np.max(np.abs(lam))))):
            self.lam = np.maximum(lam, 0.0)
            self.x = x_free - self.uw @ lam

    def _result(self, iterations: int, status: str) -> ActiveSetQPResult:
        p, k = self.p, self.k
        full = np.zeros(p + 2 * k)
        w = self.index[np.asarray(self.w, dtype=np.int64)]
        if self.w:
            full[w] = self.lam
        return ActiveSetQPResult(self.x.copy(), full[:p].copy(), full[p:p + k] - full[p + k:],
                                 w.astype(np.int64), iterations, status)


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
