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

Names are case-insensitive: ``"Legendre"``, ``" legendre"`` and ``"legendre"``
are one family, a registered ``"MyUniform"`` is found as ``"myuniform"``, and
an expansion saved with it loads again. Families with shape parameters are
written ``prefix(key=value, ...)``, e.g. ``"jacobi(alpha=1.0,beta=2.0)"``:
:func:`register_family_factory` declares such a prefix (the Askey families in
:mod:`pinnpce.pce.askey` do) and :func:`get_family` builds the family from its
name on first use, so a saved expansion names everything needed to rebuild it.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import PCEError
from .limits import check_bytes, check_points
from .validation import as_float64, require_int

__all__ = [
    "FAMILIES",
    "FamilyFactory",
    "OrthonormalFamily",
    "family_key",
    "get_family",
    "parametrised_name",
    "register_family",
    "register_family_factory",
]

RecurrenceFn = Callable[[int], tuple[np.ndarray, np.ndarray]]
SamplerFn = Callable[[np.random.Generator, tuple[int, ...]], np.ndarray]
QuantileFn = Callable[[np.ndarray], np.ndarray]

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
        quantile: optional inverse CDF ``u (n,) in (0, 1) -> ξ (n,)`` (used to map
            uniform/Latin-hypercube samples to ξ); ``None`` if not known.
    """

    name: str
    distribution: str
    recurrence: RecurrenceFn
    support: tuple[float, float]
    sampler: SamplerFn
    quantile: QuantileFn | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise PCEError(f"family: name must be a non-empty string; got {self.name!r}")
        for key in ("recurrence", "sampler"):
            if not callable(getattr(self, key)):
                raise PCEError(f"family {self.name!r}: {key} must be callable; got "
                               f"{type(getattr(self, key)).__name__}")
        if self.quantile is not None and not callable(self.quantile):
            raise PCEError(f"family {self.name!r}: quantile must be callable or None; got "
                           f"{type(self.quantile).__name__}")
        try:
            lower, upper = (float(end) for end in self.support)  # type: ignore[misc]
        except (TypeError, ValueError):
            lower = upper = float("nan")
        if not lower < upper:
            raise PCEError(f"family {self.name!r}: support must be (lower, upper) with lower < "
                           f"upper (infinite ends allowed); got {self.support!r}")
        object.__setattr__(self, "support", (lower, upper))

    def recurrence_coefficients(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(a, b)``, each ``(n,)`` float64, the first n monic recurrence coefficients.

        Raises:
            PCEError: ``n`` is not an int >= 0 or above the size budget
                (:mod:`pinnpce.pce.limits`), or the recurrence returns arrays of another
                shape.
        """
        n = require_int(n, "n", 0, "number of recurrence coefficients")
        check_bytes(2 * n, "n", f"the {n} recurrence coefficients of family {self.name!r}")
        a, b = self.recurrence(n)
        a = as_float64(a, f"family {self.name!r}: recurrence a", f"({n},)")
        b = as_float64(b, f"family {self.name!r}: recurrence b", f"({n},)")
        if a.shape != (n,) or b.shape != (n,):
            raise PCEError(f"family {self.name!r}: recurrence({n}) must return two ({n},) "
                           f"arrays (a, b); got shapes {a.shape}, {b.shape}")
        return a, b

    def evaluate(self, xi: np.ndarray, degree: int) -> np.ndarray:
        """Orthonormal ψ_0..ψ_degree at ``xi``.

        Args:
            xi: ``(n,)`` points (any shape is accepted; the output appends an axis). Not
                checked against the support (the recurrence is valid everywhere); NaN/inf
                points give NaN/inf rows: :meth:`Basis.evaluate` checks its points.
            degree: highest degree, >= 0.

        Returns:
            ``(*xi.shape, degree + 1)`` float64 values ψ_k(ξ).

        Raises:
            PCEError: ``xi`` not real numbers, ``degree`` not an int >= 0, or the table
                above the size budget (:mod:`pinnpce.pce.limits`).
        """
        x = as_float64(xi, "xi", "(n,)")
        degree = require_int(degree, "degree", 0, "highest polynomial degree")
        check_points(degree + 1, "degree", f"the table of family {self.name!r}")
        check_bytes(x.size * (degree + 1), "degree", f"the (*xi, degree + 1) table of "
                    f"family {self.name!r}")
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
        """Raise :class:`PCEError` if any ``xi`` is non-finite or outside the support.

        ``xi``: ``(*shape)`` standard values of dimension ``dimension`` (any shape);
        ``argument`` names it in the message.
        """
        x = as_float64(xi, argument, "(n,)")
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
    b[:1] = 1.0
    return np.zeros(n), b


