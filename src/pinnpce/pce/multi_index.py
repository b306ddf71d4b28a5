"""Multi-index sets of the truncated expansion.

The total-degree set A_{M,P} = {α ∈ N_0^M : |α| <= P} has
N_P = C(M+P, P) elements (eq. number_of_terms). The hyperbolic set keeps the
α with (Σ_i α_i^q)^{1/q} <= P, 0 < q <= 1 (q = 1 is the total-degree set).
Both are returned in graded order: by total degree, then lexicographically
with the first variable's exponent largest first, so α = 0 comes first and
the mean is coefficient 0.
"""

from __future__ import annotations

from math import comb

import numpy as np

from .errors import PCEError
from .limits import check_bytes, check_points
from .validation import require_int

__all__ = ["check_q", "hyperbolic_indices", "total_degree_indices"]


def _compositions(total: int, parts: int) -> list[tuple[int, ...]]:
    """All α ∈ N_0^parts with |α| = total, first entry descending."""
    if parts == 1:
        return [(total,)]
    out: list[tuple[int, ...]] = []
    for first in range(total, -1, -1):
        out.extend((first, *rest) for rest in _compositions(total - first, parts - 1))
    return out


def _check(dimension: object, order: object) -> tuple[int, int]:
    dimension = require_int(dimension, "dimension", 1, "number of stochastic variables M")
    order = require_int(order, "order", 0, "polynomial order P")
    terms = comb(dimension + order, order)
    what = f"the total-degree set of M={dimension}, P={order} (C(M+P, P) terms)"
    check_points(terms, "order", what)
    check_bytes(terms * dimension, "order", what)
    return dimension, order


def check_q(q: object) -> float:
    """``q`` as a float if 0 < q <= 1 (a real number, not a bool); else :class:`PCEError`."""
    if (isinstance(q, bool) or not isinstance(q, int | float | np.integer | np.floating)
            or not 0.0 < float(q) <= 1.0):
        raise PCEError(f"q: hyperbolic truncation needs 0 < q <= 1; got {q!r}")
    return float(q)


def graded_indices(dimension: int, order: int) -> np.ndarray:
    """:func:`total_degree_indices` without the size budget (callers bound the size)."""
    rows = [alpha for degree in range(order + 1) for alpha in _compositions(degree, dimension)]
    return np.asarray(rows, dtype=np.int64).reshape(-1, dimension)


def total_degree_indices(dimension: int, order: int) -> np.ndarray:
    """The total-degree set A_{M,P} in graded order.

    Returns:
        ``(N_P, M)`` int64, N_P = C(M+P, P) (eq. number_of_terms).

    Raises:
        PCEError: M < 1, P < 0, or N_P above the size budget (:mod:`pinnpce.pce.limits`).
    """
    dimension, order = _check(dimension, order)
    return graded_indices(dimension, order)


def hyperbolic_indices(dimension: int, order: int, q: float) -> np.ndarray:
    """The hyperbolic (q-norm) set {α : (Σ α_i^q)^{1/q} <= P}, graded order.

    Args:
        q: 0 < q <= 1; q = 1 gives A_{M,P}.

    Returns:
        ``(n, M)`` int64, a subset of A_{M,P} containing all pure powers up to P.

    Raises:
        PCEError: bad M, P or q, or the total-degree set A_{M,P} it is cut from above
            the size budget (:mod:`pinnpce.pce.limits`).
    """
    dimension, order = _check(dimension, order)
    q = check_q(q)
    full = graded_indices(dimension, order)
    qnorm = np.sum(full.astype(np.float64) ** q, axis=1) ** (1.0 / q)
    return full[qnorm <= order * (1.0 + 1e-12)]
