"""Inputs an independent fuzz of pinnpce.pce flagged: each now gives a PCEError or the right number.

Silently wrong numbers come first (a narrow skewed measure taken as symmetric, digits
lost in a Laguerre recurrence, a dropped imaginary part, a NaN integral, a multi-index
of the wrong length), then raw exceptions that are now one-line PCEErrors naming the
argument.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce


def _one_line_naming(exc: pytest.ExceptionInfo, argument: str) -> None:
    message = str(exc.value)
    assert "\n" not in message
    assert message.startswith(argument), message


def _narrow_skewed_family(width: float) -> tuple[pce.OrthonormalFamily, np.ndarray, np.ndarray]:
    """The measure ∝ t² dt on [0, width] (skewed; all recurrence terms ~width), on a grid."""
    t = np.linspace(0.0, 1.0, 401)
    nodes, weights = width * t, t**2 / np.sum(t**2)
    a, b = pce.stieltjes_recurrence(nodes, weights, 12)
    family = pce.family_from_recurrence(a, b, "narrow_skewed", "t^2 on [0, w]", (0.0, width),
                                        lambda rng, shape: width * rng.random(shape))
    return family, nodes, weights


@pytest.mark.parametrize("width", [1e-9, 1e-6, 1.0])
def test_a_narrow_skewed_measure_is_not_taken_as_symmetric(width) -> None:
    family, nodes, weights = _narrow_skewed_family(width)
    xi, w = pce.gauss_rule_1d(family, 5)
    for k in range(10):  # a 5-point Gauss rule is exact to degree 9
        np.testing.assert_allclose(w @ xi**k, weights @ nodes**k, rtol=1e-10)


def test_a_symmetric_measure_still_gets_mirrored_nodes() -> None:
    t = np.linspace(-1.0, 1.0, 301)
    a, b = pce.stieltjes_recurrence(1e-9 * t, 1.0 + t**2, 10)  # symmetric, narrow
    family = pce.family_from_recurrence(a, b, "narrow_symmetric", "", (-1e-9, 1e-9),
                                        lambda rng, shape: rng.random(shape))
    xi, _ = pce.gauss_rule_1d(family, 6)
    assert np.array_equal(xi, -xi[::-1])


def test_laguerre_with_a_tiny_shape_keeps_its_first_recurrence_term() -> None:
    for shape in (1e-12, 1e-300, 3e-8):
        a, b = pce.laguerre_family(shape).recurrence_coefficients(3)
        assert b[1] == shape and a[0] == shape
        assert b[2] == 2.0 * (1.0 + shape)


def test_complex_values_are_refused_not_truncated() -> None:
    rule = pce.gauss_rule(["legendre"], n=3)
    basis = pce.total_degree(["legendre"], order=2)
    with pytest.raises(pce.PCEError, match=r"complex values \(the imaginary part would be "
                                           r"dropped\)") as exc:
        pce.project(np.ones(3) + 1j, rule, basis)
    _one_line_naming(exc, "values:")
    with pytest.raises(pce.PCEError, match="complex"):
        rule.integrate(np.ones(3) * (1 + 0j))
    with pytest.raises(pce.PCEError, match="complex"):
        pce.PolynomialChaos(np.ones(3) + 2j, basis)
    with pytest.raises(pce.PCEError, match="complex"):
        basis.evaluate(np.zeros((2, 1)) + 1j)


def test_integrate_refuses_non_finite_values_and_names_them() -> None:
    rule = pce.gauss_rule(["legendre"], n=5)
    with pytest.raises(pce.PCEError, match=r"^values: 1 non-finite entry \(NaN/inf\); the first "
                                           r"is at index \(2,\) \(node 2\)") as exc:
        rule.integrate([1, 2, np.nan, 4, 5])
    _one_line_naming(exc, "values:")
    with pytest.raises(pce.PCEError, match=r"values: 2 non-finite entries.*index \(3, 1\)"):
        rule.integrate(np.array([[0, 0], [0, 0], [0, 0], [0, np.inf], [-np.inf, 0]]))
    assert rule.integrate([1, 1, 1, 1, 1]) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("beta", [[1], [1, 2, 3], [-1, 0], [0.5, 1], [[1, 1]], "ab", None])
def test_is_exact_for_wants_one_non_negative_integer_per_dimension(beta) -> None:
    rule = pce.gauss_rule(["legendre", "hermite"], n=2)
    with pytest.raises(pce.PCEError, match=r"^multi_index: expected M=2 non-negative integer "
                                           r"exponents|^multi_index: expected a numeric"):
        rule.is_exact_for(beta)
    assert rule.is_exact_for([3, 3]) and not rule.is_exact_for([4, 0])
    assert rule.is_exact_for(np.array([1.0, 2.0]))


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: pce.smolyak_rule(["legendre"] * 2, 2, rule=None), "rule:"),
    (lambda: pce.smolyak_rule(["legendre"] * 2, 2, rule=[None, "gauss"]), "rule:"),
    (lambda: pce.smolyak_rule(["legendre"] * 2, 2, growth=None), "growth:"),
    (lambda: pce.smolyak_rule(["legendre"] * 2, 2, growth=["slow"]), "growth:"),
    (lambda: pce.project(np.ones(3), None, pce.total_degree(["legendre"], 1)), "rule:"),
    (lambda: pce.project(np.ones(3), pce.gauss_rule(["legendre"], 3), None), "basis:"),
    (lambda: pce.regress(np.zeros((3, 1)), np.ones(3), "legendre"), "basis:"),
    (lambda: pce.check_exactness(pce.gauss_rule(["legendre"], 3), [1]), "basis:"),
    (lambda: pce.PolynomialChaos(np.ones(2), None), "basis:"),
    (lambda: pce.get_family("legendre").evaluate(np.zeros(3), -1), "degree:"),
    (lambda: pce.get_family("legendre").evaluate(np.zeros(3), 2.0), "degree:"),
    (lambda: pce.get_family("legendre").evaluate("x", 2), "xi:"),
    (lambda: pce.get_family("legendre").recurrence_coefficients(-2), "n:"),
    (lambda: pce.evaluate_with_derivative(pce.get_family("hermite"), np.zeros(2), -1),
     "degree:"),
    (lambda: pce.monomial_matrix(pce.get_family("hermite"), "3"), "degree:"),
    (lambda: pce.monomial_matrix("hermite-ish", 3), "family:"),
    (lambda: pce.gauss_rule(["legendre"], 5).integrate([[1], [2, 3], [1], [1], [1]]),
     "values:"),
    (lambda: pce.Basis.from_multi_indices(["legendre"] * 2, [[0, 0], [1]]), "multi_indices:"),
    (lambda: pce.Basis.from_multi_indices(["legendre"], [[0], [None]]), "multi_indices:"),
    (lambda: pce.tensor_rule([(np.zeros(2), np.ones(3))]), "rules:"),
    (lambda: pce.tensor_rule(None), "rules:"),
    (lambda: pce.gauss_rule_1d(None, 3), "family:"),
    (lambda: pce.total_degree(["legendre"], 2, q=np.array([0.5, 1.0])), "q:"),
    (lambda: pce.total_degree(["legendre"], 2, q=True), "q:"),
    (lambda: pce.normalised_weights(["a", "b"]), "weights:"),
    (lambda: pce.stieltjes_recurrence([[0, 1], [2]], [1, 1], 1), "nodes:"),
    (lambda: pce.family_from_recurrence([0, "x"], [1, 1], "f", "", (-1, 1), np.zeros), "a:"),
    (lambda: pce.register_family("legendre"), "family:"),
    (lambda: pce.project(np.ones(3), pce.gauss_rule(["legendre"], 3),
                         pce.total_degree(["legendre"], 1), allow_aliasing=np.ones(2)),
     "allow_aliasing:"),
    (lambda: pce.PolynomialChaos(np.ones(2), pce.total_degree(["legendre"], 1)).save(None),
     "path:"),
    (lambda: pce.PolynomialChaos(np.ones(2), pce.total_degree(["legendre"], 1)).save(
        "x.h5", attrs=[1]), "attrs:"),
    (lambda: pce.PolynomialChaos.load(3), "path:"),
    (lambda: pce.QuadratureRule(None, np.ones(1), ("legendre",), (1,), 1, "a rule"), "nodes:"),
    (lambda: pce.QuadratureRule(np.zeros((2, 1)), np.ones(3), ("legendre",), (1,), 1, ""),
     "nodes, weights:"),
    (lambda: pce.QuadratureRule(np.zeros((1, 1)), [np.nan], ("legendre",), (1,), 1, ""),
     "weights:"),
    (lambda: pce.QuadratureRule(np.zeros((1, 1)), [1.0], ("legendre",), 1, 1, ""),
     "degree_per_dimension:"),
    (lambda: pce.register_family_factory("jacobi"), "factory:"),
])
def test_raw_exceptions_are_now_one_line_pce_errors(call, argument) -> None:
    with pytest.raises(pce.PCEError) as exc:
        call()
    _one_line_naming(exc, argument)


@pytest.mark.parametrize("rng", ["abc", 1.5, -3, [1, "x"], object()])
def test_sample_refuses_what_is_not_a_generator_or_a_seed(rng) -> None:
    basis = pce.total_degree(["legendre"], order=2)
    pc = pce.PolynomialChaos(np.ones(3), basis)
    with pytest.raises(pce.PCEError, match=r"^rng: expected a numpy\.random\.Generator, a "
                                           r"non-negative int seed or None") as exc:
        pc.sample(3, rng=rng)
    _one_line_naming(exc, "rng:")
    xi, _ = pc.sample(3, rng=np.random.SeedSequence(4))
    assert np.array_equal(xi, pc.sample(3, rng=np.random.default_rng(np.random.SeedSequence(4)))[0])


def _family(name: str, recurrence, support=(-1.0, 1.0)) -> pce.OrthonormalFamily:
    return pce.OrthonormalFamily(name=name, distribution="test", recurrence=recurrence,
                                 support=support, sampler=lambda rng, shape: rng.random(shape))


@pytest.mark.parametrize(("recurrence", "pattern"), [
    (lambda n: (np.full(n, np.nan), np.ones(n)), "must return finite a_k"),
    (lambda n: (np.zeros(n), np.r_[1.0, np.full(n - 1, np.nan)]), "must return finite a_k"),
    (lambda n: (np.zeros(n), np.r_[1.0, np.full(n - 1, np.inf)]), "must return finite a_k"),
    (lambda n: (np.zeros(n), np.r_[1.0, -np.ones(n - 1)]), "b_k > 0"),
    (lambda n: (np.zeros(n + 1), np.ones(n + 1)), r"recurrence\(8\) must return two \(8,\)"),
    (lambda n: 1 / 0, r"recurrence\(8\) of 'bad_recurrence' failed: ZeroDivisionError"),
])
def test_register_family_refuses_a_broken_recurrence(recurrence, pattern) -> None:
    with pytest.raises(pce.PCEError, match=pattern) as exc:
        pce.register_family(_family("bad_recurrence", recurrence))
    _one_line_naming(exc, "family")
    assert "bad_recurrence" not in pce.FAMILIES


@pytest.mark.parametrize("support", [(1.0, -1.0), (0.0, 0.0), (np.nan, 1.0), (0.0,), "ab", None])
def test_a_family_needs_an_ordered_support(support) -> None:
    with pytest.raises(pce.PCEError, match=r"support must be \(lower, upper\) with lower < upper"):
        _family("bad_support", lambda n: (np.zeros(n), np.ones(n)), support=support)


def test_cov_refuses_a_max_bytes_that_is_not_a_number() -> None:
    pc = pce.PolynomialChaos(np.ones((2, 3)), pce.total_degree(["legendre"], 1))
    with pytest.raises(pce.PCEError, match=r"^max_bytes: expected a number of bytes >= 0"):
        pc.cov(max_bytes="1GB")
