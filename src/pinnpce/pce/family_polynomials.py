"""The orthonormal polynomials of one family as polynomials: monomial form and derivatives.

Built on the public :class:`~pinnpce.pce.OrthonormalFamily` API (its recurrence
coefficients a_k, b_k), from the orthonormal three-term recurrence

    √b_{k+1} ψ_{k+1}(ξ) = (ξ − a_k) ψ_k(ξ) − √b_k ψ_{k−1}(ξ),   ψ_0 = 1,

and its derivative

    √b_{k+1} ψ'_{k+1}(ξ) = ψ_k(ξ) + (ξ − a_k) ψ'_k(ξ) − √b_k ψ'_{k−1}(ξ).

Used by the online learning of ξ (the log-likelihood of a PCE model output is a
polynomial in ξ, whose roots bound the posterior's support) and by the PCE quantile
(monotonicity of a constraint row's expansion in ξ), :mod:`pinnpce.smpc`.
"""

from __future__ import annotations

import numpy as np

from .errors import PCEError
from .families import OrthonormalFamily
from .limits import check_bytes, check_points
from .validation import as_float64, require_int

__all__ = ["evaluate_with_derivative", "monomial_matrix"]


def monomial_matrix(family: OrthonormalFamily, degree: int) -> np.ndarray:
    """``T (degree + 1, degree + 1)``, lower triangular: ψ_k(ξ) = Σ_m T[k, m] ξ^m.

    Exact arithmetic of the recurrence in float64; fine for the low degrees of a PCE
    (P <= ~10) on the families' natural scales (a centred, unit-scale measure). Do not
    use it for a narrow posterior family (the monomials of ξ cancel there): evaluate
    with :func:`evaluate_with_derivative` instead.

    Raises:
        PCEError: ``family`` not an OrthonormalFamily, ``degree`` not an int >= 0, or
            the table above the size budget (:mod:`pinnpce.pce.limits`).
    """
    degree = _check(family, degree)
    check_bytes((degree + 1) ** 2, "degree", f"the ({degree + 1}, {degree + 1}) monomial table")
    a, b = family.recurrence_coefficients(degree + 1)
    sqrt_b = np.sqrt(b)
    table = np.zeros((degree + 1, degree + 1))
    table[0, 0] = 1.0
    for k in range(degree):
        shifted = np.zeros(degree + 1)
        shifted[1:] = table[k, :-1]                            # ξ ψ_k
        previous = table[k - 1] * sqrt_b[k] if k else 0.0
        table[k + 1] = (shifted - a[k] * table[k] - previous) / sqrt_b[k + 1]
    return table


def evaluate_with_derivative(
    family: OrthonormalFamily, xi: np.ndarray, degree: int
) -> tuple[np.ndarray, np.ndarray]:
    """ψ_0..ψ_degree and their derivatives at ``xi``.

    Args:
        xi: ``(n,)`` points (any shape; the outputs append an axis).
        degree: highest degree, >= 0.

    Returns:
        ``values, derivatives``, each ``(*xi.shape, degree + 1)`` float64.

    Raises:
        PCEError: ``family`` not an OrthonormalFamily, ``xi`` not real numbers, ``degree``
            not an int >= 0, or the tables above the size budget (:mod:`pinnpce.pce.limits`).
    """
    degree = _check(family, degree)
    x = as_float64(xi, "xi", "(n,)")
    check_bytes(x.size * (degree + 1), "degree", "the (*xi, degree + 1) tables")
    a, b = family.recurrence_coefficients(degree + 1)
    sqrt_b = np.sqrt(b)
    values = np.zeros((*x.shape, degree + 1))
    slopes = np.zeros((*x.shape, degree + 1))
    values[..., 0] = 1.0
    for k in range(degree):
        prev_v = values[..., k - 1] * sqrt_b[k] if k else 0.0
        prev_d = slopes[..., k - 1] * sqrt_b[k] if k else 0.0
        values[..., k + 1] = ((x - a[k]) * values[..., k] - prev_v) / sqrt_b[k + 1]
        slopes[..., k + 1] = (values[..., k] + (x - a[k]) * slopes[..., k] - prev_d) / sqrt_b[k + 1]
    return values, slopes


def _check(family: object, degree: object) -> int:
    if not isinstance(family, OrthonormalFamily):
        raise PCEError(f"family: expected an OrthonormalFamily (pce.get_family(name)); got "
                       f"{type(family).__name__}")
    degree = require_int(degree, "degree", 0, "highest polynomial degree")
    check_points(degree + 1, "degree", f"the polynomials of family {family.name!r}")
    return degree
