"""Discretized Stieltjes, the family it builds, monomial form and derivatives of a family."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.pce.discrete_measure import (
    effective_sample_size,
    family_from_recurrence,
    stieltjes_recurrence,
)
from pinnpce.pce.family_polynomials import evaluate_with_derivative, monomial_matrix

LEGENDRE = pce.get_family("legendre")
HERMITE = pce.get_family("hermite")


def test_stieltjes_on_a_gauss_legendre_grid_gives_the_legendre_recurrence() -> None:
    nodes, weights = np.polynomial.legendre.leggauss(200)
    a, b = stieltjes_recurrence(nodes, weights, 12)
    a_ref, b_ref = LEGENDRE.recurrence_coefficients(12)
    np.testing.assert_allclose(a, a_ref, atol=1e-14)
    np.testing.assert_allclose(b, b_ref, rtol=1e-13)


def test_stieltjes_on_a_gauss_hermite_grid_gives_the_hermite_recurrence() -> None:
    nodes, weights = np.polynomial.hermite_e.hermegauss(80)
    a, b = stieltjes_recurrence(nodes, weights, 10)
    np.testing.assert_allclose(a, 0.0, atol=1e-13)
    np.testing.assert_allclose(b, [1.0, *range(1, 10)], rtol=1e-12)


@pytest.mark.parametrize("width", [1.0, 1e-3, 1e-7])
def test_stieltjes_keeps_its_accuracy_on_a_narrow_shifted_grid(width: float) -> None:
    nodes, weights = np.polynomial.legendre.leggauss(100)
    a, b = stieltjes_recurrence(0.3 + width * nodes, weights, 8)
    a_ref, b_ref = LEGENDRE.recurrence_coefficients(8)
    np.testing.assert_allclose(a, 0.3 + width * a_ref, rtol=0, atol=1e-14 + 1e-13 * width)
    # the grid points themselves carry a relative rounding of eps·|0.3|/width
    np.testing.assert_allclose(b[1:], width**2 * b_ref[1:], rtol=1e-12 + 1e-14 / width)


def test_stieltjes_refuses_more_coefficients_than_the_measure_has() -> None:
    with pytest.raises(ValueError, match="n: the grid measure has 3 point"):
        stieltjes_recurrence(np.array([0.0, 0.5, 1.0, 2.0]), np.array([1.0, 1.0, 1.0, 0.0]), 4)
    with pytest.raises(ValueError, match="weights"):
        stieltjes_recurrence(np.zeros(3), np.array([1.0, -1.0, 1.0]), 2)
    with pytest.raises(ValueError, match="nodes"):
        stieltjes_recurrence(np.zeros(2), np.ones(3), 1)


def test_effective_sample_size() -> None:
    assert effective_sample_size(np.ones(50)) == pytest.approx(50.0)
    assert effective_sample_size(np.array([0.0, 3.0, 0.0])) == pytest.approx(1.0)
    assert effective_sample_size(np.array([1.0, np.nan])) == 0.0
    assert effective_sample_size(np.zeros(4)) == 0.0


def test_family_from_recurrence_gives_the_gauss_rule_and_refuses_more() -> None:
    a, b = LEGENDRE.recurrence_coefficients(6)
    family = family_from_recurrence(a, b, "copy", "U[-1, 1]", (-1.0, 1.0), LEGENDRE.sampler)
    np.testing.assert_allclose(pce.gauss_rule_1d(family, 6)[0], pce.gauss_rule_1d(LEGENDRE, 6)[0],
                               atol=1e-15)
    with pytest.raises(pce.PCEError, match="only 6 recurrence coefficients"):
        pce.gauss_rule_1d(family, 7)
    with pytest.raises(ValueError, match="b_0 = 1"):
        family_from_recurrence(a, 2 * b, "bad", "", (-1.0, 1.0), LEGENDRE.sampler)


@pytest.mark.parametrize("family", [LEGENDRE, HERMITE])
def test_monomial_matrix_and_derivatives_match_the_family(family: pce.OrthonormalFamily) -> None:
    xi = np.linspace(-0.9, 0.9, 7)
    table = monomial_matrix(family, 5)
    expected = family.evaluate(xi, 5)
    np.testing.assert_allclose(np.vander(xi, 6, increasing=True) @ table.T, expected, atol=1e-12)
    values, slopes = evaluate_with_derivative(family, xi, 5)
    np.testing.assert_allclose(values, expected, atol=1e-13)
    derivative = np.vander(xi, 5, increasing=True) @ (table[:, 1:] * np.arange(1, 6)).T
    np.testing.assert_allclose(slopes, derivative, atol=1e-11)
