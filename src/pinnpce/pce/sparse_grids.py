"""Smolyak sparse grids by the combination technique.

With univariate Gauss rules U^l of n(l) points at level l >= 1, the Smolyak
rule of level L in M dimensions is

    A(L, M) = Σ_{L <= |l| <= L+M-1} (-1)^{L+M-1-|l|} C(M-1, L+M-1-|l|) U^{l_1} ⊗ … ⊗ U^{l_M},

valid for nested and non-nested rules alike; nodes shared by several tensor
rules are merged and their weights summed (weights may be negative and sum
to 1). A(L, M) is exact on Σ_{|l| <= L+M-1} P_{m(l_1)} ⊗ … ⊗ P_{m(l_M)} with
m(l) = 2 n(l) - 1 (Novak & Ritter 1996). For linear growth n(l) = l this
contains every polynomial of total degree <= 2L - 1.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from math import comb

import numpy as np

from .errors import PCEError
from .families import OrthonormalFamily, resolve_families
from .multi_index import total_degree_indices
from .quadrature import QuadratureRule, gauss_rule_1d, tensor_rule
from .validation import require_int

__all__ = ["GROWTH_RULES", "smolyak_rule"]

#: Points n(l) of the univariate rule at level l >= 1.
GROWTH_RULES: dict[str, Callable[[int], int]] = {
    "linear": lambda level: level,
    "odd": lambda level: 2 * level - 1,
}

#: Nodes closer than this (after rounding to 12 decimals) are merged.
_MERGE_DECIMALS = 12


def _growth(growth: str | Callable[[int], int]) -> Callable[[int], int]:
    if callable(growth):
        return growth
    if growth not in GROWTH_RULES:
        raise PCEError(f"growth: unknown growth rule {growth!r}; known: {sorted(GROWTH_RULES)} "
                       f"or a callable level -> number of points")
    return GROWTH_RULES[growth]


def _total_degree_exactness(level: int, dimension: int, points: Callable[[int], int]) -> int:
    """Largest D such that every monomial of total degree <= D lies in the exact space."""
    budget = level + dimension - 1
    top = 2 * points(level) - 1

    def cost(degree: int) -> int:
        """Smallest level l with m(l) >= degree."""
        lev = 1
        while 2 * points(lev) - 1 < degree:
            lev += 1
        return lev

    costs = np.array([cost(b) for b in range(top + 2)])
    # worst[d] = max over β in N_0^k with |β| = d of Σ cost(β_i), built dimension by dimension
    worst = costs.copy()
    for _ in range(dimension - 1):
        worst = np.array(
            [max(costs[b] + worst[d - b] for b in range(d + 1)) for d in range(top + 2)]
        )
    failing = np.flatnonzero(worst > budget)
    return int(failing[0] - 1) if failing.size else top


def smolyak_rule(
    families: str | Sequence[str | OrthonormalFamily],
    level: int,
    growth: str | Callable[[int], int] = "linear",
) -> QuadratureRule:
    """Smolyak sparse Gauss rule of ``level`` L >= 1 for M = len(families) dimensions.

    Args:
        families: one family name per dimension (M >= 1; it pays off for M >= 2).
        level: Smolyak level L; level 1 is the one-point rule.
        growth: ``"linear"`` (n(l) = l, total degree 2L - 1 exact), ``"odd"``
            (n(l) = 2l - 1) or a callable level -> points.

    Returns:
        :class:`QuadratureRule` with merged ``nodes (N, M)``, ``weights (N,)``
        summing to 1, ``total_degree`` the guaranteed total-degree exactness
        and ``degree_per_dimension`` = m(L) = 2 n(L) - 1 in every dimension.
    """
    fams = resolve_families(families)
    level = require_int(level, "level", 1, "Smolyak level")
    points = _growth(growth)
    dimension = len(fams)
    budget = level + dimension - 1
    cache: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}

    def univariate(fam: OrthonormalFamily, lev: int) -> tuple[np.ndarray, np.ndarray]:
        key = (fam.name, lev)
        if key not in cache:
            cache[key] = gauss_rule_1d(fam, points(lev))
        return cache[key]

    all_nodes: list[np.ndarray] = []
    all_weights: list[np.ndarray] = []
    for offsets in total_degree_indices(dimension, level - 1):
        levels = offsets + 1
        gap = budget - int(levels.sum())
        if gap > dimension - 1:
            continue
        factor = (-1) ** gap * comb(dimension - 1, gap)
        nodes, weights = tensor_rule([univariate(f, int(k)) for f, k in zip(fams, levels,
                                                                             strict=True)])
        all_nodes.append(nodes)
        all_weights.append(factor * weights)
    nodes = np.concatenate(all_nodes)
    weights = np.concatenate(all_weights)
    keys = np.round(nodes, _MERGE_DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    unique = nodes[first]  # exact coordinates; the rounded keys only decide identity
    merged = np.bincount(inverse.ravel(), weights=weights, minlength=unique.shape[0])
    keep = np.abs(merged) > 1e-14 * np.abs(weights).sum()
    top = 2 * points(level) - 1
    growth_name = growth if isinstance(growth, str) else "custom"
    return QuadratureRule(
        nodes=unique[keep],
        weights=merged[keep],
        families=fams,
        degree_per_dimension=(top,) * dimension,
        total_degree=_total_degree_exactness(level, dimension, points),
        description=f"Smolyak rule (level L={level}, growth {growth_name})",
        level=level,
    )
