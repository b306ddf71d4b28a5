"""Monte Carlo validation and error budget of the *reference* against independent closed forms.

Taylor–Green: A(t; ξ) = exp(−2ν t), ν = 0.01 + 0.002 ξ, ξ ~ U[−1, 1], so
E[A] = e^{−0.02t} sinh(0.004t)/(0.004t) and E[A²] = e^{−0.04t} sinh(0.008t)/(0.008t).
Burgers: the Cole–Hopf solution, integrals over ξ by scipy's adaptive quadrature.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from pinnpce import pce
from pinnpce.analysis import (
    AnalysisError,
    ErrorBudget,
    coefficient_norms_by_degree,
    compare_moments,
    domain_measure,
    evaluate_expansion,
    l1_norm,
    l2_norm,
    measured_surrogate_error,
    pinn_projection_error,
    projection_weight_constants,
    quadrature_coefficient_errors,
    quadrature_refinement,
    run_monte_carlo,
    spacetime_weights,
    strided_grid,
    subsample,
    truncation_tail,
)
from pinnpce.pdes import get_case, output_grid
from pinnpce.pdes.burgers import cole_hopf_solution
from pinnpce.pdes.navier_stokes import taylor_green_fields, taylor_green_mode_amplitude


def amplitude_moments_exact(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a, b = 0.004 * t, 0.008 * t
    mean = np.exp(-0.02 * t) * np.where(a > 0, np.sinh(a) / np.where(a > 0, a, 1), 1.0)
    second = np.exp(-0.04 * t) * np.where(b > 0, np.sinh(b) / np.where(b > 0, b, 1), 1.0)
    return mean, np.sqrt(np.maximum(second - mean**2, 0.0))


def amplitude_field(t: np.ndarray):
    case = get_case("ns")

    def field(xi: np.ndarray) -> np.ndarray:
        nu = case.parameter.from_standard(np.asarray(xi)[:, 0])
        return np.exp(-2.0 * nu[:, None] * t[None, :])[:, None]  # (n, 1, nt)

    return field


def burgers_field(grid: dict):
    case = get_case("burgers")

    def field(xi: np.ndarray) -> np.ndarray:
        nu = case.parameter.from_standard(np.asarray(xi)[:, 0])
        return cole_hopf_solution(grid["x"][None, None, :], grid["t"][None, :, None],
                                  nu[:, None, None])[:, None]

    return field


def test_taylor_green_pce_and_monte_carlo_match_closed_form_moments():
    t = np.linspace(0.0, 5.0, 26)
    field = amplitude_field(t)
    mean, std = amplitude_moments_exact(t)
    rule, basis = pce.gauss_rule(["legendre"], 5), pce.total_degree(["legendre"], 3)
    pc = pce.project(field(rule.nodes), rule, basis)
    np.testing.assert_allclose(pc.mean()[0], mean, rtol=1e-12)
    np.testing.assert_allclose(pc.std()[0, 1:], std[1:], rtol=1e-6)  # truncation at P = 3
    runs = run_monte_carlo(field, n_samples=20000, seeds=[0, 1, 2, 3], chunk=5000)
    assert runs.means.shape == (4, 1, 26)
    standard_error = runs.stds / np.sqrt(runs.n_samples)
    assert np.all(np.abs(runs.means - mean) <= 5 * standard_error + 1e-15)
    comparison = compare_moments(mean[None], std[None], runs)
    # an exact expansion sits at the Monte Carlo noise level, seed by seed
    assert np.all(comparison.mean_rel < 5 * comparison.mean_noise)
    assert np.all(comparison.std_rel < 0.05)
    assert comparison.mean_rel.std() > 0  # the seeds are independent draws
    summary = compare_moments(pc.mean(), pc.std(), runs).summary("ns.mc.")
    assert {"ns.mc.mean_rel", "ns.mc.mean_rel_seed_std", "ns.mc.std_rel_seed_max",
            "ns.mc.mean_noise"} <= set(summary)
    assert summary["ns.mc.mean_rel"] == pytest.approx(np.mean(comparison.mean_rel), rel=1e-6)


def test_taylor_green_amplitude_of_the_exact_fields():
    case = get_case("ns")
    grid = output_grid(case, {"nx": 8, "ny": 8, "nt": 6})
    amplitude = np.exp(-0.02 * grid["t"])
    x, y = np.meshgrid(grid["x"], grid["y"], indexing="ij")
    u, v, _ = taylor_green_fields(x[None], y[None], amplitude[:, None, None])
    np.testing.assert_allclose(case.mode_amplitude(np.stack([u, v]), grid), amplitude,
                               rtol=1e-13)
    sub, index = strided_grid(grid, {"t": 2, "x": 2, "y": 4})
    np.testing.assert_array_equal(sub["t"], grid["t"][[0, 2, 4, 5]])  # T always kept
    np.testing.assert_allclose(taylor_green_mode_amplitude(subsample(np.stack([u, v]), index),
                                                           sub["x"], sub["y"]),
                               amplitude[[0, 2, 4, 5]], rtol=1e-13)
    with pytest.raises(AnalysisError, match="must divide"):
        strided_grid(grid, {"x": 3})


def _burgers_setup():
    grid = output_grid(get_case("burgers"), {"nx": 32, "nt": 21})
    weights = spacetime_weights(grid)
    field = burgers_field(grid)
    fine, fine_basis = pce.gauss_rule(["legendre"], 20), pce.total_degree(["legendre"], 12)
    exact = pce.project(field(fine.nodes), fine, fine_basis).coefficients
    return grid, weights, field, fine, fine_basis, exact


def test_burgers_budget_of_the_reference_matches_quad_integrals():
    """Surrogate = the N_s-node projection of the exact solution (E_p = 0): the measured
    L²(D×Ξ) error equals an independent adaptive-quadrature integral and Parseval's split."""
    grid, weights, field, fine, fine_basis, exact = _burgers_setup()
    order, n_nodes = 3, 5
    rule, basis = pce.gauss_rule(["legendre"], n_nodes), pce.total_degree(["legendre"], order)
    nodes = field(rule.nodes)
    surrogate = pce.project(nodes, rule, basis).coefficients
    measured, measured_l1, ref_norm = measured_surrogate_error(
        field(fine.nodes), evaluate_expansion(surrogate, basis, fine.nodes), fine, weights)

    def squared_error(xi: float) -> float:
        w = field(np.array([[xi]]))
        return 0.5 * float(l2_norm(w - evaluate_expansion(surrogate, basis, np.array([[xi]])),
                                   weights)[0] ** 2)

    quad_value, _ = integrate.quad(squared_error, -1.0, 1.0, epsabs=1e-22, epsrel=1e-11)
    assert measured == pytest.approx(np.sqrt(quad_value), rel=1e-6)
    # Parseval: ‖w − ŵ‖² = T_P² + Σ_{|α|≤P} ‖c_α − ĉ_α‖²
    _, norms = coefficient_norms_by_degree(exact, fine_basis, weights)
    e_q = quadrature_coefficient_errors(exact[: order + 1], nodes, rule, basis, weights)
    assert measured == pytest.approx(np.sqrt(truncation_tail(norms, order) ** 2
                                             + np.sum(e_q**2)), rel=1e-8)
    # the bound of eq. total_error_simplified with E_p = 0 holds, as does the Corollary
    m_alpha, lam = projection_weight_constants(rule, basis)
    assert lam == pytest.approx(1.0, abs=1e-12)  # Σ_j |ω_j Ψ_α(ξ_j)| ≤ 1, = 1 at α = 0
    mu = domain_measure(grid)
    assert mu == pytest.approx(4.0 * 5.0)
    budget = ErrorBudget.assemble(
        order=order, n_nodes=n_nodes, n_terms=len(basis), truncation=truncation_tail(norms, order),
        truncation_fit=np.nan, c_r=np.nan, r=np.nan,
        refinement=quadrature_refinement(field, lambda n: pce.gauss_rule(["legendre"], n),
                                         [3, 5], exact[: order + 1], basis, weights, 0.0),
        quadrature_max=float(e_q.max()), quadrature_total=float(np.sqrt(np.sum(e_q**2))),
        Ep=0.0, M_alpha=m_alpha, Lambda=lam, pinn_projection=0.0, measured=measured,
        measured_coefficients=measured, reference_norm=ref_norm, measured_l1=measured_l1,
        domain_measure=mu)
    assert budget.bound >= measured and budget.bound_measured_terms >= measured
    assert measured_l1 <= budget.l1_bound
    assert measured_l1 <= np.sqrt(mu) * measured * (1 + 1e-12)  # Cauchy–Schwarz, exact
    assert budget.n_terms == ErrorBudget.n_terms_for(1, order) == 4


