"""reference_solution (all methods agree where they overlap) and the reference stage artifact."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.config import fill_section
from pinnpce.io import read_artifact
from pinnpce.pdes import get_case, output_grid
from pinnpce.solvers import reference_solution, resolve_settings
from pinnpce.stages import reference as reference_stage


def ref(**settings):
    """The reference section with the schema's defaults for every key not given."""
    return fill_section("reference", settings)


@pytest.mark.parametrize("name, grid, method, tol", [
    ("burgers", {"nx": 64, "nt": 26}, "spectral", 5e-11),
    ("burgers", {"nx": 100, "nt": 26}, "spectral", 5e-11),   # not a divisor: interpolation
    ("burgers", {"nx": 64, "nt": 26}, "fd", 1e-2),           # first order, dt = 0.005, nx = 512
    ("ns", {"nx": 16, "ny": 16, "nt": 6}, "spectral", 1e-12),
    ("ns", {"nx": 16, "ny": 12, "nt": 6}, "spectral", 1e-12),  # rectangular output grid
])
def test_numerical_methods_match_closed_forms(name, grid, method, tol) -> None:
    case = get_case(name)
    g = output_grid(case, grid)
    nu = case.parameter.from_standard(np.array([-1.0, 0.3, 1.0]))
    exact = reference_solution(case, nu, g, ref(method="closed_form"))
    settings = ref(method=method, chunk=2, **({"dt": 0.05} if name == "ns" else {}))
    numeric = reference_solution(case, nu, g, settings)
    assert numeric.shape == exact.shape == (3, len(case.components), grid["nt"],
                                            *[grid[f"n{s}"] for s in case.space_names])
    assert np.abs(numeric - exact).max() < tol


def test_kdv_reference_is_resolved_in_space_and_time() -> None:
    case = get_case("kdv")
    g = output_grid(case, {"nx": 64, "nt": 11})
    nu = np.array([0.8, 1.2])
    default = reference_solution(case, nu, g, ref())
    finer = reference_solution(case, nu, g, ref(nx=512, dt=0.0025))
    resolved = resolve_settings(case, ref())
    assert (resolved.method, resolved.nx, resolved.dt) == ("spectral", 256, 0.005)
    np.testing.assert_allclose(reference_solution(case, nu, g, ref(chunk=1)), default,
                               rtol=0, atol=1e-15)  # chunking does not change the batch result
    assert np.abs(default - finer).max() < 1e-8
    np.testing.assert_allclose(default[:, 0, 0], np.broadcast_to(
        case.initial_condition(g["x"])["u"], (2, 64)), atol=1e-15)


def test_settings_errors_name_the_key() -> None:
    kdv, burgers = get_case("kdv"), get_case("burgers")
    with pytest.raises(ValueError, match=r"kdv.reference: unknown key\(s\) 'steps'"):
        resolve_settings(kdv, {**ref(), "steps": 3})
    with pytest.raises(ValueError, match=r"kdv.reference: missing key\(s\) chunk"):
        resolve_settings(kdv, {k: v for k, v in ref().items() if k != "chunk"})
    with pytest.raises(ValueError, match="case 'kdv' has no ClosedForm"):
        resolve_settings(kdv, ref(method="closed_form"))
    with pytest.raises(ValueError, match="case 'kdv' has no UpwindBurgersForm"):
        resolve_settings(kdv, ref(method="fd"))
    with pytest.raises(ValueError, match="reference.dt"):
        resolve_settings(burgers, {**ref(), "dt": -1.0})
    with pytest.raises(ValueError, match="periodic grid"):
        reference_solution(burgers, 0.01, {"t": np.linspace(0, 1, 3), "x": np.linspace(0, 4, 8)},
                           ref())
    with pytest.raises(ValueError, match=r"parameter nu must be > 0"):
        reference_solution(burgers, np.array([0.01, -0.001]), output_grid(burgers, {"nx": 8,
                                                                                  "nt": 2}), ref())
    with pytest.raises(ValueError, match="grid lacks"):
        reference_solution(burgers, 0.01, {"t": np.linspace(0, 1, 3)}, ref())


def test_reference_stage_writes_nodes_fields_and_moments(tmp_path) -> None:
    params = {"pde": {"nu_range": [0.8, 1.2]}, "quadrature": {"family": "legendre", "n_nodes": 4},
              "grid": {"nx": 32, "nt": 11}, "reference": {}}
    outputs = {"fields": tmp_path / "reference.h5", "metrics": tmp_path / "metrics.json"}
    metrics = reference_stage.run("kdv", params, {}, outputs)
    art = read_artifact(outputs["fields"], "reference_fields",
                        ("t", "x", "nodes", "weights", "node_fields", "mean", "std"))
    rule = pce.gauss_rule(["legendre"], n=4)
    np.testing.assert_allclose(art["nodes"], rule.nodes)
    case = get_case("kdv", nu_range=(0.8, 1.2))
    grid = output_grid(case, params["grid"])
    expected = reference_solution(case, case.parameter.from_standard(rule.nodes[:, 0]), grid,
                                  ref())
    np.testing.assert_allclose(art["node_fields"], expected, rtol=0, atol=1e-15)
    pc = pce.project(expected, rule, pce.total_degree(["legendre"], order=3))
    np.testing.assert_allclose(art["mean"], pc.mean(), atol=1e-14)
    np.testing.assert_allclose(art["std"], pc.std(), atol=1e-12)
    assert art.attrs["method"] == "spectral" and art.attrs["components"] == ["u"]
    assert art.provenance["config"]["reference"] == {}
    assert json.loads(outputs["metrics"].read_text()) == pytest.approx(metrics)
    assert metrics["kdv.reference.time_error_estimate"] < 1e-8
    assert metrics["kdv.reference.invariant_drift"] < 1e-9


def test_reference_stage_burgers_closed_form(tmp_path) -> None:
    params = {"pde": {}, "quadrature": {"family": "legendre", "n_nodes": 3},
              "grid": {"nx": 16, "nt": 6}, "reference": {"method": "spectral"}}
    outputs = {"fields": tmp_path / "r.h5", "metrics": tmp_path / "m.json"}
    metrics = reference_stage.run("burgers", params, {}, outputs)
    assert metrics["burgers.reference.closed_form_max_abs_error"] < 1e-11
    with pytest.raises(ValueError, match="quadrature.family 'hermite'"):
        reference_stage.run("burgers", {**params, "quadrature": {"family": "hermite"}}, {},
                            outputs)
