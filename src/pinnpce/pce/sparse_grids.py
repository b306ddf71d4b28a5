"""Smolyak sparse grids by the combination technique, with Gauss or nested univariate rules.

With univariate rules U^l (level l >= 1) of exactness m(l), the Smolyak rule of level
L in M dimensions is

    A(L, M) = Σ_{L <= |l| <= L+M-1} (-1)^{L+M-1-|l|} C(M-1, L+M-1-|l|) U^{l_1} ⊗ … ⊗ U^{l_M},

valid for nested and non-nested rules alike; nodes shared by several tensor
rules are merged and their weights summed (weights may be negative and sum
to 1). A(L, M) is exact on Σ_{|l| <= L+M-1} P_{m(l_1)} ⊗ … ⊗ P_{m(l_M)}
(Novak & Ritter 1996): ξ^β is integrated exactly when some level vector with
|l| <= L+M-1 has m(l_i) >= β_i; in a dimension whose measure and rules are
symmetric, odd β_i need no level (every rule gives 0 = E[ξ_i^{β_i}]).
:func:`smolyak_rule` reports the largest total degree D so covered.

Univariate rules (``rule``): ``"gauss"`` (Gauss rules of n(l) points, m = 2n - 1, not
nested), ``"clenshaw_curtis"`` (nested, families on [-1, 1]) and ``"patterson"``
(nested Kronrod–Patterson: Gauss–Patterson for Legendre, Genz–Keister for Hermite);
see :mod:`pinnpce.pce.nested`. Growth rules map the level to a univariate rule:
``"slow"`` (default) takes the smallest rule exact to degree >= 2l - 1, so that the
level-L grid is exact to total degree >= 2L - 1 whatever the rule (for Gauss it is
n(l) = l); ``"linear"`` / ``"odd"`` / a callable ask for at least l / 2l - 1 / n(l)
points (nested rules round up to the next rule of the sequence); ``"sequence"`` takes
the l-th rule of the sequence (classic doubling: Clenshaw–Curtis 1, 3, 5, 9, 17, …).

Point counts against the tensor Gauss rule of the same total-degree exactness D
(⌈(D+1)/2⌉ points per dimension), growth "slow", the smallest level reaching D
(``tests/pce/test_sparse_grids.py`` checks every number):

    Legendre                                 Hermite
    M  D   tensor  gauss  clenshaw  patterson    tensor  gauss  patterson (Genz–Keister)
    2  3        4      5         5          5         4      5          5
    2  5        9     13        13          9         9     13          9
    2  7       16     29        29         17        16     29         21
    2  11      36     89        81         33        36     89         45
    3  3        8      7         6          7         8      7          6
    3  5       27     25        25         19        27     25         19
    3  7       64     69        69         39        64     69         45
    3  11     216    351       297        135       216    351        189
    4  5       81     41        41         33        81     41         25
    4  7      256    137       137         81       256    137         89

From M = 3 on the nested Patterson / Genz–Keister grids are smaller than the tensor
Gauss rule at every degree; the non-nested Gauss (and Clenshaw–Curtis, whose rules
gain only one degree per node) grids break even at M ≈ 3-4. In two dimensions the
tensor Gauss rule stays the smallest up to D = 9 (Gauss–Patterson ties at D = 5 and
wins from D = 11): covering total degree D by tensor blocks costs more there than the
(D+1)²/4 Gauss points. Nodes and weights agree with chaospy 4.3's sparse grids
(``rule="clenshaw_curtis"/"patterson"/"genz_keister_24"``, growth "sequence") to 1e-15.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from math import comb

import numpy as np

from .errors import PCEError
from .families import OrthonormalFamily, resolve_families
from .limits import check_bytes, check_points
from .multi_index import graded_indices
from .nested import NESTED_RULES, NestedSequence, nested_sequence
from .quadrature import QuadratureRule, gauss_rule_1d, tensor_rule
from .validation import require_int

__all__ = ["GROWTH_RULES", "RULES", "smolyak_rule"]

#: Points n(l) asked of the univariate rule at level l >= 1 (nested rules round up).
GROWTH_RULES: dict[str, Callable[[int], int]] = {
    "linear": lambda level: level,
    "odd": lambda level: 2 * level - 1,
}
#: Growth rules defined by exactness or by position in the sequence, not by points.
_EXACTNESS_GROWTH = ("slow", "sequence")
#: Univariate rules of :func:`smolyak_rule`.
RULES = ("gauss", *NESTED_RULES)

#: Nodes closer than this (after rounding to 12 decimals) are merged.
_MERGE_DECIMALS = 12
#: A merged weight below this fraction of the |weights| summed into it has cancelled.
_CANCELLED = 1e-14


@dataclass(frozen=True)
class _Univariate:
    """Level -> (nodes, weights) and exactness m(level) of one dimension."""

    family: OrthonormalFamily
    rule: str
    growth: str | Callable[[int], int]
    sequence: NestedSequence | None

    @property
    def symmetric(self) -> bool:
        a, _ = self.family.recurrence_coefficients(8)
        lower, upper = self.family.support
        return bool(np.all(a == 0.0) and lower == -upper)

    def size(self, level: int) -> int:
        """Nodes of the univariate rule at ``level`` (without building it)."""
        index = self.index(level)
        return index if self.sequence is None else self.sequence.sizes[index]

    def index(self, level: int) -> int:
        """Gauss: the number of points; nested: the 0-based rule of the sequence."""
        growth = self.growth
        if self.sequence is None:
            if growth in _EXACTNESS_GROWTH:
                return level                                  # 2n - 1 >= 2l - 1, and the l-th
            return _points(growth, level)
        sizes, degrees = self.sequence.sizes, self.sequence.degrees
        if growth == "slow":
            wanted, have = 2 * level - 1, degrees
        elif growth == "sequence":
            wanted, have = level, tuple(range(1, len(sizes) + 1))
        else:
            wanted, have = _points(growth, level), sizes
        for i, value in enumerate(have):
            if value >= wanted:
                return i
        raise PCEError(
            f"level: the {self.rule} sequence of {self.family.name!r} ends at {sizes[-1]} nodes "
            f"(exact to degree {degrees[-1]}); level {level} with growth {_name(growth)!r} "
            f"needs more: lower the level or use rule='gauss'"
        )

    def degree(self, level: int) -> int:
        if self.sequence is None:
            return 2 * self.index(level) - 1
        return self.sequence.degrees[self.index(level)]

    def rule_at(self, level: int) -> tuple[np.ndarray, np.ndarray]:
        if self.sequence is None:
            return gauss_rule_1d(self.family, self.index(level))
        return self.sequence.rule(self.index(level))


def _points(growth: str | Callable[[int], int], level: int) -> int:
    points = growth(level) if callable(growth) else GROWTH_RULES[growth](level)
    return require_int(points, "growth", 1, f"number of points at level {level}")


def _name(growth: str | Callable[[int], int]) -> str:
    return growth if isinstance(growth, str) else "custom"


def _check_growth(growth: object) -> str | Callable[[int], int]:
    if callable(growth):
        return growth
    if not isinstance(growth, str) or (growth not in GROWTH_RULES
                                       and growth not in _EXACTNESS_GROWTH):
        raise PCEError(f"growth: unknown growth rule {growth!r}; known: "
                       f"{sorted([*GROWTH_RULES, *_EXACTNESS_GROWTH])} or a callable "
                       f"level -> number of points")
    return growth  # type: ignore[return-value]


def _check_rules(rule: object, dimension: int) -> tuple[str, ...]:
    if isinstance(rule, str):
        names: tuple[object, ...] = (rule,) * dimension
    elif isinstance(rule, Sequence):
        names = tuple(rule)
    else:
        names = ()
    if len(names) != dimension or any(not isinstance(name, str) or name not in RULES
                                      for name in names):
        raise PCEError(f"rule: expected one of {list(RULES)} (or one per dimension, "
                       f"{dimension} in all); got {rule!r}")
    return names  # type: ignore[return-value]


def _points_before_merging(dims: Sequence[_Univariate], level: int) -> int:
    """Σ over the combination's level vectors (L <= |l| <= L+M-1) of Π_i n_i(l_i), exactly.

    A convolution over the level sum, O(M L²) integer operations, so the size of
    ``A(L, M)`` is known before any block is built.
    """
    by_sum = {0: 1}
    for dim in dims:
        sizes = [dim.size(lev) for lev in range(1, level + 1)]
        grown: dict[int, int] = {}
        for total, count in by_sum.items():
            for lev, size in enumerate(sizes, start=1):
                if total + lev <= level + len(dims) - 1:
                    grown[total + lev] = grown.get(total + lev, 0) + count * size
        by_sum = grown
    return sum(count for total, count in by_sum.items() if total >= level)


def _cost_table(dim: _Univariate, level: int, top: int) -> np.ndarray:
    """cost[d] = smallest l with m(l) >= d for d = 0..top+1 (> level where none is <= level).

    Odd d cost 1 in a symmetric dimension (every symmetric rule integrates odd powers)."""
    degrees = [dim.degree(lev) for lev in range(1, level + 1)]
    cost = np.full(top + 2, level + 1, dtype=np.int64)
    for d in range(top + 2):
        if dim.symmetric and d % 2 == 1:
            cost[d] = 1
            continue
        for lev, m in enumerate(degrees, start=1):
            if m >= d:
                cost[d] = lev
                break
    return cost


def _exactness(dims: Sequence[_Univariate], level: int) -> tuple[int, tuple[int, ...]]:
    """(total degree D, per-dimension degrees d_i) covered by A(level, M) (module docstring)."""
    budget = level + len(dims) - 1
    top = max(dim.degree(level) for dim in dims) + 1
    costs = [_cost_table(dim, level, top) for dim in dims]
    per_dimension = tuple(
        int(np.flatnonzero(cost > level)[0] - 1) if np.any(cost > level) else top + 1
        for cost in costs
    )
    # worst[d] = max over β with |β| = d of Σ_i cost_i(β_i), built dimension by dimension
    worst = costs[0].copy()
    for cost in costs[1:]:
        worst = np.array([max(cost[b] + worst[d - b] for b in range(d + 1))
                          for d in range(top + 2)])
    failing = np.flatnonzero(worst > budget)
    total = int(failing[0] - 1) if failing.size else top + 1
    return total, per_dimension


def _univariate_dimensions(fams: Sequence[OrthonormalFamily], names: Sequence[str],
                           growth: str | Callable[[int], int], level: int
                           ) -> list[_Univariate]:
    """The M univariate rule sequences of a Smolyak rule of ``level``, after checking that
    the largest rule exists and the points before merging fit the size budget."""
    dims = [_Univariate(f, name, growth, None if name == "gauss" else nested_sequence(name, f))
            for f, name in zip(fams, names, strict=True)]
    for dim in dims:
        dim.index(level)  # the largest univariate rule exists (else the error names level L)
    dimension = len(fams)
    points = _points_before_merging(dims, level)
    what = f"the Smolyak rule of level L={level} in M={dimension} dimensions (before merging)"
    check_points(points, "level", what)
    check_bytes(points * dimension, "level", what)
    return dims


def _combination_terms(dims: Sequence[_Univariate], level: int
                       ) -> tuple[np.ndarray, np.ndarray]:
    """All tensor terms of the Smolyak combination formula, concatenated before merging:
    nodes ``(P, M)`` and signed weights ``(P,)`` (factor (−1)^gap C(M − 1, gap) applied)."""
    dimension = len(dims)
    budget = level + dimension - 1
    all_nodes: list[np.ndarray] = []
    all_weights: list[np.ndarray] = []
    for offsets in graded_indices(dimension, level - 1):
        levels = offsets + 1
        gap = budget - int(levels.sum())
        if gap > dimension - 1:
            continue
        factor = (-1) ** gap * comb(dimension - 1, gap)
        nodes, weights = tensor_rule([dim.rule_at(int(k)) for dim, k in zip(dims, levels,
                                                                             strict=True)])
        all_nodes.append(nodes)
        all_weights.append(factor * weights)
    return np.concatenate(all_nodes), np.concatenate(all_weights)


def _merged_nodes(nodes: np.ndarray, weights: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge coincident ``nodes`` (P, M) summing their ``weights`` (P,): the unique nodes
    ``(U, M)``, merged weights ``(U,)`` and the mask ``(U,)`` of weights that did not cancel."""
    keys = np.round(nodes, _MERGE_DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    unique = nodes[first]  # exact coordinates; the rounded keys only decide identity
    merged = np.bincount(inverse.ravel(), weights=weights, minlength=unique.shape[0])
    # drop nodes whose weights cancel to round-off, not nodes with small weights
    # (Hermite tail nodes carry 1e-18 and matter for high-degree exactness)
    magnitude = np.bincount(inverse.ravel(), weights=np.abs(weights), minlength=unique.shape[0])
    keep = np.abs(merged) > _CANCELLED * magnitude
    return unique, merged, keep


def smolyak_rule(
    families: str | Sequence[str | OrthonormalFamily],
    level: int,
    growth: str | Callable[[int], int] = "slow",
    rule: str | Sequence[str] = "gauss",
) -> QuadratureRule:
    """Smolyak sparse rule of ``level`` L >= 1 for M = len(families) dimensions.

    Args:
        families: one family name per dimension (M >= 1).
        level: Smolyak level L >= 1; level 1 is the tensor product of the smallest
            rules (the one-point rule for Gauss and Patterson).
        growth: ``"slow"`` (default: the smallest univariate rule exact to degree
            2l - 1; for Gauss n(l) = l, total degree 2L - 1 exact), ``"linear"``
            (>= l points), ``"odd"`` (>= 2l - 1 points), ``"sequence"`` (the l-th
            rule of a nested sequence) or a callable level -> points.
        rule: ``"gauss"`` (non-nested; smaller than the tensor Gauss rule of the same
            exactness from M ≈ 3-4), ``"clenshaw_curtis"`` (nested; [-1, 1] families)
            or ``"patterson"`` (nested; Gauss–Patterson for Legendre, Genz–Keister for
            Hermite; smaller than the tensor Gauss rule from M = 3, at M = 2 only
            from degree 11 on: the table in the module docstring), or one per dimension.

    Returns:
        :class:`QuadratureRule` with merged ``nodes (N, M)``, ``weights (N,)``
        summing to 1, ``total_degree`` the guaranteed total-degree exactness and
        ``degree_per_dimension`` the exactness in each variable alone.

    Raises:
        PCEError: bad level/growth/rule, a rule that does not apply to a family,
            a level beyond the end of a nested sequence, or more points (counted
            before merging) than the size budget (:mod:`pinnpce.pce.limits`),
            refused before any node is computed.
    """
    fams = resolve_families(families)
    level = require_int(level, "level", 1, "Smolyak level")
    growth = _check_growth(growth)
    names = _check_rules(rule, len(fams))
    dims = _univariate_dimensions(fams, names, growth, level)
    unique, merged, keep = _merged_nodes(*_combination_terms(dims, level))
    total, per_dimension = _exactness(dims, level)
    rule_name = names[0] if len(set(names)) == 1 else "/".join(names)
    return QuadratureRule(
        nodes=unique[keep],
        weights=merged[keep],
        families=fams,
        degree_per_dimension=per_dimension,
        total_degree=total,
        description=f"Smolyak {rule_name} rule (level L={level}, growth {_name(growth)})",
        level=level,
    )
