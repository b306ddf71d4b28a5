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


@pytest.mark.parametrize("families", [["legendre"], ["hermite"], ["legendre"] * 3,
                                      ["hermite", "legendre", "hermite"],
                                      ["jacobi(alpha=1.0,beta=3.0)"] * 2,
                                      ["laguerre(shape=2.0)", "legendre"]])
@pytest.mark.parametrize("constant", [1.0, -3.7, 1e5, 1e-150])
def test_sobol_of_a_projected_constant_is_nan(families, constant) -> None:
    """Projection leaves round-off c_α ~ ε c (Var ~ 1e-30 c²), not a zero variance: below
    the floor 1e-28 c_0² the indices are NaN, in 1-D and M-D, as documented."""
    order = 5
    rule = pce.gauss_rule(families, n=order + 2)
    pc = pce.project(np.full((rule.n_nodes, 2), constant), rule, pce.total_degree(families, order))
    assert np.all(pc.var() <= 1e-28 * constant**2)
    indices = pc.sobol()
    assert indices["first"].shape == (len(families), 2)
    assert np.all(np.isnan(indices["first"])) and np.all(np.isnan(indices["total"]))


@pytest.mark.parametrize(("families", "n_nodes", "order"), [(["legendre"], 5, 3),
                                                           (["legendre"] * 3, 4, 3)])
def test_the_reported_constants_have_a_round_off_variance_and_nan_indices(families, n_nodes,
                                                                          order) -> None:
    """The cases of the report: 1-D gave S = 1.0, 3-D gave noise like [0.33, 0.32, 0.35]."""
    rule = pce.gauss_rule(families, n=n_nodes)
    pc = pce.project(np.ones(rule.n_nodes), rule, pce.total_degree(families, order))
    assert 0 < pc.var() < 1e-28
    assert np.all(np.isnan(pc.sobol()["first"])) and np.all(np.isnan(pc.sobol()["total"]))


def test_sobol_floor_is_relative_to_the_mean_and_keeps_small_real_variances() -> None:
    """f = c_0 + c_1 ψ_1(ξ_1) + c_2 ψ_1(ξ_2): defined as soon as Var > 1e-28 c_0²."""
    basis = pce.total_degree(["legendre"] * 2, 1)
    coefficients = np.array([[1.0, 1.0, 0.0, 1e-30],
                             [1e-13, 3e-15, 0.0, 1e-140],
                             [0.0, 4e-15, 1e-150, 0.0]])  # (N_P=3, F=4)
    indices = pce.PolynomialChaos(coefficients, basis).sobol()
    # field point 0: Var = 1e-26 > 1e-28 -> S = (1, 0); 1: Var = 2.5e-29 < 1e-28 -> NaN;
    # 2: c_0 = 0, Var = 1e-300 > 1e-28 · tiny -> (0, 1); 3: Var = 1e-280 < 1e-88 -> NaN
    np.testing.assert_allclose(indices["first"][:, 0], [1.0, 0.0], rtol=1e-15)
    assert np.all(np.isnan(indices["first"][:, 1]))
    np.testing.assert_allclose(indices["first"][:, 2], [0.0, 1.0], rtol=1e-15)
    assert np.all(np.isnan(indices["total"][:, 3]))
