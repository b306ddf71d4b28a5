"""Orthonormal univariate polynomial families defined by three-term recurrences.

A family is the probability measure of a standard variable ξ together with the
recurrence coefficients of its monic orthogonal polynomials,

    π_{k+1}(ξ) = (ξ - a_k) π_k(ξ) - b_k π_{k-1}(ξ),   π_0 = 1,  π_{-1} = 0,

with b_0 = 1 (the measure has total mass one). The orthonormal polynomials
ψ_k = π_k / sqrt(b_1 ⋯ b_k) obey

    sqrt(b_{k+1}) ψ_{k+1}(ξ) = (ξ - a_k) ψ_k(ξ) - sqrt(b_k) ψ_{k-1}(ξ),

so E[ψ_j ψ_k] = δ_jk under the measure (the normalisation of eq. pce). A new
family is added with :func:`register_family` by giving its recurrence
coefficients, support and sampler; Gauss rules, bases and sampling then work
for it unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import PCEError

__all__ = [
    "FAMILIES",
    "OrthonormalFamily",
    "get_family",
    "register_family",
]

RecurrenceFn = Callable[[int], tuple[np.ndarray, np.ndarray]]
SamplerFn = Callable[[np.random.Generator, tuple[int, ...]], np.ndarray]

#: Relative slack allowed at a finite support end (rounding of mapped samples).
SUPPORT_TOLERANCE = 1e-12


@dataclass(frozen=True)
class OrthonormalFamily:
    """A probability measure for a standard variable and its orthonormal polynomials.

    Attributes:
        name: registry key, e.g. ``"legendre"``.
        distribution: the measure in words, e.g. ``"U[-1, 1]"``.
        recurrence: ``n -> (a (n,), b (n,))`` monic recurrence coefficients
            a_0..a_{n-1}, b_0..b_{n-1} with b_0 = 1.
        support: ``(lower, upper)``, possibly infinite.
        sampler: ``(rng, shape) -> ndarray`` draws of ξ from the measure.
    """

    name: str
    distribution: str
    recurrence: RecurrenceFn
    support: tuple[float, float]
    sampler: SamplerFn

    def recurrence_coefficients(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(a, b)``, each ``(n,)`` float64, the first n monic recurrence coefficients."""
        a, b = self.recurrence(int(n))
        return np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)

    def evaluate(self, xi: np.ndarray, degree: int) -> np.ndarray:
        """Orthonormal ψ_0..ψ_degree at ``xi``.

        Args:
            xi: ``(n,)`` points (any shape is accepted; the output appends an axis).
            degree: highest degree, >= 0.

        Returns:
            ``(*xi.shape, degree + 1)`` float64 values ψ_k(ξ).
        """
        x = np.asarray(xi, dtype=np.float64)
        a, b = self.recurrence_coefficients(degree + 1)
        sqrt_b = np.sqrt(b)
        out = np.empty((*x.shape, degree + 1), dtype=np.float64)
        out[..., 0] = 1.0
        if degree >= 1:
            out[..., 1] = (x - a[0]) / sqrt_b[1]
        for k in range(1, degree):
            out[..., k + 1] = ((x - a[k]) * out[..., k] - sqrt_b[k] * out[..., k - 1]) / sqrt_b[
                k + 1
            ]
        return out

    def check_support(self, xi: np.ndarray, argument: str = "xi", dimension: int = 0) -> None:
        """Raise :class:`PCEError` if any ``xi`` is non-finite or outside the support."""
        x = np.asarray(xi, dtype=np.float64)
        finite = np.isfinite(x)
        if not finite.all():
            raise PCEError(
                f"{argument}: {int((~finite).sum())} non-finite value(s) in dimension "
                f"{dimension} (family {self.name!r}); pass finite standard variables"
            )
        lower, upper = self.support
        slack_low = SUPPORT_TOLERANCE * max(1.0, abs(lower)) if np.isfinite(lower) else 0.0
        slack_up = SUPPORT_TOLERANCE * max(1.0, abs(upper)) if np.isfinite(upper) else 0.0
        outside = (x < lower - slack_low) | (x > upper + slack_up)
        if outside.any():
            bad = x[outside]
            raise PCEError(
                f"{argument}: {int(outside.sum())} value(s) in dimension {dimension} lie outside "
                f"the support [{lower:g}, {upper:g}] of family {self.name!r} "
                f"(max |xi| = {float(np.abs(bad).max()):.6g}); map the physical parameter to "
                f"the standard variable of {self.distribution} first"
            )


