"""The Chebyshev interpolant in ξ that the Monte Carlo checks evaluate (closed forms).

* e^{aξ} on [-1, 1] has the Chebyshev series I_0(a) + 2 Σ_j I_j(a) T_j(ξ) (modified
  Bessel functions): the interpolant's coefficients are these to round-off;
* a polynomial of degree ≤ 16 is reproduced exactly at the first degree tried;
* |ξ| (not analytic) never reaches 1e-12 by degree 256, and a frequency aliased at every
  interpolation point fails the independent check: None, the caller evaluates the model
  directly;
* a shifted interval, the nested doubling (each model evaluation once), and the errors.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import iv

from pinnpce.analysis.spacetime_norms import AnalysisError
from pinnpce.analysis.xi_interpolation import chebyshev_interpolant, lobatto_points

CHECK = np.random.default_rng(7).uniform(-1.0, 1.0, (64, 1))


class Counting:
    """ξ (b, 1) -> (b, 2, 3) field ``f(ξ) g(x)``, counting the ξ it was asked for."""

    def __init__(self, f):
        self.f, self.seen = f, []
        self.g = np.array([[1.0, -2.0, 0.5], [3.0, 0.25, -1.0]])

    def __call__(self, xi):
        xi = np.asarray(xi, dtype=np.float64).reshape(-1)
        self.seen.extend(xi.tolist())
        return self.f(xi)[:, None, None] * self.g[None]


def test_exponential_coefficients_are_the_bessel_series():
    a = 1.7
    fn = Counting(lambda xi: np.exp(a * xi))
    interp = chebyshev_interpolant(fn, -1.0, 1.0, CHECK)
    # degree 16 stops short: its last coefficients 2 I_14(1.7) = 2.4e-12 > 1e-12 x max |c|
    assert interp is not None and interp.degree == 32
    j = np.arange(interp.degree + 1)
    expected = np.where(j == 0, 1.0, 2.0) * iv(j, a)
    np.testing.assert_allclose(interp.coefficients[:, 0, 0], expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(interp.coefficients[:, 1, 2], -expected, rtol=0, atol=1e-14)
    xi = np.random.default_rng(3).uniform(-1.0, 1.0, (1000, 1))
    np.testing.assert_allclose(interp(xi), fn(xi), rtol=0, atol=1e-13 * 3 * np.exp(a))
    assert interp.max_deviation <= 1e-12


def test_polynomial_is_exact_at_the_first_degree_and_points_are_nested():
    fn = Counting(lambda xi: 1.0 - 2.0 * xi**3 + 0.5 * xi**11)
    interp = chebyshev_interpolant(fn, -1.0, 1.0, CHECK)
    assert interp.degree == 16
    assert interp.max_deviation <= 1e-14
    assert interp.evaluations == 17 + len(CHECK) == len(fn.seen)
    # the doubled set's even points are the previous ones: only the new points are evaluated
    exp_fn = Counting(lambda xi: np.exp(1.7 * xi))
    interp = chebyshev_interpolant(exp_fn, -1.0, 1.0, CHECK)
    assert interp.evaluations == len(exp_fn.seen) == 33 + len(CHECK)
    assert len(set(exp_fn.seen)) == len(exp_fn.seen)
    np.testing.assert_allclose(lobatto_points(32)[0::2], lobatto_points(16), atol=1e-15)


def test_shifted_interval_and_the_domain_check():
    low, high = 0.8, 1.2  # e.g. nu on its physical range: 1/nu is analytic there
    fn = Counting(lambda nu: 1.0 / nu)
    check = np.random.default_rng(1).uniform(low, high, (64, 1))
    interp = chebyshev_interpolant(fn, low, high, check)
    assert interp is not None and interp.degree <= 32
    nu = np.linspace(low, high, 101)[:, None]
    np.testing.assert_allclose(interp(nu), fn(nu), rtol=1e-12)
    with pytest.raises(AnalysisError, match="outside the interpolation interval"):
        interp(np.array([[1.3]]))
    with pytest.raises(AnalysisError, match="finite interval"):
        chebyshev_interpolant(fn, -np.inf, 1.0, check)


def test_a_non_analytic_model_is_refused():
    assert chebyshev_interpolant(Counting(np.abs), -1.0, 1.0, CHECK) is None


def test_an_aliased_frequency_is_caught_by_the_independent_check():
    """T_512 equals 1 at the Lobatto points of every degree tried (cos(2πk·512/N) = 1):
    its coefficients look converged at degree 16, the draws between the points see it."""
    aliased = Counting(lambda xi: 1.0 + xi + 1e-6 * np.cos(512 * np.arccos(xi)))
    assert chebyshev_interpolant(aliased, -1.0, 1.0, CHECK) is None
    assert chebyshev_interpolant(Counting(lambda xi: 1.0 + xi), -1.0, 1.0, CHECK) is not None
