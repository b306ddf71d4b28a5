"""Online Bayesian learning of ξ: closed forms, exactness of the posterior rule, robustness."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.stats import truncnorm

from pinnpce import pce
from pinnpce.pce.discrete_measure import family_from_recurrence
from pinnpce.smpc.estimation.xi_posterior import (
    PosteriorSettings,
    posterior_summary,
    prior_posterior,
    update_posterior,
)

LEGENDRE = pce.get_family("legendre")
HERMITE = pce.get_family("hermite")


def linear_model(family: pce.OrthonormalFamily, offset: np.ndarray, slope: np.ndarray,
                 order: int = 1) -> np.ndarray:
    """A (order + 1, n_y) coefficients of m(ξ) = offset + slope ξ in the family's basis."""
    a, b = family.recurrence_coefficients(2)
    model = np.zeros((order + 1, offset.size))
    # ψ_1 = (ξ − a_0)/√b_1, so ξ = a_0 + √b_1 ψ_1
    model[0] = offset + slope * a[0]
    model[1] = slope * np.sqrt(b[1])
    return model


def measurements(model: np.ndarray, family: pce.OrthonormalFamily, xi: float, noise: float,
                 count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    psi = family.evaluate(np.array([xi]), model.shape[0] - 1)[0]
    return psi @ model + noise * rng.standard_normal((count, model.shape[1]))


@pytest.mark.parametrize("grid", ["adaptive", "prior"])
def test_prior_rule_is_gauss_legendre(grid: str) -> None:
    post = prior_posterior(PosteriorSettings(noise_std=0.1, n_nodes=5, order=3, grid=grid))
    nodes, weights = pce.gauss_rule_1d("legendre", 5)
    np.testing.assert_allclose(post.nodes, nodes, rtol=0, atol=1e-12)
    np.testing.assert_allclose(post.weights, weights, rtol=0, atol=1e-12)
    assert post.mean == pytest.approx(0.0, abs=1e-14)
    assert post.std == pytest.approx(1 / np.sqrt(3), rel=1e-13)
    assert post.n_updates == post.n_fallbacks == post.n_skipped == 0


def test_prior_rule_is_gauss_hermite() -> None:
    post = prior_posterior(PosteriorSettings(noise_std=0.1, n_nodes=5, prior="hermite", order=3))
    nodes, weights = pce.gauss_rule_1d("hermite", 5)
    np.testing.assert_allclose(post.nodes, nodes, rtol=0, atol=1e-12)
    np.testing.assert_allclose(post.weights, weights, rtol=0, atol=1e-12)


@pytest.mark.parametrize("mean_output", [1.0, 1e6])
def test_linear_model_gaussian_prior_gives_the_gaussian_posterior(mean_output: float) -> None:
    rng = np.random.default_rng(3)
    n_y, sigma = 8, 0.2
    # a large mean output never enters the statistics (only y − A_0 does)
    offset, slope = mean_output * rng.normal(size=n_y), rng.normal(size=n_y)
    model = linear_model(HERMITE, offset, slope, order=2)
    y = measurements(model, HERMITE, 0.7, sigma, count=5)
    post = prior_posterior(PosteriorSettings(noise_std=sigma, n_nodes=5, prior="hermite", order=2))
    for row in y:
        post = update_posterior(post, row, model)
    precision = 1.0 + y.shape[0] * np.sum(slope**2) / sigma**2
    mean = np.sum((y - offset) * slope) / sigma**2 / precision
    std = 1 / np.sqrt(precision)
    assert post.mean == pytest.approx(mean, rel=1e-11, abs=1e-13)
    assert post.std == pytest.approx(std, rel=1e-10)
    gauss_hermite, weights = pce.gauss_rule_1d("hermite", 5)
    np.testing.assert_allclose(post.nodes, mean + std * gauss_hermite, rtol=0, atol=1e-10 * std)
    np.testing.assert_allclose(post.weights, weights, atol=1e-10)
    assert post.n_updates == 5 and post.last_event == "updated"


def test_linear_model_uniform_prior_gives_the_truncated_normal_posterior() -> None:
    n_y, sigma = 4, 0.3
    offset, slope = np.zeros(n_y), np.full(n_y, 0.5)
    model = linear_model(LEGENDRE, offset, slope, order=3)
    y = measurements(model, LEGENDRE, 0.9, sigma, count=3, seed=11)
    post = prior_posterior(PosteriorSettings(noise_std=sigma, n_nodes=5, order=3))
    post = update_posterior(post, y, model)
    precision = y.shape[0] * np.sum(slope**2) / sigma**2
    loc, scale = np.sum(y * slope) / sigma**2 / precision, 1 / np.sqrt(precision)
    law = truncnorm((-1 - loc) / scale, (1 - loc) / scale, loc=loc, scale=scale)
    assert law.cdf(1.0) - law.cdf(0.9) > 0  # the truncation at 1 matters here
    assert (1 - loc) / scale < 3
    assert post.mean == pytest.approx(law.mean(), rel=1e-10)
    assert post.std == pytest.approx(law.std(), rel=1e-9)


def nonlinear_model(n_y: int = 16, seed: int = 5) -> np.ndarray:
    rng = np.random.default_rng(seed)
    model = np.zeros((4, n_y))
    model[0] = rng.normal(size=n_y)
    model[1] = 0.3 * rng.normal(size=n_y)
    model[2] = 0.1 * rng.normal(size=n_y)
    model[3] = 0.03 * rng.normal(size=n_y)
    return model


@pytest.mark.parametrize("grid", ["adaptive", "prior"])
def test_posterior_rule_is_exact_to_degree_2ns_minus_1_for_the_grid_measure(grid: str) -> None:
    model = nonlinear_model()
    y = measurements(model, LEGENDRE, -0.4, 0.5, count=2)
    post = prior_posterior(PosteriorSettings(noise_std=0.5, n_nodes=5, order=3, grid=grid))
    post = update_posterior(post, y, model)
    assert post.ess > 20
    for k in range(10):
        exact = np.sum(post.grid_weights * post.grid_nodes**k)
        rule = np.sum(post.weights * post.nodes**k)
        assert rule == pytest.approx(exact, rel=1e-11, abs=1e-13), k
    # beyond degree 2N_s − 1 the rule is no longer exact for this non-Gaussian posterior
    tenth = (np.sum(post.grid_weights * (post.grid_nodes - post.mean) ** 10),
             np.sum(post.weights * (post.nodes - post.mean) ** 10))
    assert abs(tenth[0] - tenth[1]) > 1e-9 * tenth[0]


def test_posterior_basis_is_orthonormal_and_works_with_pce_project() -> None:
    model = nonlinear_model()
    post = update_posterior(prior_posterior(PosteriorSettings(noise_std=0.5, n_nodes=5, order=3)),
                            measurements(model, LEGENDRE, 0.2, 0.5, count=3), model)
    psi = post.basis.evaluate(post.grid_nodes[:, None])               # (G, 4)
    gram = psi.T @ (post.grid_weights[:, None] * psi)
    np.testing.assert_allclose(gram, np.eye(4), atol=1e-11)
    values = post.nodes[:, None] ** np.arange(3)[None]                 # 1, ξ, ξ² at the nodes
    pc = pce.project(values, post.rule, post.basis)
    np.testing.assert_allclose(pc.mean(), [1.0, post.mean, post.mean**2 + post.std**2],
                               rtol=1e-12)


def test_adaptive_and_prior_grids_agree_while_the_prior_grid_resolves_the_posterior() -> None:
    model = nonlinear_model()
    y = measurements(model, LEGENDRE, 0.3, 0.6, count=2)
    posts = [update_posterior(prior_posterior(PosteriorSettings(0.6, 5, 3, grid=g)),
                              y, model)
             for g in ("adaptive", "prior")]
    assert posts[0].std < 0.2
    assert posts[0].mean == pytest.approx(posts[1].mean, rel=1e-9)
    assert posts[0].std == pytest.approx(posts[1].std, rel=1e-8)
    np.testing.assert_allclose(posts[0].nodes, posts[1].nodes, atol=1e-9)


def test_posterior_concentrates_on_the_true_xi() -> None:
    model = nonlinear_model(n_y=32)
    sigma, xi_true = 0.05, 0.37
    y = measurements(model, LEGENDRE, xi_true, sigma, count=60, seed=2)
    post = prior_posterior(PosteriorSettings(noise_std=sigma, n_nodes=5, order=3))
    stds = [post.std]
    for row in y:
        post = update_posterior(post, row, model)
        stds.append(post.std)
    checkpoints = np.array(stds)[[0, 1, 5, 20, 60]]
    assert np.all(np.diff(checkpoints) < 0)
    assert stds[-1] < 0.1 * stds[0]
    assert abs(post.mean - xi_true) < 4 * post.std
    assert post.n_fallbacks == 0 and post.n_updates == 60


def test_one_at_a_time_equals_the_batch_update_and_the_direct_likelihood() -> None:
    model = nonlinear_model(n_y=8)
    y = measurements(model, LEGENDRE, -0.6, 0.2, count=40, seed=4)
    settings = PosteriorSettings(noise_std=0.2, n_nodes=5, order=3)
    recursive = prior_posterior(settings)
    for row in y:
        recursive = update_posterior(recursive, row, model)
    batch = update_posterior(prior_posterior(settings), y, model)
    assert recursive.mean == pytest.approx(batch.mean, rel=1e-12)
    assert recursive.std == pytest.approx(batch.std, rel=1e-10)
    # the log density on the grid equals the direct sum of the Gaussian log-likelihoods
    psi = LEGENDRE.evaluate(recursive.grid_nodes, 3)                    # (G, 4)
    direct = -0.5 * np.sum((y[None] - (psi @ model)[:, None]) ** 2, axis=(1, 2)) / 0.2**2
    difference = recursive.log_density(recursive.grid_nodes) - direct
    assert np.ptp(difference) < 1e-8 * np.max(np.abs(direct))


def test_stable_under_many_updates() -> None:
    rng = np.random.default_rng(8)
    model = nonlinear_model(n_y=4)
    sigma, xi_true = 0.1, -0.2
    psi = LEGENDRE.evaluate(np.array([xi_true]), 3)[0]
    post = prior_posterior(PosteriorSettings(noise_std=sigma, n_nodes=5, order=3))
    for _ in range(1000):
        post = update_posterior(post, psi @ model + sigma * rng.standard_normal(4), model)
    h = 1e-6  # Fisher information from dm/dξ
    dm = (LEGENDRE.evaluate(np.array([xi_true + h]), 3) - LEGENDRE.evaluate(
        np.array([xi_true - h]), 3))[0] @ model / (2 * h)
    fisher_std = 1 / np.sqrt(1000 * np.sum(dm**2) / sigma**2)
    assert post.n_fallbacks == 0 and np.isfinite(post.mean)
    assert post.std == pytest.approx(fisher_std, rel=0.05)
    assert abs(post.mean - xi_true) < 4 * post.std


def test_nan_measurement_keeps_the_previous_posterior() -> None:
    model = nonlinear_model(n_y=6)
    y = measurements(model, LEGENDRE, 0.1, 0.3, count=3)
    settings = PosteriorSettings(noise_std=0.3, n_nodes=5, order=3)
    post = update_posterior(prior_posterior(settings), y[0], model)
    bad = y[1].copy()
    bad[2] = np.nan
    kept = update_posterior(post, bad, model)
    assert kept.mean == post.mean and kept.std == post.std
    assert kept.statistics is post.statistics
    assert (kept.n_skipped, kept.n_updates, kept.n_fallbacks) == (1, 2, 0)
    assert kept.last_event.startswith("skipped")
    mixed = update_posterior(post, np.stack([bad, y[2]]), model)       # one of two is used
    reference = update_posterior(post, y[2], model)
    assert mixed.mean == pytest.approx(reference.mean, rel=1e-13)
    assert (mixed.n_skipped, mixed.n_updates) == (1, 3)


def test_ess_fallback_keeps_the_previous_posterior_and_is_logged(caplog) -> None:
    model = nonlinear_model(n_y=64)
    sigma = 0.01
    y = measurements(model, LEGENDRE, 0.5, sigma, count=2)
    post = prior_posterior(PosteriorSettings(noise_std=sigma, n_nodes=5, order=3, grid="prior"))
    with caplog.at_level(logging.WARNING, logger="pinnpce.smpc.estimation.xi_posterior"):
        fallen = update_posterior(post, y[0], model)
    assert fallen.n_fallbacks == 1 and fallen.last_event.startswith("fallback: effective")
    assert fallen.mean == post.mean and fallen.statistics is post.statistics
    assert "falls back" in caplog.text
    adaptive = update_posterior(prior_posterior(PosteriorSettings(sigma, 5, 3)),
                                y[0], model)
    assert adaptive.n_fallbacks == 0 and adaptive.std < 0.01    # the adaptive grid resolves it


def test_non_finite_weights_fall_back() -> None:
    model = nonlinear_model(n_y=3)
    post = prior_posterior(PosteriorSettings(noise_std=1.0, n_nodes=5, order=3))
    fallen = update_posterior(post, np.full(3, 1e200), model)          # s overflows to inf
    assert fallen.n_fallbacks == 1 and fallen.last_event.startswith("fallback")
    recovered = update_posterior(fallen, measurements(model, LEGENDRE, 0.0, 1.0, 1)[0], model)
    assert recovered.n_fallbacks == 1 and recovered.last_event == "updated"


def test_very_concentrated_posterior_is_resolved() -> None:
    model = nonlinear_model(n_y=256)
    post = prior_posterior(PosteriorSettings(noise_std=1e-4, n_nodes=5, order=3))
    post = update_posterior(post, measurements(model, LEGENDRE, 0.61, 1e-4, 20), model)
    assert post.n_fallbacks == 0 and post.std < 1e-5
    assert abs(post.mean - 0.61) < 5 * post.std
    assert post.ess > 20


def test_hermite_prior_mass_far_out_is_still_found() -> None:
    offset, slope = np.zeros(2), np.ones(2)
    model = linear_model(HERMITE, offset, slope, order=1)
    post = prior_posterior(PosteriorSettings(noise_std=0.01, prior="hermite", order=1,
                                             n_nodes=3))
    post = update_posterior(post, np.full(2, 6.0), model)              # data at ξ ≈ 6 sd out
    assert post.mean == pytest.approx(6.0 / (1 + 2 / 1e-4) * 2 / 1e-4, rel=1e-9)


def test_custom_family_uses_the_prior_grid() -> None:
    a, b = LEGENDRE.recurrence_coefficients(256)
    custom = family_from_recurrence(a, b, "my_uniform", "U[-1, 1]", (-1.0, 1.0),
                                    LEGENDRE.sampler)
    with pytest.raises(ValueError, match="grid: 'adaptive' needs the prior's density"):
        PosteriorSettings(noise_std=0.1, n_nodes=5, order=3, prior=custom)
    model = nonlinear_model(n_y=4)
    y = measurements(model, LEGENDRE, 0.2, 0.5, 2)
    mine = update_posterior(prior_posterior(PosteriorSettings(0.5, 5, 3, custom, grid="prior")),
                            y, model)
    theirs = update_posterior(prior_posterior(PosteriorSettings(0.5, 5, 3, grid="prior")), y, model)
    assert mine.mean == pytest.approx(theirs.mean, rel=1e-12)
    with pytest.raises(ValueError, match="prior's density"):
        mine.inverse_cdf(np.array([0.5]))


def test_summary_collects_per_plant_arrays() -> None:
    model = nonlinear_model(n_y=4)
    settings = PosteriorSettings(noise_std=0.2, n_nodes=5, order=3)
    posts = [update_posterior(prior_posterior(settings),
                              measurements(model, LEGENDRE, xi, 0.2, 3), model)
             for xi in (-0.5, 0.5)]
    summary = posterior_summary(posts)
    assert summary["mean"].shape == (2,) and summary["mean"][0] < summary["mean"][1]
    assert np.all(summary["n_fallbacks"] == 0)


@pytest.mark.parametrize("noise", [0.0, -1.0, np.nan, np.inf, "x"])
def test_bad_noise_std_is_refused(noise: object) -> None:
    with pytest.raises(ValueError, match="noise_std"):
        PosteriorSettings(noise_std=noise, n_nodes=5, order=3)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"grid": "fine"}, "grid: unknown"),
        ({"order": 5, "n_nodes": 5}, "order: P=5 needs N_s >= P \\+ 1"),
        ({"prior": "no_such_family"}, "prior: .*unknown polynomial family"),
        ({"prior": ["legendre", "legendre"]}, "M = 1.*got M = 2"),
        ({"model_error_std": -0.1}, "model_error_std"),
        ({"grid_points": 8}, "grid_points"),
        ({"min_ess": 1e6}, "min_ess"),
    ],
)
def test_bad_settings_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PosteriorSettings(**({"noise_std": 0.1, "n_nodes": 5, "order": 3} | kwargs))


def test_bad_update_input_is_refused() -> None:
    post = prior_posterior(PosteriorSettings(noise_std=0.1, n_nodes=5, order=3))
    with pytest.raises(ValueError, match="model_coefficients: expected"):
        update_posterior(post, np.zeros(5), np.zeros((3, 5)))
    with pytest.raises(ValueError, match="model_coefficients: non-finite"):
        update_posterior(post, np.zeros(2), np.full((4, 2), np.nan))
