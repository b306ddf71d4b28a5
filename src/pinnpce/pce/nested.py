"""Nested univariate rules for Smolyak grids: Clenshaw–Curtis and Kronrod–Patterson.

A sequence of rules is *nested* when the nodes of each rule are among those of the
next, so a Smolyak grid built from it reuses nodes across levels. Each rule here is
interpolatory for the family's probability measure μ: on the nodes x_1..x_N the
weights ω_j = ∫ ℓ_j dμ (ℓ_j the Lagrange polynomials) solve Σ_j ω_j ψ_k(x_j) = δ_k0,
k < N, in the orthonormal basis ψ_k of μ. Such a rule is exact to degree N - 1,
and to N when N is odd and both the nodes and μ are symmetric.

* Clenshaw–Curtis (``"clenshaw_curtis"``, families on [-1, 1]): x_j = cos(π j/(N-1)),
  j = 0..N-1, N ∈ {1, 3, 5, 9, 17, 33, ...} (N = 1: x = 0). Exact to degree N for
  symmetric measures (Legendre), N - 1 otherwise.
* Kronrod–Patterson (``"patterson"``): starting from the one-point Gauss rule, each
  rule adds p nodes, the roots of the degree-p polynomial q orthogonal to every
  polynomial of degree < p under π_n(x) dμ (π_n the node polynomial of the previous
  n nodes; Patterson 1968). The N = n + p point rule is exact to degree n + 2p - 1
  (+1 for symmetric measures at odd N). For Legendre p = n + 1 gives the
  Gauss–Patterson rules N = 1, 3, 7, 15, 31, 63 (exact to 1, 5, 11, 23, 47, 95);
  for Hermite the additions 2, 6, 10, 16 of Genz & Keister (1996) give
  N = 1, 3, 9, 19, 35 (exact to 1, 5, 15, 29, 51): Hermite has no real Kronrod
  extension with p = n + 1 beyond N = 3. A family without a real extension (e.g.
  Laguerre) is refused with a message.

Both sequences have positive weights for Legendre/Hermite; nodes are symmetrised for
symmetric measures.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np

from .errors import PCEError
from .families import OrthonormalFamily, family_key, get_family
from .quadrature import gauss_rule_1d

__all__ = ["NESTED_RULES", "NestedSequence", "nested_sequence"]

#: Extensions p_k of the Kronrod–Patterson sequence per family: rule k+1 has n_k + p_k nodes.
#: Legendre: Patterson's p = n + 1 (1, 3, 7, 15, 31, 63); Hermite: Genz–Keister (1, 3, 9, 19, 35).
_PATTERSON_EXTENSIONS: dict[str, tuple[int, ...]] = {
    "legendre": (2, 4, 8, 16, 32),
    "hermite": (2, 6, 10, 16),
}
#: Largest Clenshaw–Curtis rule (2^10 + 1 nodes).
_CC_MAX_INDEX = 10
#: Extension nodes are refined only when the rule misses exactness by more than this.
_POLISH_ABOVE = 1e-14
#: A root of q counts as real when |Im| <= this times (1 + |Re|).
_REAL_TOLERANCE = 1e-10


@dataclass(frozen=True)
class NestedSequence:
    """A nested sequence of univariate rules of one family.

    Attributes:
        name: ``"clenshaw_curtis"`` or ``"patterson"``.
        family: the family whose measure the rules integrate.
        sizes: N_1 < N_2 < ... nodes of the available rules.
        degrees: exactness degree of each rule.
        rule: ``index (0-based) -> (nodes (N,), weights (N,))``.
    """

    name: str
    family: OrthonormalFamily
    sizes: tuple[int, ...]
    degrees: tuple[int, ...]
    rule: Callable[[int], tuple[np.ndarray, np.ndarray]]


def _symmetric(family: OrthonormalFamily, n: int) -> bool:
    a, _ = family.recurrence_coefficients(max(n, 1))
    lower, upper = family.support
    return bool(np.all(a == 0.0) and lower == -upper)


def _interpolatory_weights(family: OrthonormalFamily, nodes: np.ndarray) -> np.ndarray:
    """ω solving Σ_j ω_j ψ_k(x_j) = E[ψ_k] = δ_k0 for k < N: exact for degree N - 1.

    The orthonormal basis keeps this Vandermonde system well conditioned (the
    Lagrange form loses 8 digits on the 35-node Hermite rule)."""
    vandermonde = family.evaluate(nodes, nodes.size - 1)       # (N, N)
    unit = np.zeros(nodes.size)
    unit[0] = 1.0
    return np.linalg.solve(vandermonde.T, unit)


def _weights(family: OrthonormalFamily, nodes: np.ndarray, symmetric: bool) -> np.ndarray:
    """Interpolatory weights; mirrored pairs get equal weights for symmetric measures
    (so odd moments vanish to round-off, not to round-off times max |x|^k)."""
    weights = _interpolatory_weights(family, nodes)
    return 0.5 * (weights + weights[::-1]) if symmetric else weights


def _degree(n: int, base: int, symmetric: bool) -> int:
    """Exactness ``base`` of an interpolatory-plus rule, +1 at odd n for symmetric ones."""
    return base + 1 if symmetric and n % 2 == 1 and base % 2 == 0 else base


def _cc_nodes(n: int) -> np.ndarray:
    if n == 1:
        return np.zeros(1)
    nodes = -np.cos(np.pi * np.arange(n) / (n - 1))
    return 0.5 * (nodes - nodes[::-1])                        # exact symmetry, x = 0 at the centre


def _clenshaw_curtis(family: OrthonormalFamily) -> NestedSequence:
    if tuple(family.support) != (-1.0, 1.0):
        raise PCEError(
            f"rule: Clenshaw–Curtis nodes need a family on [-1, 1] (legendre, jacobi); "
            f"{family.name!r} has support {list(family.support)}: use rule='patterson' or "
            f"'gauss'"
        )
    sizes = tuple([1] + [2**i + 1 for i in range(1, _CC_MAX_INDEX + 1)])
    symmetric = _symmetric(family, sizes[-1])
    degrees = tuple(_degree(n, n - 1, symmetric) for n in sizes)

    @cache
    def rule(index: int) -> tuple[np.ndarray, np.ndarray]:
        nodes = _cc_nodes(sizes[index])
        return nodes, _weights(family, nodes, symmetric)

    return NestedSequence("clenshaw_curtis", family, sizes, degrees, rule)


def _extension(family: OrthonormalFamily, nodes: np.ndarray, p: int) -> np.ndarray:
    """The p roots of q ⊥ P_{p-1} under π_n dμ (module docstring), ascending.

    q = ψ_p + Σ_{k<p} c_k ψ_k in the orthonormal basis; E[q ψ_j π_n] = 0 (j < p) by a
    Gauss rule exact to degree 2p + n - 1; roots from the comrade matrix
    J_p - sqrt(b_p) e_{p-1} cᵀ, polished by Newton steps.

    Raises:
        PCEError: a root is complex, outside the support or repeats a node.
    """
    n = nodes.size
    gx, gw = gauss_rule_1d(family, (2 * p + n) // 2 + 2)
    psi = family.evaluate(gx, p)                              # (N_g, p + 1)
    node_poly = np.prod(gx[:, None] - nodes[None, :], axis=1)
    gram = psi[:, :p].T @ ((gw * node_poly)[:, None] * psi)   # (p, p + 1)
    c = np.linalg.solve(gram[:, :p], -gram[:, p])
    a, b = family.recurrence_coefficients(p + 1)
    comrade = np.diag(a[:p]) + np.diag(np.sqrt(b[1:p]), 1) + np.diag(np.sqrt(b[1:p]), -1)
    comrade[p - 1, :] -= np.sqrt(b[p]) * c
    roots = np.linalg.eigvals(comrade)
    lower, upper = family.support
    real = np.abs(roots.imag) <= _REAL_TOLERANCE * (1.0 + np.abs(roots.real))
    x = np.sort(roots.real)
    if real.all():
        coefficients = np.append(c, 1.0)
        for _ in range(3):                                    # Newton on q(x) = Σ c_k ψ_k(x)
            values = family.evaluate(x, p)
            q = values @ coefficients
            dq = _derivative(family, x, p) @ coefficients
            x = x - q / dq
        x = np.sort(x)
    combined = np.sort(np.concatenate([nodes, x]))
    if (not real.all() or np.any(x <= lower) or np.any(x >= upper)
            or np.any(np.diff(combined) <= 1e-10 * (1.0 + np.abs(combined[1:])))):
        raise PCEError(
            f"rule: the Kronrod–Patterson extension of the {n}-node rule of {family.name!r} by "
            f"{p} nodes has no {p} distinct real nodes inside the support; use rule='gauss'"
            f"{' or clenshaw_curtis' if tuple(family.support) == (-1.0, 1.0) else ''} or a "
            f"lower level"
        )
    return x


def _polish(family: OrthonormalFamily, previous: np.ndarray, added: np.ndarray, degree: int,
            symmetric: bool, steps: int = 4) -> np.ndarray:
    """All nodes, with the ``added`` ones refined by Gauss–Newton on the exactness conditions.

    The interpolatory rule on previous ∪ added is exact below N nodes by construction;
    the added nodes must also make E[ψ_k] = 0 hold for N <= k <= ``degree``. The roots
    of q come from a Gram system that loses digits for N >~ 30 (4e-12 at N = 35, Hermite;
    6e-12 at N = 63, Legendre); where the error exceeds 1e-14, a few Gauss–Newton steps
    (forward-difference Jacobian) on these residuals reduce it to 5e-14 / 7e-14. For
    symmetric measures only the positive half is varied.
    """
    n_total = previous.size + added.size

    def assemble(free: np.ndarray) -> np.ndarray:
        new = np.concatenate([-free, free]) if symmetric else free
        nodes = np.sort(np.concatenate([previous, new]))
        return 0.5 * (nodes - nodes[::-1]) if symmetric else nodes

    def moments(free: np.ndarray) -> np.ndarray:
        nodes = assemble(free)
        weights = _weights(family, nodes, symmetric)
        return weights @ family.evaluate(nodes, degree) - np.eye(degree + 1)[0]

    def residual(free: np.ndarray) -> np.ndarray:
        return moments(free)[n_total:]

    free = np.sort(added[added > 0]) if symmetric else np.sort(added)
    best, best_norm = free, float(np.abs(moments(free)).max())
    if best_norm <= _POLISH_ABOVE:                            # already at round-off
        return assemble(free)
    for _ in range(steps):
        r = residual(free)
        jacobian = np.empty((r.size, free.size))
        for i in range(free.size):
            step = 1e-7 * (1.0 + abs(free[i]))
            moved = free.copy()
            moved[i] += step
            jacobian[:, i] = (residual(moved) - r) / step
        free = free - np.linalg.lstsq(jacobian, r, rcond=None)[0]
        norm = float(np.abs(moments(free)).max())
        if norm < best_norm:
            best, best_norm = free, norm
    return assemble(best)


def _derivative(family: OrthonormalFamily, x: np.ndarray, degree: int) -> np.ndarray:
    """ψ'_0..ψ'_degree at x, ``(n, degree + 1)``, by differentiating the recurrence."""
    a, b = family.recurrence_coefficients(degree + 1)
    sqrt_b = np.sqrt(b)
    psi = family.evaluate(x, degree)
    out = np.zeros_like(psi)
    if degree >= 1:
        out[:, 1] = 1.0 / sqrt_b[1]
    for k in range(1, degree):
        out[:, k + 1] = (psi[:, k] + (x - a[k]) * out[:, k] - sqrt_b[k] * out[:, k - 1]
                         ) / sqrt_b[k + 1]
    return out


def _patterson(family: OrthonormalFamily) -> NestedSequence:
    key = family_key(family.name)
    extensions = _PATTERSON_EXTENSIONS.get(key)
    if extensions is None:
        extensions = tuple(2**i for i in range(1, 6))         # Patterson's p = n + 1
    sizes = [1]
    for p in extensions:
        sizes.append(sizes[-1] + p)
    symmetric = _symmetric(family, sizes[-1])
    degrees = [1]                                             # the one-point Gauss rule
    for n, p in zip(sizes[:-1], extensions, strict=True):
        degrees.append(_degree(n + p, n + 2 * p - 1, symmetric))

    @cache
    def nodes_of(index: int) -> np.ndarray:
        if index == 0:
            return gauss_rule_1d(family, 1)[0]
        previous = nodes_of(index - 1)
        added = _extension(family, previous, extensions[index - 1])
        return _polish(family, previous, added, degrees[index], symmetric)

    @cache
    def rule(index: int) -> tuple[np.ndarray, np.ndarray]:
        nodes = nodes_of(index)
        return nodes, _weights(family, nodes, symmetric)

    return NestedSequence("patterson", family, tuple(sizes), tuple(degrees), rule)


#: Nested sequences by name (``smolyak_rule(..., rule=name)``).
NESTED_RULES: dict[str, Callable[[OrthonormalFamily], NestedSequence]] = {
    "clenshaw_curtis": _clenshaw_curtis,
    "patterson": _patterson,
}


@cache
def _sequence(name: str, family: OrthonormalFamily) -> NestedSequence:
    return NESTED_RULES[name](family)


def nested_sequence(name: str, family: str | OrthonormalFamily) -> NestedSequence:
    """The nested sequence ``name`` of ``family`` (built once per family)."""
    if name not in NESTED_RULES:
        raise PCEError(f"rule: unknown nested rule {name!r}; known: {sorted(NESTED_RULES)}")
    return _sequence(name, get_family(family))
