"""Bad input to pinnpce.pce raises PCEError with a message naming the argument and the numbers."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce


def test_unknown_family_lists_the_known_ones() -> None:
    with pytest.raises(pce.PCEError, match=r"unknown polynomial family 'legendr'.*'hermite', "
                                           r"'legendre'.*register_family"):
        pce.gauss_rule(["legendr"], n=5)
    with pytest.raises(pce.PCEError, match=r"unknown polynomial family 'chebyshev'.*parametrised "
                                           r"\['jacobi\(alpha=1\.0,beta=2\.0\)', "
                                           r"'laguerre\(shape=2\.0\)'\]"):
        pce.total_degree(["legendre", "chebyshev"], order=2)
    with pytest.raises(pce.PCEError, match="families: empty list"):
        pce.total_degree([], order=2)


@pytest.mark.parametrize(("name", "pattern"), [
    ("laguerre", r"family: 'laguerre' needs its shape parameters \['shape'\]: write e\.g\. "
                 r"'laguerre\(shape=2\.0\)'"),
    ("Jacobi", r"family: 'Jacobi' needs its shape parameters \['alpha', 'beta'\]"),
    ("jacobi(alpha=1)", r"cannot read 'jacobi\(alpha=1\)': the jacobi family needs each of "
                        r"\['alpha', 'beta'\] once as a finite number"),
    ("jacobi(alpha=1,beta=2,alpha=3)", r"needs each of \['alpha', 'beta'\] once"),
    ("laguerre(shape=nan)", r"needs each of \['shape'\] once as a finite number"),
    ("laguerre(k=2)", r"needs each of \['shape'\] once"),
    ("jacobi(alpha=-1,beta=0)", r"family: 'jacobi\(alpha=-1,beta=0\)': alpha: Jacobi exponents "
                                r"must be > -1"),
    ("laguerre(shape=0)", r"shape: the Gamma shape k of the Laguerre family must be > 0"),
])
def test_parametrised_family_names_are_checked(name, pattern) -> None:
    with pytest.raises(pce.PCEError, match=pattern):
        pce.gauss_rule([name], n=3)


@pytest.mark.parametrize(("call", "pattern"), [
    (lambda: pce.jacobi_family(-1.0, 0.5), r"alpha: Jacobi exponents must be > -1"),
    (lambda: pce.jacobi_family(0.5, -3), r"beta: Jacobi exponents must be > -1"),
    (lambda: pce.jacobi_family("1", 0.5), r"alpha: expected a finite number; got '1'"),
    (lambda: pce.laguerre_family(-2.0), r"shape: the Gamma shape k .* must be > 0; got -2\.0"),
    (lambda: pce.laguerre_family(np.inf), r"shape: expected a finite number; got inf"),
])
def test_bad_askey_parameters_name_the_parameter(call, pattern) -> None:
    with pytest.raises(pce.PCEError, match=pattern):
        call()


def test_ragged_input_is_a_pce_error() -> None:
    """Ragged nested lists are validated before numpy sees them (README's promise)."""
    rule = pce.gauss_rule(["legendre"], n=2)
    basis = pce.total_degree(["legendre"], order=1)
    ragged = r"expected a numeric array of shape .*; got ragged nested sequences"
    with pytest.raises(pce.PCEError, match=r"^values: " + ragged):
        pce.project([[1, 2], [3]], rule, basis)
    with pytest.raises(pce.PCEError, match=r"^values: " + ragged):
        pce.regress([[0.1], [0.2], [0.3]], [[1, 2], [3], [4]], basis)
    with pytest.raises(pce.PCEError, match=r"^xi: " + ragged):
        pce.regress([[0.1], [0.2, 0.1], [0.3]], [1, 2, 3], basis)
    with pytest.raises(pce.PCEError, match=r"^values: expected a numeric array .*could not "
                                           r"convert string"):
        pce.project(["a", "b"], rule, basis)
    pc = pce.project([[1, 2], [3, 4]], rule, basis)  # the rectangular list is accepted
    assert pc.coefficients.shape == (2, 2)


@pytest.mark.parametrize("bad", ["five", "5", b"5", 5.0, {5}, None])
def test_node_count_that_is_not_an_int_or_a_sequence(bad) -> None:
    with pytest.raises(pce.PCEError, match=r"^n: the number of Gauss nodes must be an int >= 1 "
                                           r"or a sequence of ints, one per dimension \(e\.g\. "
                                           r"n=5 or n=\[5, 3\]\); got "):
        pce.gauss_rule(["legendre"], n=bad)
    assert pce.gauss_rule(["legendre"] * 2, n=np.array([2, 3])).n_nodes == 6
    assert pce.gauss_rule(["legendre"] * 2, n=(2, 3)).n_nodes == 6


@pytest.mark.parametrize("bad", [1.5, -1.0 - 1e-9, 3.0])
def test_xi_outside_the_uniform_support(bad) -> None:
    basis = pce.total_degree(["hermite", "legendre"], order=2)
    xi = np.array([[0.0, 0.5], [10.0, bad]])
    with pytest.raises(pce.PCEError, match=r"xi: 1 value\(s\) in dimension 1 lie outside the "
                                           r"support \[-1, 1\] of family 'legendre'"):
        basis.evaluate(xi)
    pc = pce.PolynomialChaos(np.ones(len(basis)), basis)
    with pytest.raises(pce.PCEError, match="outside the support"):
        pc(xi)


def test_support_end_points_are_inside() -> None:
    basis = pce.total_degree(["legendre"], order=3)
    psi = basis.evaluate(np.array([[-1.0], [1.0]]))
    np.testing.assert_allclose(psi[1, 1:], np.sqrt(2 * np.arange(1, 4) + 1), rtol=1e-14)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_xi(bad) -> None:
    basis = pce.total_degree(["hermite"], order=2)
    with pytest.raises(pce.PCEError, match=r"xi: 1 non-finite value\(s\) in dimension 0"):
        basis.evaluate(np.array([[0.1], [bad]]))


def test_non_finite_values_name_the_first_bad_node() -> None:
    rule = pce.gauss_rule(["legendre"], n=5)
    basis = pce.total_degree(["legendre"], order=3)
    values = np.ones((5, 2, 3))
    values[3, 1, 2] = np.nan
    values[4, 0, 0] = np.inf
    with pytest.raises(pce.PCEError, match=r"values: 2 non-finite entries \(NaN/inf\); the first "
                                           r"is at index \(3, 1, 2\) \(node 3\)"):
        pce.project(values, rule, basis)
    with pytest.raises(pce.PCEError, match="values: 2 non-finite entries"):
        pce.regress(np.linspace(-1, 1, 5)[:, None], values, basis)


def test_non_finite_coefficients() -> None:
    basis = pce.total_degree(["legendre"], order=1)
    with pytest.raises(pce.PCEError, match=r"coefficients: 1 non-finite entry"):
        pce.PolynomialChaos(np.array([1.0, np.nan]), basis)


def test_hermite_overflow_is_reported_not_returned_as_inf() -> None:
    basis = pce.total_degree(["hermite"], order=8)
    with pytest.raises(pce.PCEError, match=r"overflows float64 at 1 point\(s\) \(largest \|xi\| "
                                           r"= 1e\+200\) for order 8"):
        basis.evaluate(np.array([[0.0], [1e200]]))


@pytest.mark.parametrize(("order", "n_nodes"), [(3, 3), (5, 2), (8, 1)])
def test_too_few_gauss_nodes_for_the_order_names_both_numbers(order, n_nodes) -> None:
    rule = pce.gauss_rule(["legendre"], n=n_nodes)
    basis = pce.total_degree(["legendre"], order=order)
    expected = (rf"order P={order} needs 2P={2 * order} <= 2N_s-1, i\.e\. at least "
                rf"N_s={order + 1} Gauss nodes per dimension; got N_s={n_nodes} "
                rf"\(exact to degree 2N_s-1={2 * n_nodes - 1}\)")
    with pytest.raises(pce.PCEError, match=expected):
        pce.project(np.ones(rule.n_nodes), rule, basis)
    # the smallest sufficient rule is accepted, and allow_aliasing skips the check
    enough = pce.gauss_rule(["legendre"], n=order + 1)
    pce.project(np.ones(enough.n_nodes), enough, basis)
    pce.project(np.ones(rule.n_nodes), rule, basis, allow_aliasing=True)


def test_too_few_nodes_in_one_dimension_names_that_dimension() -> None:
    rule = pce.gauss_rule(["legendre", "hermite"], n=[5, 2])
    basis = pce.total_degree(["legendre", "hermite"], order=3)
    with pytest.raises(pce.PCEError, match=r"order P=3 in dimension 1 needs .* got N_s=2"):
        pce.project(np.ones(rule.n_nodes), rule, basis)


@pytest.mark.parametrize(
    ("call", "pattern"),
    [
        (lambda: pce.gauss_rule(["legendre"], n=0), r"n: number of Gauss nodes must be an "
                                                      r"int >= 1; got 0"),
        (lambda: pce.gauss_rule(["legendre"] * 2, n=[3]), r"n: got 1 node counts for 2 families"),
        (lambda: pce.total_degree(["legendre"], order=-1), r"order: polynomial order P must be "
                                                             r"an int >= 0; got -1"),
        (lambda: pce.total_degree(["legendre"], order=2.5), r"got 2\.5"),
        (lambda: pce.total_degree(["legendre"], order=2, q=1.5), r"q: hyperbolic truncation "
                                                                  r"needs 0 < q <= 1; got 1\.5"),
        (lambda: pce.smolyak_rule(["legendre"] * 2, level=0), r"level: Smolyak level must be "
                                                               r"an int >= 1; got 0"),
        (lambda: pce.smolyak_rule(["legendre"] * 2, level=2, growth="cubic"),
         r"growth: unknown growth rule 'cubic'"),
        (lambda: pce.project(np.ones(5), pce.gauss_rule(["hermite"], n=5),
                             pce.total_degree(["legendre"], order=2)),
         r"rule/basis: the quadrature families \['hermite'\] differ from the basis families "
         r"\['legendre'\]"),
        (lambda: pce.project(np.ones((4, 3)), pce.gauss_rule(["legendre"], n=5),
                             pce.total_degree(["legendre"], order=2)),
         r"values: leading axis must index the 5 nodes/samples.*got shape \(4, 3\)"),
        (lambda: pce.PolynomialChaos(np.ones(3), pce.total_degree(["legendre"], order=3)),
         r"coefficients: leading axis must have the basis' N_P=4 terms; got shape \(3,\)"),
        (lambda: pce.total_degree(["legendre"] * 2, order=2).evaluate(np.zeros((4, 3))),
         r"xi: expected shape \(n, M=2\).*got \(4, 3\)"),
        (lambda: pce.regress(np.zeros((3, 1)), np.ones(3), pce.total_degree(["legendre"], 3)),
         r"needs at least 4 samples .*got 3"),
        (lambda: pce.regress(np.zeros((6, 1)), np.ones(6), pce.total_degree(["legendre"], 3)),
         r"rank-deficient \(rank 1 < N_P=4\)"),
        (lambda: pce.PolynomialChaos(np.ones(2), pce.total_degree(["legendre"], 1)).sample(-2),
         r"n: number of samples must be an int >= 0; got -2"),
    ],
)
def test_argument_errors_name_the_argument(call, pattern) -> None:
    with pytest.raises(pce.PCEError, match=pattern):
        call()


def test_covariance_too_large_to_allocate_is_refused() -> None:
    pc = pce.PolynomialChaos(np.ones((2, 300, 400)), pce.total_degree(["legendre"], order=1))
    with pytest.raises(pce.PCEError, match=r"cov: the covariance of F=120000 field points needs "
                                           r"107 GiB \(> max_bytes=16 GiB\); use cov_trace\(\)"):
        pc.cov()
    assert pc.cov_trace() == pytest.approx(120000.0)
    with pytest.raises(pce.PCEError, match="F=120000"):
        pc.cov(max_bytes=2**20)


def test_pce_error_is_a_value_error() -> None:
    assert issubclass(pce.PCEError, ValueError)
