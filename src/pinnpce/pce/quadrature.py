"""Gauss quadrature rules (Golub–Welsch) and their tensor products.

The rules integrate against the probability measure of the standard variable,
so the weights sum to 1: E[f(ξ)] ≈ Σ_j ω_j f(ξ_j) (the weights ω_j of
eq. projection). An N-point Gauss rule is exact for polynomials of degree
2N - 1; a tensor rule with n_i points in dimension i is exact for every
polynomial whose degree in dimension i is at most 2 n_i - 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh_tridiagonal

from .errors import PCEError
from .families import OrthonormalFamily, resolve_families
from .limits import check_bytes, check_points
from .validation import as_float64, require_finite, require_int

__all__ = ["SYMMETRY_TOLERANCE", "QuadratureRule", "gauss_rule", "gauss_rule_1d", "tensor_rule"]

#: :func:`gauss_rule_1d` treats a measure as symmetric about 0 (and mirrors its nodes)
#: when every recurrence term |a_k| <= SYMMETRY_TOLERANCE · s, s = max_k max(|a_k|, √b_k)
#: the scale of the measure: a relative test, so a narrow skewed measure (all |a_k| tiny
#: in absolute terms) is not mistaken for a symmetric one. Round-off in the a_k of a
#: symmetric measure (discretized Stieltjes on a mirrored grid) is ~1e-16 · s.
SYMMETRY_TOLERANCE = 1e-12


@dataclass(frozen=True)
class QuadratureRule:
    """Nodes and weights of a cubature rule for a product probability measure.

    Attributes:
        nodes: ``(N, M)`` standard variables ξ_j.
        weights: ``(N,)`` weights ω_j, summing to 1 (Smolyak weights may be negative).
        families: the M univariate families, one per dimension.
        degree_per_dimension: ``(M,)`` d_i: together with ``total_degree``, the
            rule is exact for every polynomial of degree <= d_i in ξ_i and total
            degree <= ``total_degree``.
        total_degree: see ``degree_per_dimension``.
        description: how the rule was built, e.g. ``"tensor Gauss n=(5,)"``.
        points_per_dimension: ``(M,)`` Gauss points per dimension for tensor
            rules, ``None`` for sparse rules.
        level: Smolyak level for sparse rules, ``None`` for tensor rules.
    """

    nodes: np.ndarray
    weights: np.ndarray
    families: tuple[OrthonormalFamily, ...]
    degree_per_dimension: tuple[int, ...]
    total_degree: int
    description: str
    points_per_dimension: tuple[int, ...] | None = None
    level: int | None = None

    def __post_init__(self) -> None:
        families = resolve_families(self.families)
        nodes = as_float64(self.nodes, "nodes", f"(N, M={len(families)})")
        weights = as_float64(self.weights, "weights", "(N,)")
        if (nodes.ndim != 2 or nodes.shape[1] != len(families) or nodes.shape[0] < 1
                or weights.shape != (nodes.shape[0],)):
            raise PCEError(f"nodes, weights: expected nodes (N >= 1, M={len(families)}) and "
                           f"weights (N,); got shapes {nodes.shape}, {weights.shape}")
        require_finite(nodes, "nodes", "pass finite nodes")
        require_finite(weights, "weights", "pass finite weights")
        degrees = tuple(require_int(d, "degree_per_dimension", -1, "exactness degree")
                        for d in _as_sequence(self.degree_per_dimension, "degree_per_dimension"))
        if len(degrees) != len(families):
            raise PCEError(f"degree_per_dimension: expected {len(families)} degrees, one per "
                           f"dimension; got {len(degrees)}")
        object.__setattr__(self, "families", families)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "degree_per_dimension", degrees)
        object.__setattr__(self, "total_degree",
                           require_int(self.total_degree, "total_degree", -1, "exactness degree"))

    @property
    def n_nodes(self) -> int:
        """Number of nodes N."""
        return int(self.nodes.shape[0])

    @property
    def dimension(self) -> int:
        """Number of stochastic dimensions M."""
        return int(self.nodes.shape[1])

    @property
    def family_names(self) -> tuple[str, ...]:
        """The family names, one per dimension."""
        return tuple(f.name for f in self.families)

    def __len__(self) -> int:
        return self.n_nodes

    def integrate(self, values: np.ndarray) -> np.ndarray:
        """E[f] ≈ Σ_j ω_j f(ξ_j); ``values: (N, *field)`` -> ``(*field,)``.

        Raises:
            PCEError: ``values`` not a real array with the rule's N nodes on its
                leading axis, or holding NaN/inf (count and first index named).
        """
        v = as_float64(values, "values", f"(N={self.n_nodes}, *field)")
        if v.ndim == 0 or v.shape[0] != self.n_nodes:
            raise PCEError(
                f"values: leading axis must have the rule's {self.n_nodes} nodes; "
                f"got shape {v.shape}"
            )
        require_finite(v, "values", "fix the evaluations at those nodes before integrating")
        return np.tensordot(self.weights, v, axes=(0, 0))

    def is_exact_for(self, multi_index: Sequence[int]) -> bool:
        """Whether the monomial ξ^β, ``multi_index (M,)`` = β, is integrated exactly.

        Raises:
            PCEError: ``multi_index`` is not M non-negative integers.
        """
        raw = as_float64(multi_index, "multi_index", f"(M={self.dimension},)")
        if (raw.shape != (self.dimension,) or not np.all(np.isfinite(raw))
                or np.any(raw < 0) or np.any(raw != np.round(raw))):
            raise PCEError(
                f"multi_index: expected M={self.dimension} non-negative integer exponents, one "
                f"per dimension; got {np.asarray(multi_index, dtype=object).tolist()!r}"
            )
        beta = raw.astype(np.int64)
        return bool(
            np.all(beta <= np.asarray(self.degree_per_dimension))
            and beta.sum() <= self.total_degree
        )


def gauss_rule_1d(family: str | OrthonormalFamily, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The n-point Gauss rule of one family by Golub–Welsch.

    The nodes are the eigenvalues of the Jacobi matrix (diagonal a_0..a_{n-1},
    off-diagonal sqrt(b_1)..sqrt(b_{n-1})); the weights are the Christoffel
    numbers ω_j = 1 / Σ_{k<n} ψ_k(ξ_j)², which equal the squared first
    eigenvector components but keep full relative accuracy for small weights.

    A measure symmetric about 0 (every |a_k| <= ``SYMMETRY_TOLERANCE`` times its scale)
    gets exactly mirrored nodes. Accuracy: the nodes carry an absolute error of about
    ε·max|a_k| (ε = 2.2e-16), so a measure whose width √b_1 is tiny against its distance
    from 0 (a Jacobi family with a huge exponent, a narrow posterior far from 0) has
    ψ_k(ξ_j) and the orthonormality Σ_j ω_j ψ_k ψ_l = δ_kl accurate to
    ~ε·max|a_k|/√b_1, not to ε.

    Returns:
        ``nodes (n,)`` ascending and ``weights (n,)`` summing to 1.

    Raises:
        PCEError: unknown family, ``n`` not an int >= 1, or the ``(n, n)`` table of the
            weights above the size budget (:mod:`pinnpce.pce.limits`).
    """
    if isinstance(family, str | OrthonormalFamily):
        fam = resolve_families(family)[0]
    else:
        raise PCEError(f"family: expected one family name or OrthonormalFamily, e.g. "
                       f"'legendre'; got {type(family).__name__}")
    n = _check_count(n, "n")
    check_points(n, "n", f"the {n}-point Gauss rule")
    check_bytes(n * n, "n", f"the ({n}, {n}) table of the {n}-point Gauss rule's weights")
    a, b = fam.recurrence_coefficients(n)
    if n == 1:
        nodes = a[:1].copy()
    else:
        nodes = eigh_tridiagonal(a, np.sqrt(b[1:]), eigvals_only=True)
    nodes = np.sort(nodes)
    if n > 1 and _symmetric_about_zero(a, b):
        nodes = 0.5 * (nodes - nodes[::-1])  # exact symmetry for symmetric measures
    psi = fam.evaluate(nodes, n - 1)
    weights = 1.0 / np.einsum("jk,jk->j", psi, psi)
    return nodes, weights / weights.sum()


