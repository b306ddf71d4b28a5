"""Taylor-Green with an uncertain initial amplitude A_0 (M = 2): closed form and its moments."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.analysis.multi_amplitude import amplitude_moments
from pinnpce.analysis.reference_checks import reference_at_nodes
from pinnpce.config import fill_section
from pinnpce.pdes import get_case, output_grid
from pinnpce.pdes.base import uncertain_parameters
from pinnpce.pdes.navier_stokes import taylor_green_amplitude, taylor_green_fields
from pinnpce.pinn.xi_rules import pce_basis, quadrature_rule
from pinnpce.solvers import resolve_settings

NU, A0 = (0.008, 0.012), (0.9, 1.1)


def test_paper_case_is_unchanged_and_amplitude_scales_the_mode() -> None:
    x, y, t = np.meshgrid(np.linspace(0, 6, 5), np.linspace(0, 6, 4), np.linspace(0, 5, 3))
    paper = get_case("ns")
    assert len(uncertain_parameters(paper)) == 1
    for got, want in zip(paper.exact_solution(x, y, t, 0.01),
                         taylor_green_fields(x, y, taylor_green_amplitude(t, 0.01)), strict=True):
        assert np.array_equal(got, want)  # bitwise the one-parameter closed form
    case = get_case("ns", amplitude_range=list(A0))
    assert [p.name for p in uncertain_parameters(case)] == ["nu", "amplitude"]
    u, v, p = case.exact_solution(x, y, t, 0.01, amplitude=1.05)
    u1, v1, p1 = paper.exact_solution(x, y, t, 0.01)
    np.testing.assert_allclose(u, 1.05 * u1, rtol=1e-15)
    np.testing.assert_allclose(p, 1.05**2 * p1, rtol=1e-15)
    ic = case.initial_condition(x[..., 0], y[..., 0], amplitude=1.05)
    np.testing.assert_allclose(ic["v"], v[..., 0], rtol=1e-15)


@pytest.fixture(scope="module")
def projected():  # noqa: ANN201
    case = get_case("ns", amplitude_range=list(A0))
    rule, basis = quadrature_rule(case, {"n_nodes": 5}), pce_basis(case, {"order": 3})
    grid = output_grid(case, {"nx": 8, "ny": 8, "nt": 11})
    settings = resolve_settings(case, fill_section("reference", {"method": "closed_form"}))
    nodes = reference_at_nodes(case, rule, grid, settings).node_fields
    pc = pce.project(nodes, rule, basis)
    fields = {"coefficients": np.asarray(pc.coefficients), "multi_indices": basis.multi_indices}
    return case, grid, settings, fields


def test_closed_form_amplitude_moments_match_the_formula(projected) -> None:  # noqa: ANN001
    case, grid, settings, fields = projected
    out = amplitude_moments("ns", case, grid, fields, settings, 15, [1.0, 5.0])
    t = grid["t"][1:]
    decay = (np.exp(-2 * NU[0] * t) - np.exp(-2 * NU[1] * t)) / (2 * t * (NU[1] - NU[0]))
    decay2 = (np.exp(-4 * NU[0] * t) - np.exp(-4 * NU[1] * t)) / (4 * t * (NU[1] - NU[0]))
    mean_a0, mean_a0_sq = 1.0, 1.0 + 0.1**2 / 3  # A_0 ~ U[0.9, 1.1]
    np.testing.assert_allclose(out.exact_mean[1:], mean_a0 * decay, rtol=1e-13)
    np.testing.assert_allclose(out.exact_std[1:], np.sqrt(mean_a0_sq * decay2 - decay**2),
                               rtol=1e-9)
    metrics = out.metrics()
    assert metrics["ns.amplitude.mean_rel_max"] < 1e-10  # the projection of the closed form
    assert metrics["ns.amplitude.std_rel_max"] < 1e-6
    assert metrics["ns.amplitude.within_1pct"] == 1.0 and "ns.amplitude.std_rel_at_t5" in metrics


def test_a_wrong_expansion_misses_the_1pct_target(projected) -> None:  # noqa: ANN001
    case, grid, settings, fields = projected
    wrong = {**fields, "coefficients": fields["coefficients"] * np.r_[1.0, 1.0, 1.03,
                                                                      np.ones(7)][:, None, None,
                                                                                  None, None]}
    metrics = amplitude_moments("ns", case, grid, wrong, settings, 15, []).metrics()
    assert metrics["ns.amplitude.mean_rel_max"] < 1e-10  # the mean is c_0 alone
    assert metrics["ns.amplitude.std_rel_max"] > 0.01 and metrics["ns.amplitude.within_1pct"] == 0
