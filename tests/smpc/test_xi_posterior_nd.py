"""Online learning of M = 2 parameters: closed forms, the joint rule against the marginal
tensor rule, identification, robustness and the one-line refusals."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.smpc.estimation.posterior_maps import posterior_moments
from pinnpce.smpc.estimation.xi_posterior import (
    PosteriorSettings,
    prior_posterior,
    update_posterior,
)
from pinnpce.smpc.estimation.xi_posterior_nd import (
    TensorPosteriorSettings,
    TensorXiPosterior,
    parameter_metrics,
    rule_moment_errors,
)


def model_rows(settings: TensorPosteriorSettings, f) -> np.ndarray:
    """(N_m, n_y) prior-basis coefficients of the polynomial model f (exact projection)."""
    rule = pce.gauss_rule(list(settings.priors), 8)
    psi = settings.model_basis.evaluate(rule.nodes)
    return (rule.weights[:, None] * psi).T @ f(rule.nodes)


def ridge(x: np.ndarray) -> np.ndarray:
    """A model that learns ξ_1 + ξ_2 well and ξ_1 − ξ_2 poorly: a correlated posterior."""
    return np.stack([x[:, 0] + x[:, 1] + 0.3 * x[:, 0] ** 2, 0.2 * (x[:, 0] - x[:, 1])], axis=1)


def learned(settings: TensorPosteriorSettings, f, truth: np.ndarray, n: int, seed: int = 1
            ) -> TensorXiPosterior:
    rows = model_rows(settings, f)
    rng = np.random.default_rng(seed)
    post = prior_posterior(settings)
    for _ in range(n):
        y = f(truth[None])[0] + settings.noise_std * rng.standard_normal(rows.shape[1])
        post = update_posterior(post, y, rows)
    return post


def test_prior_posterior_is_the_tensor_gauss_rule() -> None:
    settings = TensorPosteriorSettings(noise_std=0.01, priors=("legendre", "legendre"),
                                       n_nodes=5, order=3)
    post = prior_posterior(settings)
    assert isinstance(post, TensorXiPosterior)
    reference = pce.gauss_rule(["legendre", "legendre"], 5)
    order = np.lexsort(post.rule.nodes.T[::-1])
    ref_order = np.lexsort(reference.nodes.T[::-1])
    np.testing.assert_allclose(post.rule.nodes[order], reference.nodes[ref_order], atol=1e-12)
    np.testing.assert_allclose(post.rule.weights[order], reference.weights[ref_order],
                               rtol=1e-10)
    np.testing.assert_allclose(post.std, 1.0 / np.sqrt(3.0), rtol=1e-10)
    assert abs(post.correlation) < 1e-12


def test_linear_gaussian_posterior_matches_its_closed_form() -> None:
    """Hermite priors, a linear model y = H ξ + noise: the posterior is N(m, C) exactly,
    C = (I + HᵀH/σ²)⁻¹, m = C Hᵀ Σ y_j / σ²."""
    sigma = 0.05
    h = np.array([[1.0, 0.8], [0.3, -0.2]])
    settings = TensorPosteriorSettings(noise_std=sigma, priors=("hermite", "hermite"),
                                       n_nodes=4, order=2)
    truth = np.array([0.4, -0.7])
    f = lambda x: x @ h.T  # noqa: E731
    rows = model_rows(settings, f)
    rng = np.random.default_rng(3)
    ys = f(truth[None]) + sigma * rng.standard_normal((25, 2))
    post = update_posterior(prior_posterior(settings), ys, rows)
    precision = np.eye(2) + 25 * h.T @ h / sigma**2
    cov = np.linalg.inv(precision)
    mean = cov @ h.T @ ys.sum(axis=0) / sigma**2
    np.testing.assert_allclose(post.mean, mean, atol=1e-6 * np.sqrt(np.diag(cov)).max())
    np.testing.assert_allclose(post.covariance, cov, rtol=1e-5, atol=1e-12)
    # the joint rule carries the posterior's covariance; the marginal tensor rule has none
    joint = rule_moment_errors(post, post.rule)
    marginal = rule_moment_errors(post, post.marginal_rule())
    assert joint["covariance_rel_error"] < 1e-10
    assert marginal["correlation_error"] == pytest.approx(abs(post.correlation), abs=1e-10)
    assert abs(post.correlation) > 0.5


def test_correlated_posterior_concentrates_and_the_joint_rule_keeps_its_correlation() -> None:
    settings = TensorPosteriorSettings(noise_std=0.02, priors=("legendre", "legendre"),
                                       n_nodes=5, order=3)
    truth = np.array([0.3, -0.2])
    post = learned(settings, ridge, truth, 40)
    assert post.n_fallbacks == 0 and post.last_event == "updated"
    assert np.all(np.abs(post.mean - truth) <= 3.0 * post.std)
    assert np.all(post.std < 0.02)
    assert post.correlation < -0.9
    assert post.ess >= settings.min_ess
    joint = rule_moment_errors(post, post.rule)
    marginal = rule_moment_errors(post, post.marginal_rule())
    assert joint["covariance_rel_error"] < 1e-8 and joint["correlation_error"] < 1e-8
    assert marginal["covariance_rel_error"] > 0.5 and marginal["correlation_error"] > 0.9
    # the moment map of the joint rule reproduces the posterior mean and covariance of ξ
    moments = posterior_moments(post)
    z = post.rule.nodes[None]                                   # (1, N_s, 2): the state ξ
    dev = moments.deviations(z)[0]
    np.testing.assert_allclose(moments.mean(z)[0], post.mean, atol=1e-12)
    np.testing.assert_allclose(dev.T @ dev, post.covariance, rtol=1e-8)


def test_batch_update_equals_one_at_a_time() -> None:
    settings = TensorPosteriorSettings(noise_std=0.05, priors=("legendre", "legendre"),
                                       n_nodes=4, order=2)
    rows = model_rows(settings, ridge)
    rng = np.random.default_rng(0)
    ys = ridge(np.array([[0.1, 0.5]])) + 0.05 * rng.standard_normal((6, 2))
    one = prior_posterior(settings)
    for y in ys:
        one = update_posterior(one, y, rows)
    batch = update_posterior(prior_posterior(settings), ys, rows)
    np.testing.assert_allclose(one.statistics.quadratic, batch.statistics.quadratic, rtol=1e-12)
    np.testing.assert_allclose(one.mean, batch.mean, atol=1e-10)


def test_unidentified_parameter_is_reported_as_such() -> None:
    """Sensors that see ξ_1 only: ξ_1 identified (std <= 0.1 prior std), ξ_2 not."""
    settings = TensorPosteriorSettings(noise_std=0.02, priors=("legendre", "legendre"),
                                       n_nodes=4, order=2)
    f = lambda x: np.stack([x[:, 0], 0.5 * x[:, 0] ** 2], axis=1)  # noqa: E731
    truths = np.array([[0.2, 0.5], [-0.6, -0.3], [0.7, 0.1]])
    posts = [learned(settings, f, t, 10, seed=i) for i, t in enumerate(truths)]
    metrics = parameter_metrics(posts, truths)
    assert metrics["xi_1_identified"] == 1.0 and metrics["xi_2_identified"] == 0.0
    assert metrics["xi_2_std_ratio_max"] == pytest.approx(1.0, abs=1e-6)
    assert metrics["xi_1_coverage_2sigma"] == 1.0


def test_non_finite_measurement_is_skipped() -> None:
    settings = TensorPosteriorSettings(noise_std=0.05, priors=("legendre", "legendre"),
                                       n_nodes=3, order=2)
    prior = prior_posterior(settings)
    after = update_posterior(prior, np.array([np.nan, 1.0]), model_rows(settings, ridge))
    assert after.n_skipped == 1 and after.last_event.startswith("skipped")
    np.testing.assert_array_equal(after.mean, prior.mean)


def test_refusals_are_one_line() -> None:
    with pytest.raises(ValueError, match=r"^priors: .*M = 3.*not implemented"):
        TensorPosteriorSettings(noise_std=0.1, priors=("legendre",) * 3, n_nodes=3, order=2)
    with pytest.raises(ValueError, match=r"^prior: .*M = 1.*M = 2"):
        PosteriorSettings(noise_std=0.1, prior=["legendre", "legendre"], n_nodes=3, order=2)
    with pytest.raises(ValueError, match=r"^model_indices: "):
        TensorPosteriorSettings(noise_std=0.1, priors=("legendre", "legendre"), n_nodes=3,
                                order=2, model_indices=np.array([[1, 0], [0, 0]]))


def test_smpc_stage_takes_at_most_two_parameters() -> None:
    from pinnpce.config import stage_takes, xi_stage_reason

    assert stage_takes("smpc", 1) and stage_takes("smpc", 2) and not stage_takes("smpc", 3)
    assert not stage_takes("baseline", 2) and stage_takes("baseline", 1)
    assert "M = 2" in xi_stage_reason("smpc") and "tensor grid" in xi_stage_reason("smpc")


def test_wide_correlated_posterior_takes_the_conditional_rule_inside_the_box() -> None:
    """Few noisy measurements of a ridge near a corner: the whitened nodes would leave
    [−1, 1]², the conditional rule stays inside and, with its orthonormalised basis, the
    moment map reproduces the posterior's mean and covariance of ξ."""
    settings = TensorPosteriorSettings(noise_std=0.3, priors=("legendre", "legendre"),
                                       n_nodes=5, order=3)
    post = learned(settings, ridge, np.array([0.9, 0.8]), 3)
    assert post.rule_kind == "conditional" and post.basis_transform is not None
    assert np.all(np.abs(post.rule.nodes) <= 1.0)
    assert post.rule.weights.sum() == pytest.approx(1.0, rel=1e-12)
    moments = posterior_moments(post)
    z = post.rule.nodes[None]
    dev = moments.deviations(z)[0]
    np.testing.assert_allclose(moments.mean(z)[0], post.mean, atol=1e-4)
    np.testing.assert_allclose(dev.T @ dev, post.covariance, rtol=1e-3, atol=1e-5)
    # the rule's own weights see the basis orthonormal
    phi = post.moment_basis(post.rule.nodes)
    np.testing.assert_allclose((post.rule.weights[:, None] * phi).T @ phi, np.eye(phi.shape[1]),
                               atol=1e-10)
    assert rule_moment_errors(post, post.rule)["covariance_rel_error"] < 1e-3
    assert rule_moment_errors(post, post.marginal_rule())["correlation_error"] > 0.05
