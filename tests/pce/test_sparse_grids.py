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


# -- nested rules --------------------------------------------------------------------------

#: (family, M, D, tensor Gauss, sparse gauss, clenshaw_curtis, patterson): the smallest
#: Smolyak grid (growth "slow") exact to total degree >= D; the table of sparse_grids.py.
POINT_COUNTS = [
    ("legendre", 2, 3, 4, 5, 5, 5), ("legendre", 2, 5, 9, 13, 13, 9),
    ("legendre", 2, 7, 16, 29, 29, 17), ("legendre", 2, 11, 36, 89, 81, 33),
    ("legendre", 3, 3, 8, 7, 6, 7), ("legendre", 3, 5, 27, 25, 25, 19),
    ("legendre", 3, 7, 64, 69, 69, 39), ("legendre", 3, 11, 216, 351, 297, 135),
    ("legendre", 4, 5, 81, 41, 41, 33), ("legendre", 4, 7, 256, 137, 137, 81),
    ("hermite", 2, 3, 4, 5, None, 5), ("hermite", 2, 5, 9, 13, None, 9),
    ("hermite", 2, 7, 16, 29, None, 21), ("hermite", 2, 11, 36, 89, None, 45),
    ("hermite", 3, 3, 8, 7, None, 6), ("hermite", 3, 5, 27, 25, None, 19),
    ("hermite", 3, 7, 64, 69, None, 45), ("hermite", 3, 11, 216, 351, None, 189),
    ("hermite", 4, 5, 81, 41, None, 25), ("hermite", 4, 7, 256, 137, None, 89),
]


def _smallest_sparse(family: str, dimension: int, degree: int, rule: str):
    for level in range(1, 12):
        sparse = pce.smolyak_rule([family] * dimension, level, rule=rule)
        if sparse.total_degree >= degree:
            return sparse
    raise AssertionError("no level reached the degree")


@pytest.mark.parametrize(("family", "dimension", "degree", "tensor", "gauss", "clenshaw",
                          "patterson"), POINT_COUNTS)
