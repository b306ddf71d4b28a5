"""Sobol indices of the Ishigami function from PCE coefficients (Sudret 2008)."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce

A, B = 7.0, 0.1
FAMILIES = ["legendre"] * 3


def ishigami(xi: np.ndarray) -> np.ndarray:
    """f = sin x1 + a sin² x2 + b x3⁴ sin x1, x_i = π ξ_i ~ U[-π, π]; ``xi (n, 3)`` -> ``(n,)``."""
    x = np.pi * xi
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_indices() -> tuple[np.ndarray, np.ndarray, float]:
    """Closed-form first-order and total indices and variance of the Ishigami function."""
    v1 = 0.5 * (1 + B * np.pi**4 / 5) ** 2
    v2 = A**2 / 8
    v13 = B**2 * np.pi**8 * (1 / 18 - 1 / 50)
    variance = v1 + v2 + v13
    first = np.array([v1, v2, 0.0]) / variance
    total = np.array([v1 + v13, v2, v13]) / variance
    return first, total, variance


def _check(pc: pce.PolynomialChaos, tol: float) -> None:
    first, total, variance = ishigami_indices()
    indices = pc.sobol()
    assert indices["first"].shape == (3,) and indices["total"].shape == (3,)
    np.testing.assert_allclose(indices["first"], first, atol=tol)
    np.testing.assert_allclose(indices["total"], total, atol=tol)
    assert abs(float(pc.var()) - variance) / variance < 10 * tol


def test_ishigami_sobol_by_projection() -> None:
    order = 10
    rule = pce.gauss_rule(FAMILIES, n=order + 1)
    _check(pce.project(ishigami(rule.nodes), rule, pce.total_degree(FAMILIES, order)), 1e-3)


def test_ishigami_sobol_by_regression() -> None:
    order = 10
    basis = pce.total_degree(FAMILIES, order)
    xi = np.random.default_rng(7).uniform(-1, 1, size=(6 * len(basis), 3))
    _check(pce.regress(xi, ishigami(xi), basis), 1e-3)


def test_low_order_misses_the_target() -> None:
    """The test above can fail: at P = 4 the indices are off by more than 1e-3."""
    rule = pce.gauss_rule(FAMILIES, n=5)
    with pytest.raises(AssertionError):
        _check(pce.project(ishigami(rule.nodes), rule, pce.total_degree(FAMILIES, 4)), 1e-3)


def test_sobol_of_an_additive_field() -> None:
    """f = ψ_1(ξ_1) + 2 ψ_1(ξ_2) ψ_1(ξ_3): S = (1/5, 0, 0), S^T = (1/5, 4/5, 4/5).

    A constant field entry gets NaN indices.
    """
    basis = pce.total_degree(FAMILIES, 2)
    coefficients = np.zeros((len(basis), 2))
    rows = {tuple(a): i for i, a in enumerate(basis.multi_indices)}
    coefficients[rows[(1, 0, 0)], 0] = 1.0
    coefficients[rows[(0, 1, 1)], 0] = 2.0
    coefficients[0, 1] = 3.0  # a constant field entry
    indices = pce.PolynomialChaos(coefficients, basis).sobol()
    np.testing.assert_allclose(indices["first"][:, 0], [0.2, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(indices["total"][:, 0], [0.2, 0.8, 0.8], atol=1e-15)
    assert np.all(np.isnan(indices["first"][:, 1])) and np.all(np.isnan(indices["total"][:, 1]))
