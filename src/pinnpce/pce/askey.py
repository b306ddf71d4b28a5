"""The parametrised Askey families: Jacobi (Beta measure) and Laguerre (Gamma measure).

Jacobi, ``jacobi(alpha=α,beta=β)``, α, β > -1: ξ ∈ [-1, 1] with the probability density

    ρ(ξ) = (1 - ξ)^α (1 + ξ)^β / (2^{α+β+1} B(α+1, β+1)),

i.e. (1 + ξ)/2 ~ Beta(β + 1, α + 1) (the weight of ``scipy.special.roots_jacobi(n, α, β)``;
α = β = 0 is the uniform measure of Legendre). Monic recurrence (Gautschi 2004, Table 1.1),
with s = 2k + α + β:

    a_0 = (β - α)/(α + β + 2),          a_k = (β² - α²)/(s (s + 2)),
    b_1 = 4(1 + α)(1 + β)/((2 + α + β)² (3 + α + β)),
    b_k = 4k(k + α)(k + β)(k + α + β)/(s² (s + 1)(s - 1))   (k >= 2).

Laguerre, ``laguerre(shape=k)``, k > 0: ξ ∈ [0, ∞) with the Gamma(k, 1) density
ξ^{k-1} e^{-ξ}/Γ(k) (the weight of ``scipy.special.roots_genlaguerre(n, k - 1)``; k = 1 is
the exponential measure of the classical Laguerre polynomials). Monic recurrence

    a_n = 2n + k,   b_n = n ((n - 1) + k)   (n >= 1),

b_n evaluated in that grouping so b_1 = k holds to the last bit for a small shape.

The log-normal parameter needs no family of its own: it is ν = exp(μ + σ ξ) with
ξ ~ N(0, 1), i.e. the ``hermite`` family and an exponential map (``pinnpce.pdes``'s
``UncertainParameter``).

Importing :mod:`pinnpce.pce` declares both prefixes, so ``get_family("jacobi(alpha=1,beta=2)")``
works and an expansion saved with such a family loads again.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from .errors import PCEError
from .families import (
    FamilyFactory,
    OrthonormalFamily,
    get_family,
    parametrised_name,
    register_family_factory,
)

__all__ = ["jacobi_family", "laguerre_family"]


def jacobi_family(alpha: float, beta: float) -> OrthonormalFamily:
    """The Jacobi family of exponents ``alpha``, ``beta`` > -1 (module docstring).

    Raises:
        PCEError: an exponent <= -1 (the density is not integrable) or not finite.
    """
    alpha, beta = _exponent(alpha, "alpha"), _exponent(beta, "beta")
    return get_family(parametrised_name("jacobi", alpha=alpha, beta=beta))


def laguerre_family(shape: float) -> OrthonormalFamily:
    """The Laguerre family of the Gamma(``shape``, 1) measure, shape > 0 (module docstring).

    Raises:
        PCEError: shape <= 0 or not finite.
    """
    return get_family(parametrised_name("laguerre", shape=_shape(shape)))


def _exponent(value: float, key: str) -> float:
    x = _finite(value, key)
    if x <= -1.0:
        raise PCEError(f"{key}: Jacobi exponents must be > -1 (the density (1-ξ)^alpha "
                       f"(1+ξ)^beta must be integrable); got {value!r}")
    return x


def _shape(value: float) -> float:
    x = _finite(value, "shape")
    if x <= 0.0:
        raise PCEError(f"shape: the Gamma shape k of the Laguerre family must be > 0; "
                       f"got {value!r}")
    return x


def _finite(value: object, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating) \
            or not np.isfinite(float(value)):
        raise PCEError(f"{key}: expected a finite number; got {value!r}")
    return float(value)


def _jacobi_recurrence(alpha: float, beta: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(n, dtype=np.float64)
    s = 2.0 * k + alpha + beta
    a = np.empty(n)
    b = np.ones(n)
    if n:
        a[0] = (beta - alpha) / (alpha + beta + 2.0)
        a[1:] = (beta**2 - alpha**2) / (s[1:] * (s[1:] + 2.0))
    if n > 1:
        b[1] = 4.0 * (1.0 + alpha) * (1.0 + beta) / ((2.0 + alpha + beta) ** 2
                                                     * (3.0 + alpha + beta))
        kk, ss = k[2:], s[2:]
        b[2:] = (4.0 * kk * (kk + alpha) * (kk + beta) * (kk + alpha + beta)
                 / (ss**2 * (ss + 1.0) * (ss - 1.0)))
    return a, b


def _laguerre_recurrence(shape: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    k = np.arange(n, dtype=np.float64)
    b = k * ((k - 1.0) + shape)  # (k - 1) + shape keeps b_1 = shape exact for a tiny shape
    b[:1] = 1.0
    return 2.0 * k + shape, b


def _beta_sampler(alpha: float, beta: float, rng: np.random.Generator,
                  shape: tuple[int, ...]) -> np.ndarray:
    return 2.0 * rng.beta(beta + 1.0, alpha + 1.0, size=shape) - 1.0


def _beta_quantile(alpha: float, beta: float, u: np.ndarray) -> np.ndarray:
    from scipy.stats import beta as beta_distribution

    return 2.0 * beta_distribution.ppf(u, beta + 1.0, alpha + 1.0) - 1.0


def _gamma_sampler(shape: float, rng: np.random.Generator, size: tuple[int, ...]) -> np.ndarray:
    return rng.gamma(shape, size=size)


def _gamma_quantile(shape: float, u: np.ndarray) -> np.ndarray:
    from scipy.stats import gamma

    return gamma.ppf(u, shape)


def _build_jacobi(alpha: float, beta: float) -> OrthonormalFamily:
    alpha, beta = _exponent(alpha, "alpha"), _exponent(beta, "beta")
    return OrthonormalFamily(
        name=parametrised_name("jacobi", alpha=alpha, beta=beta),
        distribution=f"(1+ξ)/2 ~ Beta({beta + 1:g}, {alpha + 1:g}) on [-1, 1]",
        recurrence=partial(_jacobi_recurrence, alpha, beta),
        support=(-1.0, 1.0),
        sampler=partial(_beta_sampler, alpha, beta),
        quantile=partial(_beta_quantile, alpha, beta),
    )


def _build_laguerre(shape: float) -> OrthonormalFamily:
    shape = _shape(shape)
    return OrthonormalFamily(
        name=parametrised_name("laguerre", shape=shape),
        distribution=f"Gamma({shape:g}, 1) on [0, inf)",
        recurrence=partial(_laguerre_recurrence, shape),
        support=(0.0, np.inf),
        sampler=partial(_gamma_sampler, shape),
        quantile=partial(_gamma_quantile, shape),
    )


register_family_factory(FamilyFactory(prefix="jacobi", parameters=("alpha", "beta"),
                                      build=_build_jacobi,
                                      example="jacobi(alpha=1.0,beta=2.0)"))
register_family_factory(FamilyFactory(prefix="laguerre", parameters=("shape",),
                                      build=_build_laguerre, example="laguerre(shape=2.0)"))