def _uniform_sampler(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=shape)


def _normal_sampler(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    return rng.standard_normal(size=shape)


def _uniform_quantile(u: np.ndarray) -> np.ndarray:
    return 2.0 * u - 1.0


def _normal_quantile(u: np.ndarray) -> np.ndarray:
    from scipy.stats import norm

    return norm.ppf(u)


#: Registry of known families, keyed by :func:`family_key` of their names; extend it
#: with :func:`register_family`.
FAMILIES: dict[str, OrthonormalFamily] = {}


@dataclass(frozen=True)
class FamilyFactory:
    """A family with shape parameters, named ``prefix(key=value, ...)``.

    Attributes:
        prefix: lower-case name before the parentheses, e.g. ``"jacobi"``.
        parameters: the keys, in canonical order, e.g. ``("alpha", "beta")``.
        build: ``(**{key: float}) -> OrthonormalFamily``; it validates the values
            (raising :class:`PCEError`) and names the family :func:`parametrised_name`.
        example: a valid name, quoted in error messages.
    """

    prefix: str
    parameters: tuple[str, ...]
    build: Callable[..., OrthonormalFamily]
    example: str


#: Declared parametrised prefixes (:func:`register_family_factory`).
FAMILY_FACTORIES: dict[str, FamilyFactory] = {}
#: Parametrised families built so far, by canonical name.
_BUILT: dict[str, OrthonormalFamily] = {}
_PARAMETRISED = re.compile(r"^([a-z_][a-z0-9_]*)\((.*)\)$")


def family_key(name: str) -> str:
    """The registry key of a family name: case-insensitive, surrounding blanks ignored,
    and for a parametrised name ``prefix(key=value, ...)`` the canonical spelling
    (no blanks, keys in the factory's order, values as Python float reprs)."""
    key = str(name).strip().lower()
    match = _PARAMETRISED.match(key.replace(" ", ""))
    if match and match.group(1) in FAMILY_FACTORIES:
        factory = FAMILY_FACTORIES[match.group(1)]
        return parametrised_name(factory.prefix, **_parse_parameters(name, factory,
                                                                     match.group(2)))
    return key


def parametrised_name(prefix: str, **values: float) -> str:
    """``prefix(key=value,...)`` with float reprs, e.g. ``jacobi(alpha=1.0,beta=2.0)``.

    The repr of a float is exact, so the name determines the family bit for bit.
    """
    body = ",".join(f"{key}={float(value) + 0.0!r}" for key, value in values.items())
    return f"{prefix}({body})"


def _parse_parameters(name: str, factory: FamilyFactory, body: str) -> dict[str, float]:
    values: dict[str, float] = {}
    for item in filter(None, body.split(",")):
        key, sep, text = item.partition("=")
        try:
            value = float(text) if sep else float("nan")
        except ValueError:
            value = float("nan")
        if key not in factory.parameters or key in values or not np.isfinite(value):
            break
        values[key] = value
    else:
        if set(values) == set(factory.parameters):
            return {key: values[key] for key in factory.parameters}
    raise PCEError(
        f"family: cannot read {name!r}: the {factory.prefix} family needs each of "
        f"{list(factory.parameters)} once as a finite number, e.g. {factory.example!r}"
    )


def register_family_factory(factory: FamilyFactory) -> FamilyFactory:
    """Declare the parametrised prefix ``factory.prefix`` and return the factory.

    Raises:
        PCEError: the prefix is not a lower-case identifier, or it is taken
            by a registered family or another factory.
    """
    if not isinstance(factory, FamilyFactory):
        raise PCEError(f"factory: expected a FamilyFactory; got {type(factory).__name__}")
    prefix = factory.prefix
    if (not isinstance(prefix, str) or not re.fullmatch(r"[a-z_][a-z0-9_]*", prefix)
            or prefix in FAMILIES or prefix in FAMILY_FACTORIES):
        raise PCEError(f"family: cannot declare the parametrised prefix {prefix!r}: it must be "
                       "a new lower-case identifier")
    FAMILY_FACTORIES[prefix] = factory
    return factory


def register_family(family: OrthonormalFamily, replace: bool = False) -> OrthonormalFamily:
    """Add ``family`` to the registry under :func:`family_key` ``(family.name)`` and return it.

    Lookup is case-insensitive, so ``"MyUniform"`` is then found as ``"myuniform"`` too
    and ``"myuniform"`` cannot be registered beside it.

    Raises:
        PCEError: the name is empty, taken (in any letter case) and ``replace``
            is false, or reserved for a parametrised family; or the recurrence
            does not give b_0 = 1 and b_k > 0.
    """
    if not isinstance(family, OrthonormalFamily):
        raise PCEError(f"family: expected an OrthonormalFamily; got {type(family).__name__}")
    key = family_key(family.name)
    prefix = key.partition("(")[0]
    if prefix in FAMILY_FACTORIES:
        raise PCEError(
            f"family: the name {family.name!r} is reserved for the parametrised {prefix} "
            f"family (e.g. {FAMILY_FACTORIES[prefix].example!r}); choose another name"
        )
    if key in FAMILIES and not replace:
        raise PCEError(
            f"family: {family.name!r} is already registered (as {FAMILIES[key].name!r}; names "
            f"are case-insensitive); pass replace=True to override it"
        )
    _check_recurrence(family)
    FAMILIES[key] = family
    return family


#: How many recurrence coefficients :func:`register_family` checks.
CHECKED_RECURRENCE_TERMS = 8


def _check_recurrence(family: OrthonormalFamily) -> None:
    """Refuse a recurrence whose first terms are not finite with b_0 = 1 and b_k > 0."""
    n = CHECKED_RECURRENCE_TERMS
    try:
        a, b = family.recurrence_coefficients(n)
    except PCEError:
        raise
    except Exception as exc:  # a user-supplied recurrence: report, do not propagate
        raise PCEError(f"family: recurrence({n}) of {family.name!r} failed: "
                       f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                       ) from None
    if (not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or abs(b[0] - 1.0) > 1e-14
            or not np.all(b[1:] > 0)):
        raise PCEError(
            f"family: recurrence of {family.name!r} must return finite a_k, b_0 = 1 (a "
            f"probability measure) and b_k > 0; got a[:{n}] = {a.tolist()}, "
            f"b[:{n}] = {b.tolist()}"
        )


register_family(
    OrthonormalFamily(
        name="legendre",
        distribution="U[-1, 1]",
        recurrence=_legendre_recurrence,
        support=(-1.0, 1.0),
        sampler=_uniform_sampler,
        quantile=_uniform_quantile,
    )
)
register_family(
    OrthonormalFamily(
        name="hermite",
        distribution="N(0, 1)",
        recurrence=_hermite_recurrence,
        support=(-np.inf, np.inf),
        sampler=_normal_sampler,
        quantile=_normal_quantile,
    )
)


def get_family(name: str | OrthonormalFamily) -> OrthonormalFamily:
    """Look up a family by name, case-insensitively (a family object is returned as is).

    A parametrised name ``prefix(key=value, ...)`` of a declared factory builds
    the family on first use (the same object is returned afterwards).

    Raises:
        PCEError: unknown name, a parametrised prefix without its parameters,
            or parameters the factory refuses; the message says what is known.
    """
    if isinstance(name, OrthonormalFamily):
        return name
    key = family_key(name)
    if key in FAMILIES:
        return FAMILIES[key]
    prefix = key.partition("(")[0]
    if prefix in FAMILY_FACTORIES:
        factory = FAMILY_FACTORIES[prefix]
        if "(" not in key:
            raise PCEError(
                f"family: {name!r} needs its shape parameters {list(factory.parameters)}: "
                f"write e.g. {factory.example!r}"
            )
        if key not in _BUILT:
            values = _parse_parameters(name, factory, key[len(prefix) + 1:-1])
            try:
                family = factory.build(**values)
            except PCEError as exc:
                raise PCEError(f"family: {name!r}: {exc}") from None
            _check_recurrence(family)
            _BUILT[key] = family
        return _BUILT[key]
    parametrised = [factory.example for factory in FAMILY_FACTORIES.values()]
    raise PCEError(
        f"family: unknown polynomial family {name!r}; known families are "
        f"{sorted(FAMILIES)} and the parametrised {parametrised} (add one with "
        f"pinnpce.pce.register_family)"
    )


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
