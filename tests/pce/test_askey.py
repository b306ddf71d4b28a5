"""Jacobi (Beta) and Laguerre (Gamma) families against scipy and closed-form moments."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import special, stats

from pinnpce import pce

JACOBI = [(0.0, 0.0), (1.0, 2.0), (-0.5, -0.5), (-0.9, 3.7), (2.5, 0.3)]
SHAPES = [0.5, 1.0, 2.0, 7.3]


@pytest.mark.parametrize(("alpha", "beta"), JACOBI)
@pytest.mark.parametrize("n", [1, 2, 5, 12, 30])
def test_gauss_jacobi_matches_scipy_roots_jacobi(alpha, beta, n) -> None:
    nodes, weights = pce.gauss_rule_1d(pce.jacobi_family(alpha, beta), n)
    ref_nodes, ref_weights = special.roots_jacobi(n, alpha, beta)
    np.testing.assert_allclose(nodes, ref_nodes, rtol=0, atol=2e-15)
    np.testing.assert_allclose(weights, ref_weights / ref_weights.sum(), rtol=5e-12)
    assert abs(weights.sum() - 1.0) < 1e-14


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("n", [1, 2, 5, 12, 30])
def test_gauss_laguerre_matches_scipy_roots_genlaguerre(shape, n) -> None:
    nodes, weights = pce.gauss_rule_1d(pce.laguerre_family(shape), n)
    ref_nodes, ref_weights = special.roots_genlaguerre(n, shape - 1.0)
    np.testing.assert_allclose(nodes, ref_nodes, rtol=2e-14)
    np.testing.assert_allclose(weights, ref_weights / ref_weights.sum(), rtol=1e-13)


def test_jacobi_with_zero_exponents_is_legendre() -> None:
    for n in (3, 8):
        np.testing.assert_allclose(pce.gauss_rule_1d("jacobi(alpha=0,beta=0)", n),
                                   pce.gauss_rule_1d("legendre", n), atol=1e-15)


@pytest.mark.parametrize("families", [
    ["jacobi(alpha=1.0,beta=2.0)"], ["jacobi(alpha=-0.5,beta=-0.5)"] * 2,
    ["laguerre(shape=1.0)"], ["laguerre(shape=3.5)"] * 2,
    ["jacobi(alpha=2.5,beta=0.3)", "laguerre(shape=0.5)", "hermite"],
], ids="-".join)
@pytest.mark.parametrize("order", [0, 1, 4, 8])
def test_gram_matrix_is_identity(families, order) -> None:
    rule = pce.gauss_rule(families, n=order + 2)
    basis = pce.total_degree(families, order)
    psi = basis.evaluate(rule.nodes)
    np.testing.assert_allclose(psi.T @ (rule.weights[:, None] * psi), np.eye(len(basis)),
                               rtol=0, atol=1e-11)


def _gauss_moments(family: str, n: int = 12) -> tuple[float, float, float]:
    """Mean, variance, third central moment of ξ by an n-point Gauss rule (exact for n >= 2)."""
    x, w = pce.gauss_rule_1d(family, n)
    mean = w @ x
    return float(mean), float(w @ (x - mean) ** 2), float(w @ (x - mean) ** 3)


@pytest.mark.parametrize(("alpha", "beta"), JACOBI)
def test_jacobi_moments_are_the_beta_moments(alpha, beta) -> None:
    """(1 + ξ)/2 ~ Beta(β + 1, α + 1): moments of ξ = 2B - 1 by Gauss vs scipy.stats.beta."""
    b = stats.beta(beta + 1.0, alpha + 1.0)
    mean, var, third = _gauss_moments(f"jacobi(alpha={alpha},beta={beta})")
    assert mean == pytest.approx(2 * b.mean() - 1, abs=1e-14)
    assert var == pytest.approx(4 * b.var(), rel=1e-13)
    assert third == pytest.approx(8 * float(b.stats(moments="s")) * b.std() ** 3, abs=1e-13)


@pytest.mark.parametrize("shape", SHAPES)
def test_laguerre_moments_are_the_gamma_moments(shape) -> None:
    mean, var, third = _gauss_moments(f"laguerre(shape={shape})")
    assert mean == pytest.approx(shape, rel=1e-14)
    assert var == pytest.approx(shape, rel=1e-13)
    assert third == pytest.approx(2 * shape, rel=1e-12)  # skewness 2/sqrt(k)


@pytest.mark.parametrize("family", ["jacobi(alpha=1.0,beta=2.0)", "jacobi(alpha=-0.5,beta=3.0)",
                                    "laguerre(shape=0.5)", "laguerre(shape=4.0)"])
def test_sampler_draws_from_the_measure(family) -> None:
    """Sample mean and variance within 5 standard errors of the Gauss (exact) moments."""
    fam = pce.get_family(family)
    xi = fam.sampler(np.random.default_rng(7), (200_000,))
    fam.check_support(xi)
    mean, var, _ = _gauss_moments(family)
    n = xi.size
    assert abs(xi.mean() - mean) < 5 * np.sqrt(var / n)
    fourth = float(pce.gauss_rule_1d(family, 12)[1] @ (pce.gauss_rule_1d(family, 12)[0] - mean)
                   ** 4)
    assert abs(xi.var() - var) < 5 * np.sqrt((fourth - var**2) / n)
    again = fam.sampler(np.random.default_rng(7), (200_000,))
    np.testing.assert_array_equal(xi, again)  # seeded


@pytest.mark.parametrize("family", ["legendre", "hermite", "jacobi(alpha=1.0,beta=2.0)",
                                    "laguerre(shape=0.5)", "laguerre(shape=4.0)"])
def test_quantile_inverts_the_cdf(family) -> None:
    """quantile(u) is the inverse CDF: scipy's CDF of ξ gives u back."""
    fam = pce.get_family(family)
    u = np.array([1e-9, 0.01, 0.3, 0.5, 0.77, 0.999])
    x = fam.quantile(u)
    cdf = {
        "legendre": lambda v: (v + 1) / 2,
        "hermite": stats.norm.cdf,
        "jacobi(alpha=1.0,beta=2.0)": lambda v: stats.beta.cdf((v + 1) / 2, 3.0, 2.0),
        "laguerre(shape=0.5)": lambda v: stats.gamma.cdf(v, 0.5),
        "laguerre(shape=4.0)": lambda v: stats.gamma.cdf(v, 4.0),
    }[family]
    np.testing.assert_allclose(cdf(x), u, rtol=1e-10, atol=1e-16)
    fam.check_support(x)


def test_laguerre_support_rejects_negative_xi() -> None:
    basis = pce.total_degree(["laguerre(shape=2.0)"], order=2)
    with pytest.raises(pce.PCEError, match=r"lie outside the support \[0, inf\] of family "
                                           r"'laguerre\(shape=2\.0\)'"):
        basis.evaluate(np.array([[1.0], [-0.5]]))


def test_projection_recovers_a_polynomial_in_askey_variables() -> None:
    families = ["jacobi(alpha=1.0,beta=2.0)", "laguerre(shape=3.0)"]
    rule = pce.gauss_rule(families, n=4)
    basis = pce.total_degree(families, order=3)
    truth = np.arange(1.0, len(basis) + 1.0)
    pc = pce.project(basis.evaluate(rule.nodes) @ truth, rule, basis)
    np.testing.assert_allclose(pc.coefficients, truth, rtol=1e-12, atol=1e-12)
    assert float(pc.mean()) == pytest.approx(1.0, rel=1e-13)
    assert float(pc.var()) == pytest.approx(float((truth[1:] ** 2).sum()), rel=1e-12)