def test_truncation_and_quadrature_terms_vanish_at_geometric_rates():
    grid, weights, field, fine, fine_basis, exact = _burgers_setup()
    _, norms = coefficient_norms_by_degree(exact, fine_basis, weights)
    tails = np.array([truncation_tail(norms, p) for p in range(9)])
    ratios = tails[1:] / tails[:-1]
    assert np.all(ratios < 0.35) and np.all(ratios > 0.05)  # ~0.2 per degree (analytic map)
    basis = pce.total_degree(["legendre"], 3)
    refinement = quadrature_refinement(field, lambda n: pce.gauss_rule(["legendre"], n),
                                       [2, 3, 4, 5, 6, 7, 8], exact[:4], basis, weights,
                                       floor=1e-12 * norms[0])
    assert np.all(np.diff(np.log(refinement.max_error)) < -1.0)  # > e-fold per node
    assert refinement.geometric_rate > 1.5 and refinement.kappa > 5.0
    assert refinement.total_error[-1] < 1e-6 * refinement.total_error[0]


def test_paper_M_alpha_term_underestimates_a_constant_pinn_error():
    """A PINN error ε constant in ξ shifts ĉ_0 by ε: ‖ĉ_0 − c_0‖ = E_p > M_α E_p = max_j ω_j E_p,
    while the corrected Λ E_p (Λ = max_α Σ_j |ω_j Ψ_α(ξ_j)|) bounds it."""
    grid = output_grid(get_case("burgers"), {"nx": 16, "nt": 11})
    weights = spacetime_weights(grid)
    rule, basis = pce.gauss_rule(["legendre"], 5), pce.total_degree(["legendre"], 3)
    exact = burgers_field(grid)(rule.nodes)
    offset = np.broadcast_to(1e-3 * np.cos(np.pi * grid["x"]), exact.shape[1:])[None]
    e_p = float(l2_norm(offset[0], weights))
    projected = pinn_projection_error(exact, exact + offset, rule, basis, weights)
    m_alpha, lam = projection_weight_constants(rule, basis)
    assert projected == pytest.approx(e_p, rel=1e-12)
    assert m_alpha * e_p < projected <= lam * e_p * (1 + 1e-12)
    assert float(l1_norm(offset[0], weights)) <= np.sqrt(domain_measure(grid)) * e_p


