"""Space-aggregated Sobol indices: PCE coefficients and pick-freeze against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.analysis.multi_validation import xi_sampler
from pinnpce.analysis.sobol import pce_space_sobol, pick_freeze_sobol
from pinnpce.analysis.sobol_study import compare_sobol
from pinnpce.stages.figures import figure_applies

#: f(ξ; x) = g1(x) ξ1 + g2(x) ξ2 + g12(x) ξ1 ξ2, ξ ~ U[-1, 1]^2 (Var ξ = 1/3, Var ξ1ξ2 = 1/9).
X = np.linspace(0.0, 1.0, 8, endpoint=False)
G1, G2, G12 = 1.0 + X, 2.0 - X, 0.5 * np.cos(2 * np.pi * X)


def _model(xi: np.ndarray) -> np.ndarray:
    """``xi (b, 2) -> (b, 1, 2, nx)``: two 'times', the second with the roles of g1, g2 swapped."""
    a, b = xi[:, :1], xi[:, 1:]
    t0 = G1 * a + G2 * b + G12 * a * b
    t1 = G2 * a + G1 * b + G12 * a * b
    return np.stack([t0, t1], axis=1)[:, None] + 3.0  # a mean, which the pilot removes


def _exact() -> tuple[np.ndarray, np.ndarray]:
    v1, v2, v12 = np.sum(G1**2) / 3, np.sum(G2**2) / 3, np.sum(G12**2) / 9
    total = v1 + v2 + v12
    first = np.array([[v1, v2], [v2, v1]]) / total
    return first, first + v12 / total


def test_pce_indices_of_an_exact_expansion_equal_the_closed_form() -> None:
    basis = pce.total_degree(["legendre", "legendre"], order=2)
    rule = pce.gauss_rule(["legendre", "legendre"], n=3)
    pc = pce.project(_model(rule.nodes), rule, basis)
    first, total = pce_space_sobol(np.asarray(pc.coefficients), basis.multi_indices)
    exact_first, exact_total = _exact()
    np.testing.assert_allclose(first, exact_first, rtol=1e-12)
    np.testing.assert_allclose(total, exact_total, rtol=1e-12)
    # at one point in x the aggregate is PolynomialChaos.sobol's pointwise index
    single = pce.PolynomialChaos(np.asarray(pc.coefficients)[..., 3:4], basis).sobol()
    one, _ = pce_space_sobol(np.asarray(pc.coefficients)[..., 3:4], basis.multi_indices)
    np.testing.assert_allclose(one, single["first"][:, 0, :, 0], rtol=1e-12)


def test_pick_freeze_interval_covers_the_exact_indices_and_is_narrow() -> None:
    est = pick_freeze_sobol(_model, xi_sampler(["legendre", "legendre"]), 2, 40000, 7, 5000)
    exact_first, exact_total = _exact()
    assert np.all(np.abs(est.first - exact_first) <= est.first_halfwidth)
    assert np.all(np.abs(est.total - exact_total) <= est.total_halfwidth)
    assert np.all(est.first_halfwidth < 0.02) and np.all(est.total_halfwidth < 0.02)
    # the interval excludes a wrong answer (no interval that covers everything)
    assert np.any(np.abs(est.first - (exact_first + 0.05)) > est.first_halfwidth)


def test_compare_sobol_flags_a_wrong_expansion() -> None:
    """A PCE whose a-coefficients are off leaves the interval: within_ci is 0, not always 1."""
    families = ["legendre", "legendre"]
    basis = pce.total_degree(families, order=2)
    rule = pce.gauss_rule(families, n=3)
    nodes = _model(rule.nodes)
    good = pce.project(nodes, rule, basis)
    coefficients = np.asarray(good.coefficients).copy()
    fields = {"coefficients": coefficients, "multi_indices": basis.multi_indices}
    args = (np.array([0.0, 1.0]), np.array([0, 1]), [0], fields, {"node_fields": nodes}, rule,
            families, _model, xi_sampler(families))
    ok = compare_sobol("toy", ["nu", "a"], *args, n_samples=20000, seed=3, chunk=5000)
    metrics = ok.metrics()
    assert metrics["toy.sobol.within_ci"] == 1.0 and metrics["toy.sobol.reference_within_ci"] == 1.0
    assert metrics["toy.sobol.total_ge_first"] == 1.0
    coefficients[2] *= 1.5  # the α = (0, 1) term (graded order: 0, e1, e2, ...)
    bad = compare_sobol("toy", ["nu", "a"], *args, n_samples=20000, seed=3, chunk=5000).metrics()
    assert bad["toy.sobol.within_ci"] == 0.0 and bad["toy.sobol.max_dev_over_halfwidth"] > 1
    assert bad["toy.sobol.reference_within_ci"] == 1.0
    assert "toy.sobol.first_a_t1" in bad and "toy.sobol.mc_total_nu_halfwidth_t0" in bad


@pytest.mark.parametrize("m_gt_1", [True, False])
def test_sobol_figure_only_for_multi_parameter_cases(m_gt_1: bool) -> None:
    runs = {"burgers": ("train", "reference", "project", "validate")}
    assert figure_applies("fig_sobol_burgers", runs, ("burgers",) if m_gt_1 else ()) is m_gt_1
    assert figure_applies("fig_forward_burgers", runs, ("burgers",) if m_gt_1 else ())


def test_burgers_m2_closed_form_projection_is_within_its_pick_freeze_interval() -> None:
    """Burgers (nu, a) through sobol_for_validation: the closed form projected on a 6 x 6 Gauss
    rule (order 5) against pick-freeze of the same closed form (Cole-Hopf, exact)."""
    from pinnpce.analysis.reference_checks import reference_at_nodes
    from pinnpce.analysis.settings import ValidationSettings
    from pinnpce.analysis.sobol_study import sobol_for_validation
    from pinnpce.config import fill_section
    from pinnpce.pdes import get_case, output_grid
    from pinnpce.pinn.xi_rules import pce_basis, quadrature_rule
    from pinnpce.solvers import resolve_settings

    case = get_case("burgers", a_range=[1.9, 2.5])
    rule, basis = quadrature_rule(case, {"n_nodes": 6}), pce_basis(case, {"order": 5})
    grid = output_grid(case, {"nx": 32, "nt": 11})
    settings = resolve_settings(case, fill_section("reference", {"method": "closed_form"}))
    nodes = reference_at_nodes(case, rule, grid, settings).node_fields
    fields = {"coefficients": np.asarray(pce.project(nodes, rule, basis).coefficients),
              "multi_indices": basis.multi_indices}
    cfg = ValidationSettings.from_section(fill_section("validate", {
        "times": [1, 5], "mc_samples": 6000, "mc_stride": {"t": 1, "x": 1}}),
        "burgers.validate")
    out = sobol_for_validation("burgers", case, grid, cfg, fields, {"node_fields": nodes}, rule,
                               settings, seed=0)
    metrics = out.metrics()
    assert out.parameters == ("nu", "a") and out.times.tolist() == [1.0, 5.0]
    assert metrics["burgers.sobol.within_ci"] == 1.0
    assert metrics["burgers.sobol.total_ge_first"] == 1.0
    np.testing.assert_allclose(out.pce_first, out.reference_first, atol=1e-12)
    # both parameters matter: first indices well inside (0, 1), and they sum to below 1
    assert np.all((out.pce_first > 0.2) & (out.pce_first < 0.8))
    assert np.all(out.pce_first.sum(axis=0) <= 1.0 + 1e-12)