def _legendre_recurrence(n: int) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(n, dtype=np.float64)
    b = np.ones(n)
    b[1:] = k[1:] ** 2 / (4.0 * k[1:] ** 2 - 1.0)
    return np.zeros(n), b


def _hermite_recurrence(n: int) -> tuple[np.ndarray, np.ndarray]:
    b = np.arange(n, dtype=np.float64)
    b[0] = 1.0
    return np.zeros(n), b


def _uniform_sampler(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=shape)


def _normal_sampler(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    return rng.standard_normal(size=shape)


#: Registry of known families; extend it with :func:`register_family`.
FAMILIES: dict[str, OrthonormalFamily] = {}


def register_family(family: OrthonormalFamily, replace: bool = False) -> OrthonormalFamily:
    """Add ``family`` to the registry under ``family.name`` and return it.

    Raises:
        PCEError: the name is taken and ``replace`` is false, or the
            recurrence does not give b_0 = 1 and b_k > 0.
    """
    if family.name in FAMILIES and not replace:
        raise PCEError(
            f"family: {family.name!r} is already registered; pass replace=True to override it"
        )
    _, b = family.recurrence_coefficients(4)
    if b.shape != (4,) or abs(b[0] - 1.0) > 1e-14 or np.any(b[1:] <= 0):
        raise PCEError(
            f"family: recurrence of {family.name!r} must return b_0 = 1 (a probability "
            f"measure) and b_k > 0; got b[:4] = {b.tolist()}"
        )
    FAMILIES[family.name] = family
    return family


register_family(
    OrthonormalFamily(
        name="legendre",
        distribution="U[-1, 1]",
        recurrence=_legendre_recurrence,
        support=(-1.0, 1.0),
        sampler=_uniform_sampler,
    )
)
register_family(
    OrthonormalFamily(
        name="hermite",
        distribution="N(0, 1)",
        recurrence=_hermite_recurrence,
        support=(-np.inf, np.inf),
        sampler=_normal_sampler,
    )
)


def get_family(name: str | OrthonormalFamily) -> OrthonormalFamily:
    """Look up a family by name (a family object is returned as is).

    Raises:
        PCEError: unknown name; the message lists the known families.
    """
    if isinstance(name, OrthonormalFamily):
        return name
    key = str(name).lower()
    if key not in FAMILIES:
        raise PCEError(
            f"family: unknown polynomial family {name!r}; known families are "
            f"{sorted(FAMILIES)} (add one with pinnpce.pce.register_family)"
        )
    return FAMILIES[key]


def resolve_families(families: str | OrthonormalFamily | object) -> tuple[OrthonormalFamily, ...]:
    """Normalise ``families`` (a name, a family, or a sequence of them) to a tuple of families.

    Raises:
        PCEError: empty sequence or an unknown family.
    """
    if isinstance(families, str | OrthonormalFamily):
        return (get_family(families),)
    try:
        items = list(families)  # type: ignore[call-overload]
    except TypeError:
        raise PCEError(
            f"families: expected a family name or a list of names such as ['legendre'], "
            f"got {type(families).__name__}"
        ) from None
    if not items:
        raise PCEError("families: empty list; give one family per uncertain dimension")
    return tuple(get_family(item) for item in items)
