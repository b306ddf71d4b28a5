"""The condensed SMPC QP by DAQP, the C dual active-set solver, behind the interface of
:class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQP`.

Solves the same problem as :mod:`pinnpce.smpc.control.active_set_qp`,

    min_x  ½ xᵀ H x + gᵀ x   subject to   l ≤ x ≤ u,   A x ≤ b,

H (K, K) symmetric positive definite, A (p, K) the tightened chance rows of
eq. smpc_chance_tightened linearised at the current plan (the SQP subproblem of
:mod:`pinnpce.smpc.control.sqp` and the dense NS route), or the soft form of
:func:`~pinnpce.smpc.control.active_set_qp.soften`. The constraints are indexed as there:
C = [A; I; −I], d = [b; u; −l], and a working set W holds indices into it (0..p−1 the
rows, p..p+K−1 the upper bounds, p+K..p+2K−1 the lower bounds).

Method: DAQP (Arnström, Bemporad, Axehill, "A dual active-set solver for embedded
quadratic programming using recursive LDL' updates", IEEE Trans. Automatic Control 67(8),
2022), the dual active-set method of Goldfarb and Idnani on the least-distance problem
min ½‖v‖² over M v ≤ d̃ (v = R x + R⁻ᵀ g, H = RᵀR, M = A R⁻¹), with the LDLᵀ factors of
M_W M_Wᵀ updated recursively when a constraint joins or leaves W, the simple bounds kept
as bounds (rows of R⁻¹). It is given the bounds first (DAQP's
simple bounds) and the rows after them, b's lower side −∞, through one ``daqp.Model``
workspace per row count p (set up at the first solve with p rows: H's factor and the
workspace kept, each later solve an ``update`` of g, A, the bounds and the warm start).
DAQP's set-up forms its v and M with another rounding than its update does (~1e-15
relative), so a result is a function of its data and of whether the object solved a
problem with p rows before: the SMPC builds one object per update and per H (the dense
NS route's cached one is handed out as :meth:`DaqpQP.fresh` each update), so that its
plans depend on the update's data only (the plant order and the worker processes do not
move them). Where the free minimiser −H⁻¹g
meets every constraint it is the optimum and DAQP is not called (DAQP's own first
iterate, without the O(pK²) set-up of M).

Warm start: the members of the previous working set enter DAQP's first working set
(``sense`` = 1, active; with the LOWER flag 2 for a lower bound); DAQP drops those whose
multiplier turns negative, as :class:`ActiveSetQP` does. The returned working set is the
constraints with a non-zero multiplier (an active constraint with a zero multiplier, a
degenerate one, is not carried: it only costs the next solve an iteration).

Multipliers: DAQP's λ (p + K) has, for each two-sided constraint, the sign of the side it
holds (positive at the upper side, negative at the lower), with Hx + g + [I; A]ᵀλ = 0:
the rows' λ ≥ 0 and the bounds' ν, positive at an upper and negative at a lower bound,
the conventions of :class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQPResult`.

Exit flags: 1 ``optimal``; −1 ``infeasible`` (the dual is unbounded: a proof); −4
(iteration limit), −2 (cycling), −6 (an over-determined initial working set) and any
other failure ``iteration_limit``: the caller treats both non-optimal statuses alike
(the soft form of :mod:`pinnpce.smpc.control.sqp`), as it does those of ActiveSetQP.
"""

from __future__ import annotations

import daqp
import numpy as np
from scipy.linalg import lapack

from pinnpce.smpc.control.active_set_qp import (
    ActiveSetQP,
    ActiveSetQPResult,
    hessian_factor,
    qp_data,
)

__all__ = ["CondensedQP", "DaqpQP", "QP_BACKENDS", "condensed_qp"]

#: the values of ``smpc.qp_backend``: the solver of the condensed QPs with rows
QP_BACKENDS = ("daqp", "active_set")

#: DAQP's primal feasibility tolerance (on its normalised constraints): tight, so that a
#: row is not left violated by more than round-off (DAQP's default is 1e-6)
PRIMAL_TOL = 1e-10

#: DAQP's exit flags and the status each one maps to (module docstring)
_STATUS = {1: "optimal", -1: "infeasible"}

#: DAQP's sense flags of a warm-start member: active (1), at its lower side (2)
_ACTIVE, _LOWER = 1, 2


