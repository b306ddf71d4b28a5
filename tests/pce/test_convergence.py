"""Exact reproduction of polynomials, spectral convergence for exp(aξ), Taylor–Green amplitude."""

from __future__ import annotations

from fractions import Fraction
from math import factorial

import numpy as np
import pytest

from pinnpce import pce


def _monomial_polynomial(rng, dimension: int, degree: int):
    """Random f(ξ) = Σ_{|β| <= degree} a_β ξ^β, coefficients (n_terms,), exponents (n_terms, M)."""
    exponents = pce.total_degree_indices(dimension, degree)
    coefficients = rng.standard_normal(len(exponents))

    def f(xi: np.ndarray) -> np.ndarray:
        return np.prod(xi[:, None, :] ** exponents[None], axis=2) @ coefficients

    return f


@pytest.mark.parametrize("families", [["legendre"], ["hermite"], ["legendre", "hermite"],
                                      ["legendre"] * 3, ["hermite"] * 3])
@pytest.mark.parametrize("order", [1, 3, 5])
def test_total_degree_polynomials_are_reproduced_exactly(families, order) -> None:
    rng = np.random.default_rng(order)
    f = _monomial_polynomial(rng, len(families), order)
    basis = pce.total_degree(families, order)
    rules = [pce.gauss_rule(families, n=order + 1)]
    if len(families) > 1:
        rules.append(pce.smolyak_rule(families, level=order + 1))
    probe = np.stack([np.clip(rng.standard_normal(200), -1, 1) if fam == "legendre"
                      else rng.standard_normal(200) for fam in families], axis=1)
    for rule in rules:
        pc = pce.project(f(rule.nodes), rule, basis)
        scale = np.abs(f(probe)).max()
        np.testing.assert_allclose(pc(probe), f(probe), rtol=0, atol=1e-12 * scale)
    fitted = pce.regress(probe, f(probe), basis)
    np.testing.assert_allclose(fitted(probe[:20]), f(probe[:20]), atol=1e-12 * scale)


def _exp_moments(family: str, a: float) -> tuple[float, float]:
    if family == "legendre":  # ξ ~ U[-1, 1]
        mean, second = np.sinh(a) / a, np.sinh(2 * a) / (2 * a)
        return mean, second - mean**2
    # ξ ~ N(0, 1): exp(aξ) is lognormal
    return np.exp(a**2 / 2), np.exp(a**2) * np.expm1(a**2)


@pytest.mark.parametrize(("family", "orders", "max_slope"),
                         [("legendre", range(1, 7), np.log(0.05)),
                          ("hermite", range(1, 11), np.log(0.4))])
def test_exp_moments_converge_spectrally(family, orders, max_slope) -> None:
    a = 1.0
    mean, var = _exp_moments(family, a)
    mean_err, var_err = [], []
    for order in orders:
        rule = pce.gauss_rule([family], n=order + 1)
        pc = pce.project(np.exp(a * rule.nodes[:, 0]), rule, pce.total_degree([family], order))
        mean_err.append(abs(float(pc.mean()) - mean) / mean)
        var_err.append(abs(float(pc.var()) - var) / var)
    p = np.asarray(list(orders), dtype=float)
    for errors in (np.array(mean_err), np.array(var_err)):
        keep = errors > 1e-14  # before the rounding floor
        assert keep.sum() >= 5
        slope = np.polyfit(p[keep], np.log(errors[keep]), 1)[0]
        assert slope < max_slope, f"log-error slope {slope:.3f} per order: not spectral"
        ratios = errors[keep][1:] / errors[keep][:-1]
        # spectral (faster than any geometric rate): successive ratios shrink
        assert np.all(np.diff(ratios) < 0), f"error ratios {ratios} do not decrease"
    assert var_err[-1] < 1e-6


def _sinhc_difference_series(s: np.ndarray, terms: int = 12) -> np.ndarray:
    """sinh(2s)/(2s) - (sinh(s)/s)² = Σ_{k>=1} d_k s^{2k}, with exact rational d_k."""
    out = np.zeros_like(s)
    for k in range(1, terms):
        d_k = Fraction(4**k, factorial(2 * k + 1)) - sum(
            Fraction(1, factorial(2 * i + 1) * factorial(2 * (k - i) + 1)) for i in range(k + 1)
        )
        out += float(d_k) * s ** (2 * k)
    return out


def test_taylor_green_amplitude_mean_and_std_match_closed_form() -> None:
    """A(t, ξ) = exp(-2ν(ξ)t), ν = 0.01(1 + 0.2ξ), ξ ~ U[-1, 1]; P = 3, N_s = 5.

    With s = 0.004 t: E[A] = e^{-0.02t} sinh(s)/s and
    Var[A] = e^{-0.04t} (sinh(2s)/(2s) - (sinh(s)/s)²), evaluated by its series
    (no cancellation).
    """
    t = np.linspace(0.0, 5.0, 501)
    rule = pce.gauss_rule(["legendre"], n=5)
    nu = 0.01 * (1 + 0.2 * rule.nodes[:, 0])
    amplitude = np.exp(-2 * nu[:, None] * t[None, :])          # (N_s, nt)
    pc = pce.project(amplitude, rule, pce.total_degree(["legendre"], order=3))
    s = 0.004 * t
    sinhc = np.ones_like(s)
    sinhc[1:] = np.sinh(s[1:]) / s[1:]
    mean = np.exp(-0.02 * t) * sinhc
    std = np.sqrt(np.exp(-0.04 * t) * _sinhc_difference_series(s))
    np.testing.assert_allclose(pc.mean(), mean, rtol=1e-10, atol=0)
    np.testing.assert_allclose(pc.std()[1:], std[1:], rtol=1e-10, atol=0)
    assert abs(pc.std()[0]) < 1e-15
