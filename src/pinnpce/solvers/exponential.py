"""Exponential-integrator coefficients for ETDRK4 (Cox & Matthews 2002) and IF-RK4.

For the semi-linear system v' = L v + N(v, t) with diagonal L (a Fourier
symbol), the ETDRK4 step of size h uses, with z = hL,

    E = e^z,  E2 = e^{z/2},  Q = h (e^{z/2} − 1)/z,
    f1 = h (−4 − z + e^z (4 − 3z + z²))/z³ = h (φ1 − 3φ2 + 4φ3),
    f2 = h (2 + z + e^z (z − 2))/z³        = h (φ2 − 2φ3),
    f3 = h (−4 − 3z − z² + e^z (4 − z))/z³  = h (−φ2 + 4φ3),

φ_k(z) = Σ_{j≥0} z^j/(j+k)!. The direct formulas cancel catastrophically for
small |z|. Kassam & Trefethen (2005) average them over a circle around z; their
half-circle variant that keeps only the real part assumes real z and is
*wrong* for the purely imaginary symbol of KdV (iνk³). Here every entry with
|z| < ``CONTOUR_THRESHOLD`` is averaged over the **full** circle of radius 1
(complex result kept), and the rest uses the direct formulas, which are
accurate there (|z| ≥ 0.5 costs at most ~2 digits of cancellation).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "ETDRK4Coefficients",
    "etdrk4_coefficients",
    "scheme_coefficients",
    "coefficient_rows",
    "coefficient_columns",
    "advance_semilinear",
    "CONTOUR_THRESHOLD",
    "CONTOUR_POINTS",
]

CONTOUR_THRESHOLD = 0.5
CONTOUR_POINTS = 32


@dataclass(frozen=True)
class ETDRK4Coefficients:
    """ETDRK4 coefficient arrays for one step size h, all of the shape of z = hL (complex)."""

    E: np.ndarray
    E2: np.ndarray
    Q: np.ndarray
    f1: np.ndarray
    f2: np.ndarray
    f3: np.ndarray


def _direct(z: np.ndarray) -> tuple[np.ndarray, ...]:
    """(Q/h, f1/h, f2/h, f3/h) from the closed formulas (valid away from z = 0)."""
    ez = np.exp(z)
    q = (np.exp(z / 2) - 1.0) / z
    z3 = z**3
    f1 = (-4.0 - z + ez * (4.0 - 3.0 * z + z**2)) / z3
    f2 = (2.0 + z + ez * (z - 2.0)) / z3
    f3 = (-4.0 - 3.0 * z - z**2 + ez * (4.0 - z)) / z3
    return q, f1, f2, f3


def etdrk4_coefficients(linear_symbol: np.ndarray, h: float) -> ETDRK4Coefficients:
    """ETDRK4 coefficients for z = h·L.

    Args:
        linear_symbol: L, any shape (e.g. (B, n_modes) for per-sample ν), real or complex.
        h: step size (> 0).

    Returns:
        :class:`ETDRK4Coefficients`, each array complex128 of the shape of ``linear_symbol``.
    """
    if not h > 0:
        raise ValueError(f"step size h must be > 0, got {h}")
    z = h * np.asarray(linear_symbol, dtype=np.complex128)
    q = np.empty_like(z)
    f1 = np.empty_like(z)
    f2 = np.empty_like(z)
    f3 = np.empty_like(z)
    small = np.abs(z) < CONTOUR_THRESHOLD
    large = ~small
    if np.any(large):
        zl = z[large]
        q[large], f1[large], f2[large], f3[large] = _direct(zl)
    if np.any(small):
        zs = z[small]
        theta = 2.0 * np.pi * (np.arange(CONTOUR_POINTS) + 0.5) / CONTOUR_POINTS
        r = zs[:, None] + np.exp(1j * theta)[None, :]  # full circle: complex z allowed
        qc, f1c, f2c, f3c = _direct(r)
        q[small] = qc.mean(axis=1)
        f1[small] = f1c.mean(axis=1)
        f2[small] = f2c.mean(axis=1)
        f3[small] = f3c.mean(axis=1)
    return ETDRK4Coefficients(
        E=np.exp(z), E2=np.exp(z / 2), Q=h * q, f1=h * f1, f2=h * f2, f3=h * f3
    )


def scheme_coefficients(linear_symbol: np.ndarray, h: float, scheme: str) -> Any:
    """Step coefficients for ``scheme``: ETDRK4 (:func:`etdrk4_coefficients`) or, for
    ``"ifrk4"``, the integrating factors (E, E2) = (e^{hL}, e^{hL/2}), each of the shape of L.

    ``linear_symbol``: L, ``(*shape)`` any shape (e.g. ``(B, n_modes)`` per-sample ν, or
    ``(1, n_modes)`` one ν for the batch), real or complex.
    """
    if scheme == "etdrk4":
        return etdrk4_coefficients(linear_symbol, h)
    return (np.exp(h * linear_symbol), np.exp(0.5 * h * linear_symbol))


def coefficient_rows(coeffs: Any, rows: slice) -> Any:
    """The rows ``rows`` (samples) of step coefficients from :func:`scheme_coefficients`;
    arrays with leading size 1 (one ν for the whole batch) are shared, not sliced."""
    def take(a: np.ndarray) -> np.ndarray:
        return a if a.ndim == 0 or a.shape[0] == 1 else a[rows]

    if isinstance(coeffs, ETDRK4Coefficients):
        return ETDRK4Coefficients(*(take(getattr(coeffs, f)) for f in ("E", "E2", "Q", "f1",
                                                                      "f2", "f3")))
    return tuple(take(a) for a in coeffs)


def coefficient_columns(coeffs: Any, columns: slice) -> Any:
    """The Fourier modes ``columns`` (last axis) of step coefficients, as contiguous arrays."""
    def take(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a[..., columns])

    if isinstance(coeffs, ETDRK4Coefficients):
        return ETDRK4Coefficients(*(take(getattr(coeffs, f)) for f in ("E", "E2", "Q", "f1",
                                                                      "f2", "f3")))
    return tuple(take(a) for a in coeffs)


def advance_semilinear(
    nonlinear: Callable[[np.ndarray, Any], np.ndarray],
    v: np.ndarray,
    coeffs: Any,
    h: float,
    forcing: Any,
    n_steps: int,
    scheme: str,
) -> np.ndarray:
    """``n_steps`` steps of size h of v' = L v + N(v) for diagonal L.

    ``scheme="etdrk4"``: Cox & Matthews ETDRK4 with ``coeffs`` an :class:`ETDRK4Coefficients`;
    otherwise integrating-factor RK4 with ``coeffs`` = (E, E2) = (e^{hL}, e^{hL/2}). ``nonlinear``
    is called as ``nonlinear(v, forcing)`` (forcing passed through unchanged, held constant).
    v: Fourier coefficients ``(*shape)`` broadcastable with the coefficient arrays (e.g.
    ``(B, n_modes)``).

    Returns:
        v after ``n_steps`` steps, ``(*broadcast)`` the broadcast shape of v and the
        coefficients (v itself, unchanged, when ``n_steps == 0``).
    """
    if scheme == "etdrk4":
        return _etdrk4_steps(nonlinear, v, coeffs, forcing, n_steps)
    return _ifrk4_steps(nonlinear, v, coeffs, h, forcing, n_steps)


def _etdrk4_steps(
    N: Callable[[np.ndarray, Any], np.ndarray],
    v: np.ndarray,
    c: ETDRK4Coefficients,
    forcing: Any,
    n_steps: int,
) -> np.ndarray:
    """``n_steps`` Cox & Matthews ETDRK4 steps of v' = L v + N(v) (:func:`advance_semilinear`).

    v: ``(*shape)`` broadcastable with the coefficient arrays; returns ``(*broadcast)``.
    """
    if n_steps == 0:
        return v
    two_f2 = 2.0 * c.f2
    # Work arrays of the broadcast shape, reused every step (no temporaries); N's
    # outputs are only read (N may return a shared array, e.g. a constant source).
    shape = np.broadcast_shapes(np.shape(v), c.E.shape)
    dtype = np.result_type(v, c.E)
    e2v, a, b, cc, term = (np.empty(shape, dtype) for _ in range(5))
    states = (np.empty(shape, dtype), np.empty(shape, dtype))
    for step in range(n_steps):
        nv = N(v, forcing)
        np.multiply(c.E2, v, out=e2v)
        np.multiply(c.Q, nv, out=a)
        a += e2v
        na = N(a, forcing)
        np.multiply(c.Q, na, out=b)
        b += e2v
        nb = N(b, forcing)
        np.multiply(nb, 2.0, out=cc)
        cc -= nv
        cc *= c.Q
        np.multiply(c.E2, a, out=term)
        cc += term
        nc = N(cc, forcing)
        new = states[step % 2]
        np.multiply(c.E, v, out=new)
        np.multiply(c.f1, nv, out=term)
        new += term
        np.add(na, nb, out=term)
        term *= two_f2
        new += term
        np.multiply(c.f3, nc, out=term)
        new += term
        v = new
    return v


def _ifrk4_steps(
    N: Callable[[np.ndarray, Any], np.ndarray],
    v: np.ndarray,
    coeffs: Any,
    h: float,
    forcing: Any,
    n_steps: int,
) -> np.ndarray:
    """``n_steps`` integrating-factor RK4 steps with ``coeffs`` = (E, E2) = (e^{hL}, e^{hL/2}).

    v: ``(*shape)`` broadcastable with E; returns ``(*broadcast)``.
    """
    E, E2 = coeffs
    for _ in range(n_steps):
        k1 = N(v, forcing)
        k2 = N(E2 * (v + 0.5 * h * k1), forcing)
        k3 = N(E2 * v + 0.5 * h * k2, forcing)
        k4 = N(E * v + h * E2 * k3, forcing)
        v = E * v + (h / 6.0) * (E * k1 + 2.0 * E2 * (k2 + k3) + k4)
    return v
