"""ETDRK4 coefficients against the φ-function series, including KdV's purely imaginary symbol."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinnpce.solvers.exponential import etdrk4_coefficients


def phi(k: int, z: np.ndarray, terms: int = 80) -> np.ndarray:
    """φ_k(z) = Σ_j z^j/(j+k)! by its Taylor series (exact to rounding for |z| ≤ 4)."""
    z = np.asarray(z, dtype=np.complex128)
    out = np.zeros_like(z)
    for j in range(terms - 1, -1, -1):  # Horner in z with coefficients 1/(j+k)!
        out = out * z + 1.0 / math.factorial(j + k)
    return out


def expected(z: np.ndarray) -> dict[str, np.ndarray]:
    p1, p2, p3 = phi(1, z), phi(2, z), phi(3, z)
    return {"Q": 0.5 * phi(1, z / 2), "f1": p1 - 3 * p2 + 4 * p3, "f2": p2 - 2 * p3,
            "f3": -p2 + 4 * p3}


@pytest.mark.parametrize("kind", ["imaginary", "negative_real", "complex"])
def test_coefficients_match_phi_series(kind: str) -> None:
    s = np.concatenate([-np.logspace(-9, 0.5, 40), np.logspace(-9, 0.5, 40), [0.0]])
    z = {"imaginary": 1j * s, "negative_real": -np.abs(s), "complex": (-np.abs(s) + 1j * s)}[kind]
    c = etdrk4_coefficients(z, 1.0)
    for name, value in expected(z).items():
        np.testing.assert_allclose(getattr(c, name), value, rtol=1e-12, atol=1e-14,
                                   err_msg=f"{name} ({kind} z)")
    np.testing.assert_allclose(c.E, np.exp(z), rtol=1e-15)
    np.testing.assert_allclose(c.E2, np.exp(z / 2), rtol=1e-15)


def test_step_size_scales_coefficients() -> None:
    symbol = 1j * np.linspace(-30, 30, 21) ** 3
    h = 1e-4  # |hL| <= 2.7, where the reference series converges
    c = etdrk4_coefficients(symbol, h)
    np.testing.assert_allclose(c.f2, h * expected(h * symbol)["f2"], rtol=1e-12, atol=1e-16)


def test_imaginary_symbol_needs_complex_coefficients() -> None:
    """The half-circle trick keeps Re(f) only; for z = iy the true f has Im(f) ≠ 0."""
    z = 1j * np.array([0.1, 0.3])
    c = etdrk4_coefficients(z, 1.0)
    assert np.all(np.abs(c.f1.imag) > 1e-3)
    assert np.abs(c.f1.real - c.f1).min() > 1e-3  # what the half-circle variant would return


def test_rejects_non_positive_step() -> None:
    with pytest.raises(ValueError, match="step size h"):
        etdrk4_coefficients(np.ones(3), 0.0)