def test_burgers_monte_carlo_of_the_reference_matches_quad_moments():
    grid = output_grid(get_case("burgers"), {"nx": 16, "nt": 6})
    field = burgers_field(grid)
    case = get_case("burgers")
    x, t = grid["x"][None, :], grid["t"][:, None]

    def moment(power: int) -> np.ndarray:
        def integrand(xi: float) -> np.ndarray:
            return 0.5 * cole_hopf_solution(x, t, case.parameter.from_standard(xi)) ** power

        return integrate.quad_vec(integrand, -1.0, 1.0, epsabs=1e-15, epsrel=1e-12)[0]

    mean = moment(1)
    std = np.sqrt(np.maximum(moment(2) - mean**2, 0.0))
    runs = run_monte_carlo(field, n_samples=4000, seeds=[5, 6], chunk=1000)
    se = runs.stds[:, 0] / np.sqrt(runs.n_samples)
    assert np.all(np.abs(runs.means[:, 0] - mean) <= 5 * se + 1e-14)
    rule, basis = pce.gauss_rule(["legendre"], 5), pce.total_degree(["legendre"], 3)
    pc = pce.project(field(rule.nodes), rule, basis)
    np.testing.assert_allclose(pc.mean()[0], mean, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(pc.std()[0], std, rtol=1e-3, atol=1e-9)
    comparison = compare_moments(mean[None], std[None], runs)
    assert np.all(comparison.mean_rel < 5 * comparison.mean_noise)


def test_taylor_green_budget_matches_closed_form_integral():
    """‖A − Â_P‖_{L²([0,T]×Ξ)} of the P = 3, N_s = 5 projection of A = exp(−2νt) against
    scipy's double integral, and the truncation tail T_P against Parseval's remainder."""
    t = np.linspace(0.0, 5.0, 51)
    weights = spacetime_weights({"t": t})
    field = amplitude_field(t)
    rule, basis = pce.gauss_rule(["legendre"], 5), pce.total_degree(["legendre"], 3)
    surrogate = pce.project(field(rule.nodes), rule, basis).coefficients
    fine = pce.gauss_rule(["legendre"], 15)
    measured, _, _ = measured_surrogate_error(
        field(fine.nodes), evaluate_expansion(surrogate, basis, fine.nodes), fine, weights)

    def squared(xi: float) -> float:
        diff = field(np.array([[xi]])) - evaluate_expansion(surrogate, basis, np.array([[xi]]))
        return 0.5 * float(l2_norm(diff, weights)[0] ** 2)

    exact = np.sqrt(integrate.quad(squared, -1.0, 1.0, epsabs=0.0, epsrel=1e-7, limit=200)[0])
    assert 1e-12 < measured == pytest.approx(exact, rel=1e-4)
    fine_basis = pce.total_degree(["legendre"], 10)
    _, norms = coefficient_norms_by_degree(pce.project(field(fine.nodes), fine, fine_basis)
                                           .coefficients, fine_basis, weights)
    # A is analytic: the error is the tail beyond P (quadrature at N_s = 5 is ~1e-13 smaller)
    assert measured == pytest.approx(truncation_tail(norms, 3), rel=1e-4)


def test_monte_carlo_checkpoint_resumes_to_the_uninterrupted_result(tmp_path):
    t = np.linspace(0.0, 5.0, 6)
    field = amplitude_field(t)
    seeds = [3, 4, 5]
    whole = run_monte_carlo(field, n_samples=500, seeds=seeds, chunk=200)
    calls = {"n": 0}

    def failing(xi: np.ndarray) -> np.ndarray:
        calls["n"] += 1
        if calls["n"] > 5:  # 3 chunks per run: dies during the second run
            raise KeyboardInterrupt
        return field(xi)

    checkpoint = tmp_path / "mc.npz"
    with pytest.raises(KeyboardInterrupt):
        run_monte_carlo(failing, 500, seeds, 200, checkpoint=checkpoint, checkpoint_key="m1")
    assert checkpoint.exists()
    calls["n"] = -100  # the resumed call may evaluate again
    resumed = run_monte_carlo(failing, 500, seeds, 200, checkpoint=checkpoint,
                              checkpoint_key="m1")
    assert calls["n"] == -100 + 6  # runs 2 and 3 only (3 chunks each)
    np.testing.assert_array_equal(resumed.means, whole.means)
    np.testing.assert_array_equal(resumed.stds, whole.stds)
    calls["n"] = -100
    run_monte_carlo(failing, 500, seeds, 200, checkpoint=checkpoint, checkpoint_key="m2")
    assert calls["n"] == -100 + 9  # another key: everything recomputed