def _as_sequence(value: object, argument: str) -> Sequence[object]:
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise PCEError(f"{argument}: expected a sequence of ints, one per dimension; got "
                       f"{type(value).__name__}")
    return value  # type: ignore[return-value]


def _symmetric_about_zero(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether ``a (n,)`` vanish relative to the scale max(|a_k|, √b_k) of ``b (n,)``, n >= 2."""
    scale = max(float(np.max(np.abs(a))), float(np.sqrt(np.max(b[1:]))))
    return bool(np.max(np.abs(a)) <= SYMMETRY_TOLERANCE * scale)


def _check_count(n: object, argument: str) -> int:
    return require_int(n, argument, 1, "number of Gauss nodes")


def tensor_rule(
    rules: Sequence[tuple[np.ndarray, np.ndarray]],
) -> tuple[np.ndarray, np.ndarray]:
    """Tensor product of univariate rules.

    Args:
        rules: M pairs ``(nodes (n_i,), weights (n_i,))``.

    Returns:
        ``nodes (Π n_i, M)`` (first dimension slowest, C order) and
        ``weights (Π n_i,)`` = products of the univariate weights.

    Raises:
        PCEError: not a non-empty sequence of such pairs, non-finite entries, or
            Π n_i above the size budget (:mod:`pinnpce.pce.limits`).
    """
    rules = _check_pairs(rules)
    _check_tensor_size([r[0].size for r in rules], "rules")
    grids = np.meshgrid(*[r[0] for r in rules], indexing="ij")
    nodes = np.stack([g.ravel() for g in grids], axis=1)
    weights = np.ones(1)
    for _, w in rules:
        weights = np.multiply.outer(weights, w).ravel()
    return nodes, weights


def _check_pairs(rules: object) -> list[tuple[np.ndarray, np.ndarray]]:
    if isinstance(rules, str | bytes) or not isinstance(rules, Sequence) or not rules:
        raise PCEError(f"rules: expected a non-empty sequence of (nodes (n_i,), weights (n_i,)) "
                       f"pairs, one per dimension; got {type(rules).__name__}")
    pairs = []
    for dim, pair in enumerate(rules):
        if isinstance(pair, str | bytes) or not isinstance(pair, Sequence) or len(pair) != 2:
            raise PCEError(f"rules: entry {dim} must be a pair (nodes (n_i,), weights (n_i,)); "
                           f"got {type(pair).__name__}")
        nodes = as_float64(pair[0], f"rules[{dim}] nodes", "(n_i,)")
        weights = as_float64(pair[1], f"rules[{dim}] weights", "(n_i,)")
        if nodes.ndim != 1 or nodes.shape != weights.shape or nodes.size < 1:
            raise PCEError(f"rules: entry {dim} needs nodes (n_i,) and weights (n_i,) of one "
                           f"length n_i >= 1; got shapes {nodes.shape}, {weights.shape}")
        require_finite(nodes, f"rules[{dim}] nodes", "pass finite nodes")
        require_finite(weights, f"rules[{dim}] weights", "pass finite weights")
        pairs.append((nodes, weights))
    return pairs


def _check_tensor_size(counts: Sequence[int], argument: str) -> None:
    """Refuse a tensor product of ``counts`` points before it is allocated."""
    total = 1
    for k in counts:
        total *= int(k)
    what = f"the tensor rule of {len(counts)} dimensions ({' x '.join(map(str, counts))})"
    check_points(total, argument, what)
    check_bytes(total * len(counts), argument, f"the (N, M) nodes of {what}")


def gauss_rule(
    families: str | Sequence[str | OrthonormalFamily], n: int | Sequence[int]
) -> QuadratureRule:
    """Tensor Gauss rule for M = len(families) independent standard variables.

    Args:
        families: one family name per dimension, e.g. ``["legendre"]``.
        n: Gauss points per dimension (one int for all, or one per dimension).

    Returns:
        A :class:`QuadratureRule` with ``nodes (Π n_i, M)``, ``weights`` summing
        to 1, exact to degree 2 n_i - 1 in dimension i.

    Raises:
        PCEError: unknown families, bad ``n``, or Π n_i above the size budget
            (:mod:`pinnpce.pce.limits`), refused before any node is computed.
    """
    fams = resolve_families(families)
    counts = _per_dimension(n, len(fams))
    _check_tensor_size(counts, "n")
    nodes, weights = tensor_rule([gauss_rule_1d(f, k) for f, k in zip(fams, counts, strict=True)])
    degrees = tuple(2 * k - 1 for k in counts)
    return QuadratureRule(
        nodes=nodes,
        weights=weights,
        families=fams,
        degree_per_dimension=degrees,
        total_degree=int(sum(degrees)),
        description=f"tensor Gauss n={counts}",
        points_per_dimension=counts,
    )


def _per_dimension(n: int | Sequence[int], dimension: int) -> tuple[int, ...]:
    if isinstance(n, int | np.integer) and not isinstance(n, bool):
        return (_check_count(n, "n"),) * dimension
    if isinstance(n, str | bytes) or not isinstance(n, Sequence | np.ndarray):
        raise PCEError(
            f"n: the number of Gauss nodes must be an int >= 1 or a sequence of ints, one per "
            f"dimension (e.g. n=5 or n=[5, 3]); got {n!r}"
        )
    try:
        counts = tuple(_check_count(k, "n") for k in n)  # type: ignore[union-attr]
    except TypeError:
        raise PCEError(f"n: expected an int or one int per dimension; got {n!r}") from None
    if len(counts) != dimension:
        raise PCEError(
            f"n: got {len(counts)} node counts for {dimension} families; give one per dimension "
            f"or a single int"
        )
    return counts