class DaqpQP:
    """The QPs of one Hessian H (K, K) by DAQP, re-solved for new g, bounds, rows and warm
    starts; the interface of :class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQP`.

    Args:
        hessian: H (K, K), symmetric positive definite (symmetrised on entry).

    Raises:
        ValueError: H is not square, not finite, or not positive definite.
    """

    def __init__(self, hessian: np.ndarray) -> None:
        symmetric, factor = hessian_factor(hessian, "DaqpQP")
        self.hessian = np.ascontiguousarray(symmetric)
        self.k = self.hessian.shape[0]
        self._factor = factor  # the Cholesky factor L of H (lower; the free minimiser −H⁻¹g)
        self._models: dict[int, tuple[daqp.Model, int]] = {}  # p -> (workspace, iter_limit)

    def fresh(self) -> DaqpQP:
        """This QP without its DAQP workspaces (H and its factor shared): solves as a new
        object does (module docstring), without re-checking H."""
        new = object.__new__(DaqpQP)
        new.__dict__.update(self.__dict__)
        new._models = {}
        return new

    def __getstate__(self) -> dict:
        """Pickled without DAQP's workspaces (C memory; rebuilt on the next solve)."""
        return {**self.__dict__, "_models": {}}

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
                result's ``working_set``); out-of-range entries and infinite bounds are
                dropped.
            max_iter: DAQP iterations allowed (default 10·(K + p) + 10, as ActiveSetQP).

        Returns:
            :class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQPResult`.
        """
        g, lo, hi, a, b = self._checked(gradient, lower, upper, rows, rhs)
        k, p = self.k, a.shape[0]
        free = self._free_minimiser(g, lo, hi, a, b)
        if free is not None:
            return free
        limit = max(10 * (k + p) + 10 if max_iter is None else int(max_iter), 1)
        bupper = np.concatenate([hi, b])
        blower = np.concatenate([lo, np.full(p, -np.inf)])
        model = self._workspace(g, a, bupper, blower, _sense(working_set, k, p, lo, hi), limit)
        if model is None:  # DAQP refused the data (numerically): the caller's soft form
            return _result(np.zeros(k), np.zeros(k + p), k, p, 0, "iteration_limit")
        x, _, exitflag, info = model.solve()
        status = _STATUS.get(int(exitflag), "iteration_limit")
        return _result(np.asarray(x, dtype=np.float64), np.asarray(info["lam"]), k, p,
                       int(info["iterations"]), status)

    def _checked(self, gradient: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 rows: np.ndarray | None, rhs: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """(g (K,), l (K,), u (K,), A (p, K) C-contiguous, b (p,)), checked (one-line errors)."""
        return qp_data(self.k, "DaqpQP.solve", gradient, lower, upper, rows, rhs)

    def _free_minimiser(self, g: np.ndarray, lo: np.ndarray, hi: np.ndarray, a: np.ndarray,
                        b: np.ndarray) -> ActiveSetQPResult | None:
        """The optimum −H⁻¹g (K,) where it meets every bound and row (no constraint active:
        DAQP's first iterate, without DAQP's set-up of M = A R⁻¹), else None."""
        x, _ = lapack.dpotrs(self._factor, -g, lower=1)
        if (x > hi).any() or (x < lo).any() or (a.shape[0] and (a @ x > b).any()):
            return None
        return _result(x, np.zeros(self.k + a.shape[0]), self.k, a.shape[0], 0, "optimal")

    def _workspace(self, g: np.ndarray, a: np.ndarray, bupper: np.ndarray,
                   blower: np.ndarray, sense: np.ndarray, limit: int) -> daqp.Model | None:
        """DAQP's workspace of H with p = A's rows (set up once: H's factor kept), given this
        solve's g (K,), A (p, K), bounds (K + p,), sense (K + p,) and iteration limit; None
        where DAQP refuses the data."""
        p = a.shape[0]
        kept = self._models.get(p)
        if kept is None:
            model = daqp.Model()
            model.settings = {"primal_tol": PRIMAL_TOL, "eps_prox": 0.0, "iter_limit": limit}
            flag, _ = model.setup(self.hessian, g, a, bupper, blower, sense)
        else:
            model, kept_limit = kept
            if kept_limit != limit:
                model.settings = {"iter_limit": limit}
            flag = model.update(f=g, A=a if p else None, bupper=bupper, blower=blower,
                                sense=sense)
        if flag < 0:
            self._models.pop(p, None)
            return None
        self._models[p] = (model, limit)
        return model


def _sense(working_set: np.ndarray | None, k: int, p: int, lo: np.ndarray, hi: np.ndarray
           ) -> np.ndarray:
    """DAQP's sense flags (K + p,) (int32: bounds first, then the rows) of the warm start
    ``working_set`` (|W|,) of [A; I; −I]; bounds ``lo``, ``hi`` (K,)."""
    sense = np.zeros(k + p, dtype=np.int32)
    if working_set is None or not len(working_set):
        return sense
    ws = np.asarray(working_set, dtype=np.int64).reshape(-1)
    member = np.zeros(p + 2 * k, dtype=bool)
    member[ws[(ws >= 0) & (ws < p + 2 * k)]] = True
    sense[k:] = member[:p]
    up = member[p:p + k] & (hi < np.inf)
    down = member[p + k:] & (lo > -np.inf) & ~up  # l = u in both: the upper side
    sense[:k] = up + (_ACTIVE | _LOWER) * down
    return sense


def _result(x: np.ndarray, lam: np.ndarray, k: int, p: int, iterations: int, status: str
            ) -> ActiveSetQPResult:
    """The :class:`ActiveSetQPResult` of DAQP's x (K,) and λ (K + p,) (bounds first)."""
    if status != "optimal":  # DAQP's λ is not a dual solution then
        return ActiveSetQPResult(x, np.zeros(p), np.zeros(k), np.zeros(0, dtype=np.int64),
                                 iterations, status)
    active = lam.nonzero()[0]
    bound = active[active < k]
    working_set = np.concatenate([active[active >= k] - k,
                                  p + bound + k * (lam[bound] < 0)]).astype(np.int64)
    nu, row_lam = lam[:k].copy(), np.maximum(lam[k:], 0.0)
    return ActiveSetQPResult(x, row_lam, nu, working_set, iterations, status)


def condensed_qp(hessian: np.ndarray, backend: str) -> ActiveSetQP | DaqpQP:
    """The QP object of H for ``smpc.qp_backend`` ``backend``.

    Args:
        hessian: H (K, K), symmetric positive definite.
        backend: one of :data:`QP_BACKENDS`: ``daqp`` (:class:`DaqpQP`) or ``active_set``
            (the own :class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQP`).

    Returns:
        The QP object (same ``solve`` and result type either way).
    """
    if backend == "daqp":
        return DaqpQP(hessian)
    if backend == "active_set":
        return ActiveSetQP(hessian)
    raise ValueError(f"smpc.qp_backend must be one of {QP_BACKENDS}, got {backend!r}")


#: the QP object of either backend (the same ``solve`` and result)
CondensedQP = ActiveSetQP | DaqpQP
