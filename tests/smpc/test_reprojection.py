"""Re-projection of a prior-basis PCE on the posterior: exact posterior moments, anchoring."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.smpc.estimation.xi_posterior import (
    PosteriorSettings,
    prior_posterior,
    update_posterior,
)
from pinnpce.smpc.prediction.moments import PCEMoments
from pinnpce.smpc.prediction.reprojection import anchor_node_states, node_values, reproject

LEGENDRE = pce.get_family("legendre")


@pytest.fixture(scope="module")
def posterior():
    rng = np.random.default_rng(1)
    model = np.zeros((4, 10))
    model[0], model[1], model[2] = rng.normal(size=10), 0.4 * rng.normal(size=10), 0.2 * rng.normal(
        size=10)
    psi = LEGENDRE.evaluate(np.array([0.45]), 3)[0]
    y = psi @ model + 0.3 * rng.standard_normal((3, 10))
    settings = PosteriorSettings(noise_std=0.3, n_nodes=5, order=3)
    return update_posterior(prior_posterior(settings), y, model)


@pytest.mark.parametrize("order", [2, 3])
def test_reprojected_moments_equal_quadrature_under_the_posterior(posterior, order: int) -> None:
    rng = np.random.default_rng(order)
    basis = pce.total_degree(["legendre"], order)
    coefficients = rng.normal(size=(len(basis), 4, 3))
    values, pc = reproject(coefficients, basis, posterior.rule, posterior.basis)
    assert values.shape == (5, 4, 3) and pc.coefficients.shape == (4, 4, 3)
    on_grid = pce.PolynomialChaos(coefficients, basis)(posterior.grid_nodes)  # (G, 4, 3)
    mean = np.tensordot(posterior.grid_weights, on_grid, axes=(0, 0))
    var = np.tensordot(posterior.grid_weights, (on_grid - mean) ** 2, axes=(0, 0))
    np.testing.assert_allclose(pc.mean(), mean, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(pc.var(), var, rtol=1e-10, atol=1e-14)
    flat = (on_grid - mean).reshape(on_grid.shape[0], -1)
    np.testing.assert_allclose(pc.cov(), flat.T @ (posterior.grid_weights[:, None] * flat),
                               rtol=1e-9, atol=1e-13)
    xi = np.linspace(-1, 1, 9)                            # the same polynomial, another basis
    np.testing.assert_allclose(pc(xi), pce.PolynomialChaos(coefficients, basis)(xi), atol=1e-9)


def test_reprojection_refuses_an_inexact_rule(posterior) -> None:
    basis = pce.total_degree(["legendre"], 7)
    with pytest.raises(ValueError, match="rule: the posterior rule is exact to degree 9"):
        reproject(np.zeros((8, 2)), basis, posterior.rule, posterior.basis)


def test_node_values_evaluate_the_expansion() -> None:
    basis = pce.total_degree(["legendre"], 2)
    coefficients = np.array([[1.0], [2.0], [0.5]])
    xi = np.array([-0.5, 0.0, 0.7])
    expected = 1.0 + 2.0 * np.sqrt(3) * xi + 0.5 * np.sqrt(5) * (3 * xi**2 - 1) / 2
    np.testing.assert_allclose(node_values(coefficients, basis, xi)[:, 0], expected, atol=1e-14)


def test_anchor_node_states_moves_the_mean_and_keeps_the_spread() -> None:
    rng = np.random.default_rng(0)
    nodes, weights = pce.gauss_rule_1d("legendre", 5)
    z = rng.normal(size=(5, 6))
    estimate = rng.normal(size=6)
    anchored = anchor_node_states(z, weights, estimate)
    np.testing.assert_allclose(weights @ anchored, estimate, atol=1e-14)
    np.testing.assert_allclose(anchored - weights @ anchored, z - weights @ z, atol=1e-14)
    with pytest.raises(ValueError, match="estimate/weights"):
        anchor_node_states(z, weights, estimate[:3])
    with pytest.raises(ValueError, match="estimate: non-finite"):
        anchor_node_states(z, weights, np.full(6, np.nan))
    assert nodes.shape == (5,)


def test_the_posterior_rule_and_basis_drive_the_existing_moment_map(posterior) -> None:
    basis = pce.total_degree(["legendre"], 3)
    coefficients = np.random.default_rng(2).normal(size=(4, 6))
    values, pc = reproject(coefficients, basis, posterior.rule, posterior.basis)
    moments = PCEMoments(posterior.rule.nodes, posterior.rule.weights,
                         posterior.basis.multi_indices, [posterior.family])
    np.testing.assert_allclose(moments.mean(values), pc.mean(), atol=1e-14)
    deviations = moments.deviations(values)                          # (N_P − 1, n)
    np.testing.assert_allclose(deviations.T @ deviations, pc.cov(), atol=1e-13)
    back = reproject(pc.coefficients, posterior.basis, pce.gauss_rule(["legendre"], 5), basis)[1]
    np.testing.assert_allclose(back.coefficients, coefficients, atol=1e-9)   # basis change
