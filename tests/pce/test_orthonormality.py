"""E[Ψ_α Ψ_β] = δ_αβ, index-set sizes and ordering, Gauss rules of known form."""

from __future__ import annotations

from itertools import product
from math import comb

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.pce.families import OrthonormalFamily

FAMILY_SETS = [
    (fam,) * dim for fam in ("legendre", "hermite") for dim in (1, 2, 3)
] + [("legendre", "hermite"), ("hermite", "legendre", "legendre")]


@pytest.mark.parametrize("families", FAMILY_SETS, ids="-".join)
@pytest.mark.parametrize("order", range(9))
def test_gram_matrix_is_identity_with_a_higher_order_rule(families, order) -> None:
    # n = P + 2 points are exact to degree 2P + 3 > 2P: products Ψ_α Ψ_β integrate exactly.
    rule = pce.gauss_rule(list(families), n=order + 2)
    basis = pce.total_degree(list(families), order)
    psi = basis.evaluate(rule.nodes)
    gram = psi.T @ (rule.weights[:, None] * psi)
    np.testing.assert_allclose(gram, np.eye(len(basis)), rtol=0, atol=1e-12)


@pytest.mark.parametrize("dimension", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("order", [0, 1, 3, 5])
def test_total_degree_set_size_and_graded_order(dimension, order) -> None:
    alpha = pce.total_degree_indices(dimension, order)
    assert alpha.shape == (comb(dimension + order, order), dimension)  # eq. number_of_terms
    degrees = alpha.sum(axis=1)
    assert np.all(np.diff(degrees) >= 0), "graded: total degree never decreases"
    assert np.all(alpha[0] == 0)
    assert len({tuple(row) for row in alpha}) == len(alpha)
    expected = {a for a in product(range(order + 1), repeat=dimension) if sum(a) <= order}
    assert {tuple(row) for row in alpha} == expected


def test_graded_order_within_a_degree_puts_first_variable_first() -> None:
    alpha = pce.total_degree_indices(2, 2)
    assert alpha.tolist() == [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]


@pytest.mark.parametrize("q", [0.4, 0.75, 1.0])
def test_hyperbolic_set_is_the_q_norm_ball(q) -> None:
    dimension, order = 3, 6
    alpha = pce.hyperbolic_indices(dimension, order, q)
    full = pce.total_degree_indices(dimension, order)
    inside = (full.astype(float) ** q).sum(axis=1) ** (1 / q) <= order + 1e-9
    assert {tuple(r) for r in alpha} == {tuple(r) for r in full[inside]}
    for dim in range(dimension):  # all pure powers up to P are kept
        pure = np.zeros(dimension, dtype=int)
        pure[dim] = order
        assert any(np.array_equal(row, pure) for row in alpha)
    basis = pce.total_degree(["legendre"] * dimension, order, q=q)
    assert len(basis) == len(alpha)
    if q < 1:
        assert len(alpha) < len(full)


@pytest.mark.parametrize("n", [1, 2, 5, 12, 30])
def test_gauss_legendre_matches_numpy_leggauss(n) -> None:
    nodes, weights = pce.gauss_rule_1d("legendre", n)
    ref_nodes, ref_weights = np.polynomial.legendre.leggauss(n)
    np.testing.assert_allclose(nodes, ref_nodes, atol=1e-14)
    np.testing.assert_allclose(weights, ref_weights / 2, rtol=1e-12)
    assert abs(weights.sum() - 1) < 1e-14


@pytest.mark.parametrize("n", [1, 2, 5, 12, 30])
def test_gauss_hermite_matches_numpy_hermegauss(n) -> None:
    nodes, weights = pce.gauss_rule_1d("hermite", n)
    ref_nodes, ref_weights = np.polynomial.hermite_e.hermegauss(n)
    np.testing.assert_allclose(nodes, ref_nodes, atol=1e-12 * max(1.0, np.abs(ref_nodes).max()))
    np.testing.assert_allclose(weights, ref_weights / np.sqrt(2 * np.pi), rtol=1e-10)


def test_tensor_rule_layout() -> None:
    rule = pce.gauss_rule(["legendre", "hermite"], n=[2, 3])
    assert rule.nodes.shape == (6, 2) and rule.weights.shape == (6,)
    assert rule.degree_per_dimension == (3, 5) and rule.points_per_dimension == (2, 3)
    assert abs(rule.weights.sum() - 1) < 1e-15
    x, _ = pce.gauss_rule_1d("legendre", 2)
    np.testing.assert_allclose(rule.nodes[:3, 0], x[0])  # first dimension varies slowest


def test_a_family_is_added_by_its_recurrence_coefficients() -> None:
    """The arcsine measure (Chebyshev T): a_k = 0, b_1 = 1/2, b_k = 1/4 (k >= 2)."""

    def recurrence(n: int) -> tuple[np.ndarray, np.ndarray]:
        b = np.full(n, 0.25)
        b[0] = 1.0
        if n > 1:
            b[1] = 0.5
        return np.zeros(n), b

    family = OrthonormalFamily(
        name="chebyshev_test", distribution="arcsine on [-1, 1]", recurrence=recurrence,
        support=(-1.0, 1.0), sampler=lambda rng, shape: np.cos(np.pi * rng.uniform(size=shape)),
    )
    pce.register_family(family)
    try:
        n = 7
        nodes, weights = pce.gauss_rule_1d("chebyshev_test", n)
        closed_form = np.sort(np.cos((2 * np.arange(1, n + 1) - 1) * np.pi / (2 * n)))
        np.testing.assert_allclose(nodes, closed_form, atol=1e-14)
        np.testing.assert_allclose(weights, 1 / n, rtol=1e-13)
        rule = pce.gauss_rule(["chebyshev_test", "legendre"], n=6)
        basis = pce.total_degree(["chebyshev_test", "legendre"], 4)
        psi = basis.evaluate(rule.nodes)
        np.testing.assert_allclose(psi.T @ (rule.weights[:, None] * psi), np.eye(len(basis)),
                                   atol=1e-12)
        pc = pce.project(psi[:, 3], rule, basis)
        xi, values = pc.sample(5, 0)
        assert xi.shape == (5, 2) and np.all(np.abs(xi) <= 1)
    finally:
        pce.FAMILIES.pop("chebyshev_test")
