"""Smolyak rules: exact to their stated total degree, sharp, and smaller than tensor grids."""

from __future__ import annotations

from math import prod

import numpy as np
import pytest

from pinnpce import pce


def _exact_moment(family: str, k: np.ndarray) -> np.ndarray:
    """E[ξ^k] elementwise: U[-1, 1] gives 1/(k+1), N(0, 1) gives (k-1)!!, both 0 for odd k."""
    k = np.asarray(k)
    if family == "legendre":
        return np.where(k % 2 == 0, 1.0 / (k + 1), 0.0)
    double_factorial = np.array([prod(range(j - 1, 0, -2)) for j in k.ravel()], dtype=float)
    return np.where(k % 2 == 0, double_factorial.reshape(k.shape), 0.0)


def _monomial_errors(rule, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Relative errors of the rule on every monomial ξ^β with |β| <= degree."""
    beta = pce.total_degree_indices(rule.dimension, degree)
    values = np.prod(rule.nodes[:, None, :] ** beta[None], axis=2)        # (N, n_monomials)
    exact = np.prod(np.stack([_exact_moment(f, beta[:, i])
                              for i, f in enumerate(rule.family_names)], axis=1), axis=1)
    return beta, np.abs(rule.weights @ values - exact) / np.maximum(1.0, np.abs(exact))


@pytest.mark.parametrize("families", [["legendre"] * 2, ["legendre"] * 3, ["hermite"] * 3,
                                      ["legendre", "hermite", "legendre"], ["legendre"] * 4,
                                      ["legendre"] * 5])
@pytest.mark.parametrize("level", [1, 2, 3, 4])
def test_smolyak_is_exact_to_its_total_degree_and_no_further(families, level) -> None:
    rule = pce.smolyak_rule(families, level)
    assert rule.total_degree == 2 * level - 1
    assert rule.degree_per_dimension == (2 * level - 1,) * len(families)
    assert abs(rule.weights.sum() - 1) < 1e-13
    assert len(np.unique(np.round(rule.nodes, 10), axis=0)) == rule.n_nodes, "duplicates merged"
    beta, errors = _monomial_errors(rule, rule.total_degree + 1)
    within = beta.sum(axis=1) <= rule.total_degree
    assert errors[within].max() < 1e-12
    assert errors[~within].max() > 1e-6, "the stated degree is sharp"
    assert all(rule.is_exact_for(b) for b in beta[within])


@pytest.mark.parametrize(("dimension", "levels"), [(3, [2, 3]), (4, [2, 3, 4, 5]),
                                                   (5, [2, 3, 4, 5])])
def test_smolyak_needs_fewer_nodes_than_the_tensor_grid_of_equal_degree(dimension, levels):
    for level in levels:
        rule = pce.smolyak_rule(["legendre"] * dimension, level)
        # a tensor Gauss grid exact to total degree 2L - 1 needs L points per dimension
        tensor = pce.gauss_rule(["legendre"] * dimension, n=level)
        assert min(tensor.degree_per_dimension) == rule.total_degree
        assert rule.n_nodes < tensor.n_nodes, (dimension, level, rule.n_nodes, tensor.n_nodes)


def test_odd_growth_rule_is_exact_to_its_computed_degree() -> None:
    rule = pce.smolyak_rule(["legendre"] * 3, 4, growth="odd")
    assert rule.total_degree == 9
    beta, errors = _monomial_errors(rule, rule.total_degree)
    assert errors.max() < 1e-12


def test_projection_on_a_smolyak_rule_checks_its_exactness() -> None:
    families = ["legendre"] * 3
    basis = pce.total_degree(families, order=3)
    with pytest.raises(pce.PCEError, match=r"order P=3 needs a rule exact to total degree 2P=6"):
        pce.project(np.zeros(pce.smolyak_rule(families, 3).n_nodes), pce.smolyak_rule(families, 3),
                    basis)
    rule = pce.smolyak_rule(families, 4)
    psi = basis.evaluate(rule.nodes)
    pc = pce.project(psi @ np.arange(len(basis), dtype=float), rule, basis)
    np.testing.assert_allclose(pc.coefficients, np.arange(len(basis)), atol=1e-12)
