"""The learning step's shortcuts equal the paths they replace.

* the shift map at the posterior nodes is stored time-major: its spectra and moment tables are
  bitwise those of the node-major map (M = 1);
* M = 2: the map's mean and deviation spectra from the coefficients
  (:func:`~pinnpce.smpc.estimation.posterior_maps.coefficient_moments`) equal the moments of
  its node spectra to round-off, and a map built without the moment map takes them from its
  nodes when asked;
* the input tables of the shift map's Newton objective are kept across maps (keyed by the
  horizon, Δt, c, nx and the cost's weights) and equal the products they replace;
* the posterior's quantile rule forms its stratified points when a row not certified
  monotone first needs them, equal to the rule that forms them at once.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.smpc.estimation import posterior_maps
from pinnpce.smpc.estimation.xi_posterior import (
    PosteriorSettings,
    prior_posterior,
    update_posterior,
)
from pinnpce.smpc.estimation.xi_posterior_nd import TensorPosteriorSettings, TensorXiPosterior
from pinnpce.smpc.prediction import shift_map
from pinnpce.smpc.prediction.moments import PCEMoments
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap

LENGTH, SPEED, DT = 2.0 * np.pi, 1.0, 0.02


class _Cost:
    """The two things the Newton tables read of the tracking cost (uniform Q = q I, R)."""

    variance_weight = 1.0

    def __init__(self, q: float, r: float) -> None:
        self.q, self.r = q, r

    def uniform_weights(self) -> tuple[float, float]:
        return self.q, self.r

    def time_weights(self, n_steps: int) -> np.ndarray:
        return np.linspace(1.0, 2.0, n_steps)


def _prior(families: list[str], n_nodes: int, order: int) -> PCEMoments:
    rule = pce.gauss_rule(families, n=n_nodes)
    basis = pce.total_degree(families, order=order)
    return PCEMoments(rule.nodes, rule.weights, basis.multi_indices, families)


def _fields(n_members: int, seed: int) -> np.ndarray:
    """(N_s, 30, 64) smooth node fields with a non-zero Nyquist mode."""
    rng = np.random.default_rng(seed)
    x = np.arange(64)
    return rng.normal(size=(n_members, 30, 64)) * np.exp(-0.1 * x) + 0.01 * (-1.0) ** x


def _model_map(fields: np.ndarray) -> GalileanShiftMap:
    model = GalileanShiftMap(fields, LENGTH, SPEED, DT)
    model.advance(np.full((4, 1), 0.3))
    return model


def _m1_posterior():
    settings = PosteriorSettings(noise_std=0.05, n_nodes=5, order=3)
    rng = np.random.default_rng(3)
    model = rng.normal(size=(4, 6)) * 0.3 ** np.arange(4)[:, None]
    post = prior_posterior(settings)
    for _ in range(5):
        y = model.T @ np.array([1.0, 0.4, -0.1, 0.05]) + 0.05 * rng.standard_normal(6)
        post = update_posterior(post, y, model)
    return post


def _m2_posterior(correlated: bool) -> TensorXiPosterior:
    settings = TensorPosteriorSettings(noise_std=0.02, priors=("legendre", "legendre"),
                                       n_nodes=5, order=3)
    truth = np.array([0.3, -0.2]) if correlated else np.array([0.95, 0.9])
    rule = pce.gauss_rule(list(settings.priors), 8)

    def model(x: np.ndarray) -> np.ndarray:
        return np.stack([x[:, 0] + x[:, 1] + 0.3 * x[:, 0] ** 2, 0.2 * (x[:, 0] - x[:, 1])],
                        axis=1)

    rows = (rule.weights[:, None] * settings.model_basis.evaluate(rule.nodes)).T @ model(
        rule.nodes)
    rng = np.random.default_rng(5)
    post = prior_posterior(settings)
    for _ in range(12 if correlated else 3):
        y = model(truth[None])[0] + settings.noise_std * rng.standard_normal(2)
        post = update_posterior(post, y, rows)
    return post


def test_m1_map_at_nodes_is_bitwise_the_node_major_map() -> None:
    prior = _prior(["legendre"], 5, 3)
    fields = _fields(5, 11)
    at_nodes = posterior_maps.ShiftMapAtNodes(prior, fields)
    model = _model_map(fields)
    post = _m1_posterior()
    moments = posterior_maps.posterior_moments(post)
    built = at_nodes.build(post, model, np.full((4, 1), 0.3), 10, None, moments)
    window = at_nodes.coefficient_spectra[4:15]
    hat = np.empty((5, 11, 33), dtype=np.complex128)  # the node-major einsum it replaces
    np.einsum("sa,tan->stn", at_nodes.psi_at(post), window.view(np.float64),
              out=hat.view(np.float64))
    reference = GalileanShiftMap.from_spectra(hat, 64, LENGTH, SPEED, DT)
    reference.offset, reference.translation = model.offset, model.translation
    np.testing.assert_array_equal(built._hat, reference._hat)
    assert not hasattr(built, "_moments_cache")  # M = 1: from the node spectra, when asked
    cost = _Cost(1.0, 0.01)
    for one in (built, reference):
        one._newton_tables(10, cost, moments)
    for mine, theirs in zip(built._moments_cache, reference._moments_cache, strict=True):
        np.testing.assert_array_equal(mine, theirs)
    v = np.random.default_rng(2).uniform(-1, 1, (10, 1))
    np.testing.assert_array_equal(built.predict(v), reference.predict(v))
    np.testing.assert_array_equal(built.current(), reference.current())


@pytest.mark.parametrize("correlated", [True, False])
def test_m2_map_moments_from_the_coefficients_equal_the_node_moments(correlated: bool) -> None:
    prior = _prior(["legendre", "legendre"], 5, 3)
    fields = _fields(25, 12)
    at_nodes = posterior_maps.ShiftMapAtNodes(prior, fields)
    model = _model_map(fields)
    post = _m2_posterior(correlated)
    assert post.rule_kind == ("whitened" if correlated else "conditional")
    moments = posterior_maps.posterior_moments(post)
    built = at_nodes.build(post, model, np.full((4, 1), 0.3), 10, None, moments)
    lazy = at_nodes.build(post, model, np.full((4, 1), 0.3), 10, None)
    assert hasattr(built, "_moments_cache") and not hasattr(lazy, "_moments_cache")
    # the node path: the moments of the node spectra ψ(ξ_j)ᵀ ĉ, from a map without them
    node_fields = np.einsum("sa,tan->stn", at_nodes.psi_at(post),
                            prior.coefficients(fields.transpose(1, 0, 2))[4:15])
    expected = GalileanShiftMap(node_fields, LENGTH, SPEED, DT)
    np.testing.assert_allclose(built._hat, expected._hat, rtol=0,
                               atol=1e-13 * np.abs(expected._hat).max())
    for one in (lazy, expected):
        one._cache_moments(moments)
    (mean, weights, trace, active), (mean_e, weights_e, trace_e, active_e) = (
        built._moments_cache, expected._moments_cache)
    np.testing.assert_array_equal(active, active_e)
    np.testing.assert_array_equal(weights, weights_e)
    np.testing.assert_allclose(mean, mean_e, rtol=0, atol=1e-13 * np.abs(mean_e).max())
    np.testing.assert_allclose(trace, trace_e, rtol=1e-12, atol=1e-14 * trace_e.max())
    for mine, theirs in zip(lazy._moments_cache, expected._moments_cache, strict=True):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-13 * np.abs(theirs).max())
    # the deviation spectra themselves, against the node sums
    real = expected._hat.transpose(1, 0, 2).copy().view(np.float64)
    _, deviations = posterior_maps.coefficient_moments(
        moments, at_nodes.psi_at(post), at_nodes.coefficient_spectra[4:15].view(np.float64),
        64)
    node_deviations = moments.deviations(real).view(np.complex128)
    np.testing.assert_allclose(deviations, node_deviations, rtol=0,
                               atol=1e-13 * np.abs(node_deviations).max())
    assert np.all(deviations[..., -1] == 0.0)


def test_newton_input_tables_are_kept_across_maps_and_keyed() -> None:
    prior = _prior(["legendre"], 5, 3)
    fields = _fields(5, 13)
    maps = [GalileanShiftMap(fields, LENGTH, SPEED, DT) for _ in range(2)]
    cost = _Cost(2.0, 0.05)
    one, two = (m._newton_tables(12, cost, prior) for m in maps)
    assert one["s_part"] is two["s_part"] and one["kinematics"] is two["kinematics"]
    assert not one["s_part"].flags.writeable
    s_map, x_map = shift_map.shift_kinematics(12, DT, SPEED)
    weight = cost.time_weights(12) * 2.0
    np.testing.assert_array_equal(one["kinematics"], np.vstack([s_map, x_map]))
    np.testing.assert_array_equal(
        one["s_part"], (s_map.T * (2.0 * 64 * weight)) @ s_map + 2.0 * 0.05 * np.eye(12))
    # another horizon, input weight or time step: other tables
    shorter = maps[0]._newton_tables(11, cost, prior)
    assert shorter["s_part"].shape == (11, 11)
    heavier = maps[1]._newton_tables(12, _Cost(2.0, 0.5), prior)
    np.testing.assert_allclose(heavier["s_part"] - one["s_part"], 2.0 * 0.45 * np.eye(12),
                               rtol=0, atol=1e-12)
    slower = GalileanShiftMap(fields, LENGTH, SPEED, 2 * DT)._newton_tables(12, cost, prior)
    assert not np.array_equal(slower["kinematics"], one["kinematics"])


def test_quantile_rule_forms_its_stratified_points_only_when_a_row_needs_them() -> None:
    from pinnpce.smpc.control.chance_quantile import pce_backoff, quantile_rule

    post = _m1_posterior()
    rule = quantile_rule(post, post.basis, n_points=512)
    assert "points" not in rule.__dict__ and rule.n_dev == 3
    monotone = np.zeros((4, 3, 2))
    monotone[:, 0, :] = np.array([1.0, -0.5])                    # linear in ξ: certified
    risk = np.array([0.05, 0.1])
    first = pce_backoff(monotone, risk, rule)
    assert "points" not in rule.__dict__ and "psi_dev" not in rule.__dict__
    bumpy = monotone.copy()
    bumpy[:, 1, 0] = 3.0                                         # a quadratic term: not
    second = pce_backoff(bumpy, risk, rule)
    assert "psi_dev" in rule.__dict__
    # the points, and the back-offs, are those of a rule that forms them at once
    positions = (np.arange(512) + 0.5) / 512
    points = np.asarray(post.inverse_cdf(positions))
    np.testing.assert_array_equal(rule.points, points)
    np.testing.assert_array_equal(rule.psi_dev, post.basis.evaluate(points[:, None])[:, 1:])
    eager = quantile_rule(post, post.basis, n_points=512)
    _ = eager.psi_dev
    for mine, theirs in ((first, pce_backoff(monotone, risk, eager)),
                         (second, pce_backoff(bumpy, risk, eager))):
        np.testing.assert_array_equal(mine.margin, theirs.margin)
        np.testing.assert_array_equal(mine.d_margin, theirs.d_margin)
