"""The Chebyshev interpolant in ξ that the Monte Carlo checks evaluate (closed forms).

* e^{aξ} on [-1, 1] has the Chebyshev series I_0(a) + 2 Σ_j I_j(a) T_j(ξ) (modified
  Bessel functions): the interpolant's coefficients are these to round-off;
* a polynomial of degree ≤ 16 is reproduced exactly at the first degree tried;
* |ξ| (not analytic) never reaches 1e-12 by degree 256, and a frequency aliased at every
  interpolation point fails the independent check: None, the caller evaluates the model
  directly;
* a shifted interval, the nested doubling (each model evaluation once), and the errors.

M = 2 (the tensor interpolant): e^{aξ_1 + bξ_2} has the outer product of the two Bessel
series as coefficients, reached at degree 32 in ξ_1 and 16 in ξ_2 (each axis doubles on its
own); the Cole-Hopf Burgers solution in (ν, a) to 1e-12 at independent draws; each tensor
node evaluated once; |ξ_2| and a node budget too small give None.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import iv

from pinnpce.analysis.spacetime_norms import AnalysisError
from pinnpce.analysis.xi_interpolation import (
    chebyshev_interpolant,
    lobatto_points,
    tensor_chebyshev_interpolant,
)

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


CHECK_2 = np.random.default_rng(11).uniform(-1.0, 1.0, (64, 2))


class Counting2:
    """ξ (b, 2) -> (b, 3) field ``f(ξ_1, ξ_2) g``, counting the ξ it was asked for."""

    def __init__(self, f):
        self.f, self.seen = f, []
        self.g = np.array([1.0, -2.0, 0.5])

    def __call__(self, xi):
        xi = np.asarray(xi, dtype=np.float64).reshape(-1, 2)
        self.seen.extend(map(tuple, xi.tolist()))
        return self.f(xi[:, 0], xi[:, 1])[:, None] * self.g[None]


def _bessel_series(a: float, n: int) -> np.ndarray:
    j = np.arange(n + 1)
    return np.where(j == 0, 1.0, 2.0) * iv(j, a)


def test_tensor_exponential_coefficients_are_the_outer_bessel_series():
    a, b = 1.7, 0.3
    fn = Counting2(lambda x1, x2: np.exp(a * x1 + b * x2))
    interp = tensor_chebyshev_interpolant(fn, [-1.0, -1.0], [1.0, 1.0], CHECK_2)
    # xi_1 as in M = 1 (degree 16: 2 I_14(1.7) = 2.4e-12 too large); xi_2: 2 I_6(0.3) = 3e-8
    # is too large at degree 8, 2 I_14(0.3) = 5e-25 passes at 16
    assert interp is not None and interp.degrees == (32, 16)
    # nested doubling per axis: every tensor node evaluated once
    assert interp.evaluations == 33 * 17 + len(CHECK_2) == len(fn.seen) == len(set(fn.seen))
    expected = np.outer(_bessel_series(a, 32), _bessel_series(b, 16))
    np.testing.assert_allclose(interp.coefficients[..., 0], expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(interp.coefficients[..., 1], -2.0 * expected, rtol=0,
                               atol=3e-14)
    xi = np.random.default_rng(3).uniform(-1.0, 1.0, (2000, 2))
    np.testing.assert_allclose(interp(xi), fn(xi), rtol=0, atol=1e-13 * 2 * np.exp(a + b))
    assert interp.max_deviation <= 1e-12


def test_tensor_interpolant_of_the_cole_hopf_burgers_solution():
    """u(x, t; nu, a) = 2 pi nu e sin(pi x) / (a + e cos(pi x)), e = e^{-pi^2 nu (t - 5)}, on
    nu in [0.008, 0.012], a in [1.9, 2.5] (config/ablations/burgers_m2.yaml): analytic in both,
    with a pole at a = -e cos(pi x) <= 1.81 near the box; within 1e-12 at 2000 draws."""
    x, t = np.linspace(-1.0, 1.0, 17), np.linspace(0.0, 5.0, 11)
    xx, tt = np.meshgrid(x, t, indexing="ij")

    def burgers(xi):
        nu, a = xi[:, :1, None], xi[:, 1:, None]
        e = np.exp(-np.pi**2 * nu * (tt - 5.0))
        return 2.0 * np.pi * nu * e * np.sin(np.pi * xx) / (a + e * np.cos(np.pi * xx))

    low, high = np.array([0.008, 1.9]), np.array([0.012, 2.5])
    rng = np.random.default_rng(5)
    check = low + (high - low) * rng.uniform(size=(64, 2))
    interp = tensor_chebyshev_interpolant(burgers, low, high, check)
    assert interp is not None and max(interp.degrees) <= 64
    draws = low + (high - low) * rng.uniform(size=(2000, 2))
    truth = burgers(draws)
    assert np.max(np.abs(interp(draws) - truth)) <= 1e-12 * np.max(np.abs(truth))
    with pytest.raises(AnalysisError, match="outside the interpolation box"):
        interp(np.array([[0.013, 2.0]]))


def test_tensor_interpolant_refuses_a_kink_and_a_small_budget():
    kink = Counting2(lambda x1, x2: np.exp(x1) * np.abs(x2))
    assert tensor_chebyshev_interpolant(kink, [-1.0, -1.0], [1.0, 1.0], CHECK_2) is None
    smooth = Counting2(lambda x1, x2: np.exp(1.7 * x1 + 0.3 * x2))
    # needs 33 x 17 = 561 nodes; a budget of 300 allows 17 x 17 only
    assert tensor_chebyshev_interpolant(smooth, [-1.0, -1.0], [1.0, 1.0], CHECK_2,
                                        max_points=300) is None
    assert tensor_chebyshev_interpolant(smooth, [-1.0, -1.0], [1.0, 1.0], CHECK_2,
                                        max_points=80) is None  # 9 x 9 = 81 > 80: none tried
    with pytest.raises(AnalysisError, match="finite box"):
        tensor_chebyshev_interpolant(smooth, [-1.0, -np.inf], [1.0, 1.0], CHECK_2)