def test_point_counts_against_the_tensor_gauss_rule_of_the_same_exactness(
        family, dimension, degree, tensor, gauss, clenshaw, patterson) -> None:
    n_per_dim = -(-(degree + 1) // 2)
    tensor_rule = pce.gauss_rule([family] * dimension, n=n_per_dim)
    assert min(tensor_rule.degree_per_dimension) >= degree > 2 * n_per_dim - 3
    assert tensor_rule.n_nodes == tensor
    for rule, expected in (("gauss", gauss), ("clenshaw_curtis", clenshaw),
                           ("patterson", patterson)):
        if expected is None:
            continue
        sparse = _smallest_sparse(family, dimension, degree, rule)
        _assert_exact_to(sparse, sparse.total_degree)
        assert sparse.n_nodes == expected, (rule, sparse.n_nodes)
    if dimension >= 3 or degree >= 11 and family == "legendre":
        assert patterson < tensor, "nested sparse grids are smaller from M = 3 on"
    if dimension == 2 and degree <= 9:
        assert patterson >= tensor, "in 2-D the tensor Gauss rule is not beaten below D = 11"


def _assert_exact_to(rule, degree: int) -> None:
    """E[Ψ_γ] = δ_γ0 for every |γ| <= degree (the basis products Ψ_α Ψ_β of total degree
    <= degree are combinations of these), and the Gram matrix of order degree // 2 is I."""
    basis = pce.total_degree(list(rule.family_names), degree)
    means = rule.weights @ basis.evaluate(rule.nodes)
    expected = (basis.multi_indices.sum(axis=1) == 0).astype(float)
    np.testing.assert_allclose(means, expected, rtol=0, atol=1e-12)
    half = pce.total_degree(list(rule.family_names), degree // 2)
    psi = half.evaluate(rule.nodes)
    np.testing.assert_allclose(psi.T @ (rule.weights[:, None] * psi), np.eye(len(half)),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize(("families", "rule"), [
    (["legendre"] * 2, "clenshaw_curtis"), (["legendre"] * 3, "clenshaw_curtis"),
    (["legendre"] * 2, "patterson"), (["legendre"] * 4, "patterson"),
    (["hermite"] * 2, "patterson"), (["hermite"] * 3, "patterson"),
    (["legendre", "hermite", "legendre"], "patterson"),
    (["hermite", "legendre"], ["patterson", "clenshaw_curtis"]),
    (["jacobi(alpha=1.0,beta=2.0)"] * 2, "clenshaw_curtis"),
    (["jacobi(alpha=1.0,beta=2.0)", "laguerre(shape=2.0)"], ["patterson", "gauss"]),
], ids=str)
@pytest.mark.parametrize("growth", ["slow", "sequence"])
@pytest.mark.parametrize("level", [1, 2, 3, 4])
def test_nested_smolyak_is_exact_to_its_total_degree_and_no_further(families, rule, growth,
                                                                    level) -> None:
    try:
        sparse = pce.smolyak_rule(families, level, growth=growth, rule=rule)
    except pce.PCEError as exc:  # Jacobi(1, 2) has no real Patterson extension of 7 nodes
        assert "Kronrod–Patterson extension of the 7-node rule" in str(exc)
        return
    degree = sparse.total_degree
    assert degree >= (2 * level - 1 if growth == "slow" else level - 1)
    assert abs(sparse.weights.sum() - 1) < 1e-13
    assert len(np.unique(np.round(sparse.nodes, 10), axis=0)) == sparse.n_nodes
    _assert_exact_to(sparse, degree)
    basis = pce.total_degree(list(families), degree + 1)
    beyond = basis.multi_indices.sum(axis=1) == degree + 1
    assert np.abs(sparse.weights @ basis.evaluate(sparse.nodes)[:, beyond]).max() > 1e-6, \
        "the stated degree is sharp"
    for dim, d_i in enumerate(sparse.degree_per_dimension):
        if d_i == 0:
            continue
        pure = np.zeros((1, len(families)), dtype=int)
        pure[0, dim] = d_i  # exact in ξ_i alone up to d_i, possibly beyond the total degree
        one = pce.Basis.from_multi_indices(families, pure)
        assert abs(float(sparse.weights @ one.evaluate(sparse.nodes)[:, 0])) < 1e-12


@pytest.mark.parametrize(("family", "rule", "sizes", "degrees"), [
    ("legendre", "clenshaw_curtis", (1, 3, 5, 9, 17, 33), (1, 3, 5, 9, 17, 33)),
    ("legendre", "patterson", (1, 3, 7, 15, 31, 63), (1, 5, 11, 23, 47, 95)),
    ("hermite", "patterson", (1, 3, 9, 19, 35), (1, 5, 15, 29, 51)),
])
def test_univariate_nested_sequences(family, rule, sizes, degrees) -> None:
    """Each rule contains the previous one's nodes, has positive weights except where
    known (Genz–Keister 19 has two negative ones), and is exact to its degree."""
    from pinnpce.pce.nested import nested_sequence

    sequence = nested_sequence(rule, family)
    assert sequence.sizes[:len(sizes)] == sizes and sequence.degrees[:len(degrees)] == degrees
    fam = pce.get_family(family)
    previous = None
    for index, (size, degree) in enumerate(zip(sizes, degrees, strict=True)):
        nodes, weights = sequence.rule(index)
        assert nodes.size == size and abs(weights.sum() - 1) < 1e-14
        if previous is not None:
            assert np.isin(previous, nodes).all(), "nested: every old node is a new node"
        moments = weights @ fam.evaluate(nodes, degree + 2)
        np.testing.assert_allclose(moments[:degree + 1], np.eye(degree + 1)[0], atol=5e-13)
        assert np.abs(moments[degree + 1:]).max() > 1e-10, "the degree is sharp"
        negative = int((weights < 0).sum())
        assert negative == (2 if (family, size) == ("hermite", 19) else 0)
        previous = nodes


def test_gauss_patterson_and_genz_keister_nodes_match_closed_forms() -> None:
    """Level 2 is the 3-point Gauss rule (±sqrt(3/5); ±sqrt(3)); GK 9 adds ±0.7410953539 ..."""
    from pinnpce.pce.nested import nested_sequence

    np.testing.assert_allclose(nested_sequence("patterson", "legendre").rule(1)[0],
                               [-np.sqrt(0.6), 0.0, np.sqrt(0.6)], atol=1e-15)
    np.testing.assert_allclose(nested_sequence("patterson", "hermite").rule(1)[0],
                               [-np.sqrt(3.0), 0.0, np.sqrt(3.0)], atol=1e-15)
    nine = nested_sequence("patterson", "hermite").rule(2)[0]
    # Genz & Keister (1996), Table 1: the 9-point rule's positive nodes
    np.testing.assert_allclose(nine[5:], [0.7410953539, 1.7320508076, 2.8612795760,
                                          4.1849560176], atol=5e-11)


@pytest.mark.parametrize(("call", "pattern"), [
    (lambda: pce.smolyak_rule(["hermite"] * 2, 2, rule="clenshaw_curtis"),
     r"rule: Clenshaw–Curtis nodes need a family on \[-1, 1\].*'hermite'"),
    (lambda: pce.smolyak_rule(["laguerre(shape=1.0)"] * 2, 2, rule="patterson"),
     r"rule: the Kronrod–Patterson extension of the 1-node rule of 'laguerre\(shape=1\.0\)' "
     r"by 2 nodes has no 2 distinct real nodes inside the support; use rule='gauss' or a "
     r"lower level"),
    (lambda: pce.smolyak_rule(["hermite"] * 2, 7, growth="sequence", rule="patterson"),
     r"level: the patterson sequence of 'hermite' ends at 35 nodes \(exact to degree 51\); "
     r"level 7 with growth 'sequence' needs more"),
    (lambda: pce.smolyak_rule(["legendre"] * 2, 2, rule="cc"),
     r"rule: expected one of \['gauss', 'clenshaw_curtis', 'patterson'\]"),
    (lambda: pce.smolyak_rule(["legendre"] * 2, 2, rule=["gauss"]),
     r"rule: expected one of .* \(or one per dimension, 2 in all\)"),
    (lambda: pce.smolyak_rule(["legendre"] * 2, 2, growth=lambda level: 0),
     r"growth: number of points at level 2 must be an int >= 1; got 0"),
])
def test_nested_rule_errors(call, pattern) -> None:
    with pytest.raises(pce.PCEError, match=pattern):
        call()


def test_projection_on_a_nested_grid_recovers_a_polynomial() -> None:
    families = ["legendre", "hermite", "legendre"]
    basis = pce.total_degree(families, order=3)
    sparse = pce.smolyak_rule(families, 4, rule="patterson")
    assert sparse.total_degree >= 6 and sparse.n_nodes < pce.gauss_rule(families, n=4).n_nodes
    truth = np.linspace(1.0, 2.0, len(basis))
    pc = pce.project(basis.evaluate(sparse.nodes) @ truth, sparse, basis)
    np.testing.assert_allclose(pc.coefficients, truth, atol=1e-12)
