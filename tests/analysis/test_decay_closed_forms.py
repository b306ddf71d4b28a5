"""Coefficient decay of the closed forms against independent integrals (scipy quad over ξ)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, special

from pinnpce import pce
from pinnpce.analysis import (
    AnalysisError,
    aliasing_safe,
    coefficient_norms_by_degree,
    fit_algebraic_decay,
    fit_geometric_decay,
    noise_floor_degree,
    project_coefficients,
    spacetime_weights,
)
from pinnpce.pdes import get_case, output_grid
from pinnpce.pdes.burgers import cole_hopf_solution


def psi(k: int, xi: np.ndarray) -> np.ndarray:
    """Orthonormal Legendre for U[-1, 1], written independently of pinnpce.pce."""
    return np.sqrt(2 * k + 1) * special.eval_legendre(k, xi)


def burgers_field(grid: dict) -> callable:
    case = get_case("burgers")

    def field(xi: np.ndarray) -> np.ndarray:
        nu = case.parameter.from_standard(np.asarray(xi)[:, 0])
        u = cole_hopf_solution(grid["x"][None, None, :], grid["t"][None, :, None],
                               nu[:, None, None])
        return u[:, None]

    return field


def quad_coefficients(grid: dict, degree: int) -> np.ndarray:
    """c_k(x, t) = (1/2) ∫_{-1}^{1} u(x, t; ν(ξ)) Ψ_k(ξ) dξ by adaptive quadrature."""
    case = get_case("burgers")
    x, t = grid["x"][None, :], grid["t"][:, None]

    def integrand(xi: float) -> np.ndarray:
        return 0.5 * cole_hopf_solution(x, t, case.parameter.from_standard(xi)) * psi(degree, xi)

    value, _ = integrate.quad_vec(integrand, -1.0, 1.0, epsabs=1e-15, epsrel=1e-12)
    return value[None]  # (1, nt, nx)


def test_burgers_reference_decay_matches_quad_integrals():
    grid = output_grid(get_case("burgers"), {"nx": 16, "nt": 11})
    weights = spacetime_weights(grid)
    rule = pce.gauss_rule(["legendre"], 15)
    basis = pce.total_degree(["legendre"], 10)
    coefficients = project_coefficients(burgers_field(grid)(rule.nodes), rule, basis)
    degrees, norms = coefficient_norms_by_degree(coefficients, basis, weights)
    dx, t = grid["x"][1] - grid["x"][0], grid["t"]
    expected = np.array([
        np.sqrt(integrate.trapezoid(np.sum(quad_coefficients(grid, k)[0] ** 2, axis=1) * dx, t))
        for k in range(11)
    ])
    np.testing.assert_array_equal(degrees, np.arange(11))
    np.testing.assert_allclose(norms, expected, rtol=1e-7, atol=1e-14)
    # four orders of magnitude over |α| = 0..6 at least: the map is analytic
    assert norms[6] < 1e-4 * norms[0]


def test_analytic_map_decays_geometrically_better_than_algebraically():
    grid = output_grid(get_case("burgers"), {"nx": 32, "nt": 26})
    weights = spacetime_weights(grid)
    rule = pce.gauss_rule(["legendre"], 15)
    basis = pce.total_degree(["legendre"], 10)
    coefficients = project_coefficients(burgers_field(grid)(rule.nodes), rule, basis)
    degrees, norms = coefficient_norms_by_degree(coefficients, basis, weights)
    algebraic = fit_algebraic_decay(degrees, norms, min_degree=2)
    geometric = fit_geometric_decay(degrees, norms, min_degree=2)
    assert geometric.residual_rms < 0.2 * algebraic.residual_rms
    assert algebraic.rate > 5.0  # steep decay: the paper reports r_fit ≈ 6.87 for its PINN
    ratio = np.exp(-geometric.rate)
    consecutive = norms[3:] / norms[2:-1]
    assert consecutive.min() < ratio < consecutive.max()
    np.testing.assert_allclose(geometric.predict(degrees[2:]), norms[2:], rtol=0.5)


def test_taylor_green_amplitude_decay_matches_bessel_closed_form():
    """A = exp(−2νt), ν = 0.01(1 + 0.2ξ): c_k(t) = e^{−0.02t} √(2k+1) i_k(−0.004t) exactly."""
    case = get_case("ns")
    t = np.linspace(0.0, case.T, 51)
    grid = {"t": t}
    rule = pce.gauss_rule(["legendre"], 15)
    basis = pce.total_degree(["legendre"], 10)
    nu = case.parameter.from_standard(rule.nodes[:, 0])
    values = np.exp(-2.0 * nu[:, None] * t[None, :])[:, None]  # (15, 1, nt)
    degrees, norms = coefficient_norms_by_degree(
        project_coefficients(values, rule, basis), basis, spacetime_weights(grid))
    k = np.arange(11)[:, None]
    exact_c = (np.exp(-0.02 * t) * np.sqrt(2 * k + 1) * (-1.0) ** k
               * special.spherical_in(k, 0.004 * t))
    exact = np.sqrt(integrate.trapezoid(exact_c**2, t, axis=1))
    # agreement to round-off of the Gauss sums (~1e-15 of ‖c_0‖) at every degree
    np.testing.assert_allclose(norms, exact, rtol=1e-9, atol=1e-14 * exact[0])
    assert np.sum(exact > 1e-12 * exact[0]) >= 5


def test_noise_floor_and_aliasing_and_fit_errors():
    reference = np.array([1.0, 1e-1, 1e-2, 1e-3, 1e-4])
    pinn = np.array([1.0, 1e-1, 1.1e-2, 5e-3, 5e-3])
    assert noise_floor_degree(pinn, reference) == 3
    assert noise_floor_degree(reference, reference) == 5
    assert aliasing_safe(3, 5) and aliasing_safe(10, 15) and not aliasing_safe(5, 4)
    with pytest.raises(AnalysisError, match="min_degree"):
        fit_algebraic_decay(np.arange(3), np.array([1.0, 0.1, 0.01]), min_degree=2)
