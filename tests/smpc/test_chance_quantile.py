"""Back-off κ: gaussian/cantelli formulas, the PCE quantile against exact quantiles, gradients."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from pinnpce import pce
from pinnpce.smpc.control.chance_quantile import (
    _stratified_quantile,
    chance_backoff,
    pce_backoff,
    pce_quantile,
    quantile_rule,
    standard_kappa,
)
from pinnpce.smpc.control.problem import ChanceConstraints
from pinnpce.smpc.estimation.xi_posterior import (
    PosteriorSettings,
    prior_posterior,
    update_posterior,
)

SWEEP = [0.01, 0.05, 0.1, 0.2]
BASIS3 = pce.total_degree(["legendre"], 3)


@pytest.fixture(scope="module")
def uniform_rule():
    return quantile_rule("legendre", BASIS3)


def legendre_dev(linear: float, quadratic: float) -> np.ndarray:
    """Deviation coefficients (ψ_1, ψ_2, ψ_3) of linear·ξ + quadratic·ξ² (mean dropped)."""
    # ξ = ψ_1/√3, ξ² = 1/3 + (2/(3√5)) ψ_2
    return np.array([linear / np.sqrt(3), quadratic * 2 / (3 * np.sqrt(5)), 0.0])


def test_standard_kappa() -> None:
    delta = np.array(SWEEP)
    np.testing.assert_allclose(standard_kappa("gaussian", delta), norm.ppf(1 - delta))
    np.testing.assert_allclose(standard_kappa("cantelli", delta), np.sqrt((1 - delta) / delta))
    with pytest.raises(ValueError, match="smpc.chance.quantile: unknown quantile 'student'"):
        standard_kappa("student", delta)
    with pytest.raises(ValueError, match="delta"):
        standard_kappa("gaussian", np.array([0.0, 0.1]))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_affine_in_uniform_xi_quantile_is_linear_in_delta(uniform_rule, sign: float) -> None:
    dev = np.zeros((1, 3, len(SWEEP)))
    dev[0, 0, :] = sign * 0.7                          # C z = μ + 0.7 ψ_1: uniform, σ = 0.7
    backoff = chance_backoff("pce", SWEEP, dev, uniform_rule)
    np.testing.assert_allclose(backoff.kappa[0], np.sqrt(3) * (1 - 2 * np.array(SWEEP)),
                               rtol=1e-13)
    np.testing.assert_allclose(backoff.margin[0], 0.7 * np.sqrt(3) * (1 - 2 * np.array(SWEEP)),
                               rtol=1e-13)


@pytest.mark.parametrize("delta", [0.01, 0.1, 0.3, 0.7])
def test_monotone_polynomial_quantile_inverts_at_the_xi_quantile(uniform_rule, delta) -> None:
    for linear, quadratic in [(1.0, 0.3), (-1.0, 0.45)]:      # increasing / decreasing on [-1, 1]
        q, gradient = pce_quantile(legendre_dev(linear, quadratic), delta, uniform_rule)
        xi = 2 * (1 - delta) - 1 if linear > 0 else 2 * delta - 1
        exact = linear * xi + quadratic * xi**2 - quadratic / 3       # minus the mean
        assert q == pytest.approx(exact, abs=1e-14)
        np.testing.assert_allclose(gradient, BASIS3.evaluate(np.array([[xi]]))[0, 1:], atol=1e-14)


def test_non_monotone_quantile_matches_the_exact_cdf(uniform_rule) -> None:
    n = uniform_rule.n_points
    for delta in SWEEP:
        q, _ = pce_quantile(legendre_dev(0.0, 1.0), delta, uniform_rule)   # ξ² − 1/3
        xi_sq = q + 1 / 3
        probability = np.sqrt(xi_sq)                     # P[ξ² <= s] = √s under U[-1, 1]
        assert abs(probability - (1 - delta)) <= 1.0 / n
    q, _ = pce_quantile(legendre_dev(0.3, 1.0), 0.1, uniform_rule)   # ξ² + 0.3ξ: two pieces
    level = q + 1 / 3
    roots = np.roots([1.0, 0.3, -level])
    inside = np.clip(np.sort(roots.real), -1, 1)
    assert abs((inside[1] - inside[0]) / 2 - 0.9) <= 1.0 / n


def test_stratified_path_agrees_with_the_exact_monotone_path(uniform_rule) -> None:
    dev = np.stack([legendre_dev(1.0, 0.3), legendre_dev(-0.8, 0.2), legendre_dev(0.5, -0.1)])
    risk = np.array([0.05, 0.1, 0.2])
    exact, _ = pce_quantile(dev, risk, uniform_rule)
    sampled, _ = _stratified_quantile(dev, risk, uniform_rule)
    np.testing.assert_allclose(sampled, exact, atol=1e-6)         # O(1/n²) for smooth rows


def test_gaussian_expansion_pce_equals_gaussian() -> None:
    basis = pce.total_degree(["hermite"], 2)
    rule = quantile_rule("hermite", basis)
    dev = np.zeros((1, 2, len(SWEEP)))
    dev[0, 0] = 0.25
    backoff = chance_backoff("pce", SWEEP, dev, rule)
    np.testing.assert_allclose(backoff.kappa[0], norm.ppf(1 - np.array(SWEEP)), rtol=1e-12)


def test_pce_quantile_under_the_posterior_measure() -> None:
    # Hermite prior, linear model: the posterior is N(m, s²); its φ_1 = (ξ − m)/s is standard
    model = np.array([[0.1, -0.2, 0.3], [1.0, 0.5, -0.7], [0.0, 0.0, 0.0]])
    post = prior_posterior(PosteriorSettings(noise_std=0.05, n_nodes=5, prior="hermite", order=2))
    post = update_posterior(post, np.array([0.6, 0.15, -0.4]), model)
    rule = quantile_rule(post, post.basis)
    dev = np.zeros((1, 2, len(SWEEP)))
    dev[0, 0] = 1.0
    backoff = chance_backoff("pce", SWEEP, dev, rule)
    np.testing.assert_allclose(backoff.kappa[0], norm.ppf(1 - np.array(SWEEP)), rtol=2e-5)


def test_quantile_gradient_matches_finite_differences(uniform_rule) -> None:
    for dev in (legendre_dev(1.0, 0.3), legendre_dev(0.2, 1.0)):     # monotone, non-monotone
        q, gradient = pce_quantile(dev, 0.1, uniform_rule)
        for k in range(3):
            step = np.zeros(3)
            step[k] = 1e-7
            up, _ = pce_quantile(dev + step, 0.1, uniform_rule)
            down, _ = pce_quantile(dev - step, 0.1, uniform_rule)
            assert (up - down) / 2e-7 == pytest.approx(gradient[k], abs=1e-6)


def test_backoff_plugs_into_the_tightening_and_meets_the_risk_level(uniform_rule) -> None:
    rng = np.random.default_rng(0)
    dev = np.zeros((1, 3, 1))
    dev[0, :, 0] = legendre_dev(1.0, 0.2)
    xi = rng.uniform(-1, 1, 200_000)
    samples = BASIS3.evaluate(xi[:, None])[:, 1:] @ dev[0, :, 0]
    violations = {}
    for kind in ("gaussian", "cantelli", "pce"):
        backoff = chance_backoff(kind, 0.1, dev, uniform_rule)
        violations[kind] = np.mean(samples > backoff.margin[0, 0])
    assert violations["pce"] == pytest.approx(0.1, abs=0.004)
    assert violations["gaussian"] > 0.12                  # the under-coverage of issue 12
    assert violations["cantelli"] < 0.01
    # gaussian/cantelli margins and gradients equal ChanceConstraints.evaluate's
    constraint = ChanceConstraints(np.eye(1), np.array([1.0]), np.array([0.1]))
    g, _, d_dev = constraint.evaluate(np.zeros((1, 1)), dev)
    gaussian = chance_backoff("gaussian", 0.1, dev)
    np.testing.assert_allclose(gaussian.margin, g + 1.0, rtol=1e-14)
    np.testing.assert_allclose(gaussian.d_margin, d_dev, rtol=1e-14)


def test_zero_spread_rows_have_zero_backoff(uniform_rule) -> None:
    backoff = chance_backoff("pce", 0.05, np.zeros((2, 3, 1)), uniform_rule)
    np.testing.assert_array_equal(backoff.kappa, 0.0)
    np.testing.assert_array_equal(backoff.margin, 0.0)


def test_bad_input_is_refused(uniform_rule) -> None:
    with pytest.raises(ValueError, match="smpc.chance.quantile: unknown quantile 'normal'"):
        chance_backoff("normal", 0.1, np.zeros((1, 3, 1)), uniform_rule)
    with pytest.raises(ValueError, match="rule: quantile 'pce' needs"):
        chance_backoff("pce", 0.1, np.zeros((1, 3, 1)))
    with pytest.raises(ValueError, match="delta: the stratified rule"):
        pce_quantile(np.ones(3), 1e-5, uniform_rule)
    with pytest.raises(ValueError, match="row_dev: expected"):
        pce_quantile(np.ones(2), 0.1, uniform_rule)
    with pytest.raises(ValueError, match="measure: 1 family for an M = 2 basis; give one family"):
        quantile_rule("legendre", pce.total_degree(["legendre", "legendre"], 2))
    with pytest.raises(ValueError, match="measure"):
        quantile_rule(3.0, BASIS3)


def _assert_same_backoff(fast, reference) -> None:  # noqa: ANN001
    for name in ("kappa", "margin", "d_margin"):
        a, b = getattr(fast, name), getattr(reference, name)
        assert a.shape == b.shape and np.array_equal(a, b), name


def test_pce_backoff_is_bitwise_chance_backoff(uniform_rule) -> None:
    """The checked-risk route gives chance_backoff's numbers bit for bit: every row
    certified monotone (either sign), one row that is not (the stratified rows), a zero row."""
    rng = np.random.default_rng(3)
    risk = np.array([0.05, 0.2])
    dev = rng.normal(size=(6, 3, 2)) * np.array([1.0, 0.05, 0.01])[None, :, None]
    dev[:, 0, 1] *= -1.0                                 # decreasing rows in the second column
    _assert_same_backoff(pce_backoff(dev, risk, uniform_rule),
                         chance_backoff("pce", risk, dev, uniform_rule))
    dev[2, :, 0] = legendre_dev(0.0, 1.0)                # ξ²: not monotone on [−1, 1]
    dev[4, :, 1] = 0.0
    _assert_same_backoff(pce_backoff(dev, risk, uniform_rule),
                         chance_backoff("pce", risk, dev, uniform_rule))


def test_pce_backoff_refuses_what_chance_backoff_refuses(uniform_rule) -> None:
    dev = np.ones((2, 3, 1))
    with pytest.raises(ValueError, match="resolves risk levels"):
        pce_backoff(dev, np.array([1e-6]), uniform_rule)
    with pytest.raises(ValueError, match="non-finite"):
        pce_backoff(np.full((2, 3, 1), np.nan), np.array([0.1]), uniform_rule)
    with pytest.raises(ValueError, match="n_dev=3"):
        pce_backoff(np.ones((2, 4, 1)), np.array([0.1]), uniform_rule)
