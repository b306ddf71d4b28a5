"""The PCE quantile and the moments of an M = 2 expansion (prior and posterior measures)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from pinnpce import pce
from pinnpce.smpc.control.chance_quantile import (
    MultiQuantileRule,
    QuantileRule,
    chance_backoff,
    pce_quantile,
    quantile_rule,
)
from pinnpce.smpc.estimation.xi_posterior import prior_posterior, update_posterior
from pinnpce.smpc.estimation.xi_posterior_nd import TensorPosteriorSettings
from pinnpce.smpc.prediction.moments import PCEMoments

BASIS = pce.total_degree(["legendre", "legendre"], 3)


def test_m1_rule_from_a_one_family_list_is_the_m1_rule() -> None:
    basis = pce.total_degree(["legendre"], 3)
    a, b = quantile_rule(["legendre"], basis), quantile_rule("legendre", basis)
    assert isinstance(a, QuantileRule)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.bernstein, b.bernstein)


def test_prior_quantile_of_a_two_dimensional_expansion_matches_monte_carlo() -> None:
    rng = np.random.default_rng(0)
    rows = rng.standard_normal((3, len(BASIS) - 1))
    rule = quantile_rule(["legendre", "legendre"], BASIS)
    assert isinstance(rule, MultiQuantileRule) and rule.n_points == 4096
    draws = rng.uniform(-1.0, 1.0, (400_000, 2))
    values = rows @ np.delete(BASIS.evaluate(draws), BASIS.zero_index, axis=1).T
    for delta in (0.05, 0.2):
        q, grad = pce_quantile(rows, delta, rule)
        # the probability level q reaches, by Monte Carlo: within the rule's O(1/n_1) error
        level = np.mean(values <= q[:, None], axis=1)
        np.testing.assert_allclose(level, 1.0 - delta, atol=0.01)
        assert grad.shape == rows.shape
    # the gradient is exact on a piece: q(d + h e) − q(d) = h ∂q/∂d_e for small h
    q0, g0 = pce_quantile(rows[0], 0.1, rule)
    step = np.zeros_like(rows[0])
    step[2] = 1e-7
    q1, _ = pce_quantile(rows[0] + step, 0.1, rule)
    assert (q1 - q0) / 1e-7 == pytest.approx(g0[2], rel=1e-4, abs=1e-9)


def test_moments_of_a_two_dimensional_expansion_are_exact_for_polynomials() -> None:
    rule = pce.gauss_rule(["legendre", "legendre"], 4)
    moments = PCEMoments(rule.nodes, rule.weights, BASIS.multi_indices, ["legendre", "legendre"])
    x = rule.nodes
    z = np.stack([x[:, 0] * x[:, 1], x[:, 0] ** 2 + 0.5 * x[:, 1]], axis=1)[None]  # (1, 16, 2)
    # E[ξ1 ξ2] = 0, Var = 1/9; E[ξ1² + ξ2/2] = 1/3, Var = 4/45 + 1/12
    np.testing.assert_allclose(moments.mean(z)[0], [0.0, 1.0 / 3.0], atol=1e-14)
    dev = moments.deviations(z)[0]
    np.testing.assert_allclose(np.sum(dev**2, axis=0), [1.0 / 9.0, 4.0 / 45.0 + 1.0 / 12.0],
                               rtol=1e-12)


def test_posterior_quantile_of_a_gaussian_posterior_is_the_normal_quantile() -> None:
    """Hermite priors and a linear model: the posterior is Gaussian; a row linear in the
    whitened η has the quantile Φ⁻¹(1 − δ) ‖d‖ (its std)."""
    sigma = 0.05
    h = np.array([[1.0, 0.8], [0.3, -0.2]])
    settings = TensorPosteriorSettings(noise_std=sigma, priors=("hermite", "hermite"),
                                       n_nodes=4, order=2)
    rule8 = pce.gauss_rule(list(settings.priors), 8)
    psi = settings.model_basis.evaluate(rule8.nodes)
    rows = (rule8.weights[:, None] * psi).T @ (rule8.nodes @ h.T)
    ys = np.array([[0.4, -0.7]]) @ h.T + sigma * np.random.default_rng(3).standard_normal((25, 2))
    post = update_posterior(prior_posterior(settings), ys, rows)
    assert post.rule_kind == "whitened" and post.correlation < -0.5
    rule = quantile_rule(post, post.basis)
    assert isinstance(rule, MultiQuantileRule)
    linear = [i for i, a in enumerate(np.delete(post.basis.multi_indices, 0, axis=0))
              if a.sum() == 1]
    d = np.zeros((1, len(post.basis) - 1, 1))
    d[0, linear, 0] = [0.6, -0.8]
    back = chance_backoff("pce", 0.1, d, rule)
    assert back.kappa[0, 0] == pytest.approx(norm.ppf(0.9), abs=0.02)
