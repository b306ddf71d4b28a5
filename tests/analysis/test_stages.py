"""The decay and validate stages end to end on a briefly trained PINN, for every case.

The PINN is the real network trained for a few steps by the train stage (its
accuracy is irrelevant here); the reference is the reference stage. What is
checked: the contract (outputs, datasets, metric keys of docs/ARCHITECTURE.md),
that the numbers are the quantities the docstrings define (recomputed here from
the artifacts), and the error messages of bad inputs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.analysis import AnalysisError, l2_norm, spacetime_weights
from pinnpce.config import fill_section
from pinnpce.io import read_artifact
from pinnpce.pdes import get_case, output_grid
from pinnpce.solvers import reference_solution
from pinnpce.stages import decay, project, reference, train, validate

PDE = {"burgers": {"nu_range": [0.008, 0.012]}, "kdv": {"nu_range": [0.8, 1.2]},
       "ns": {"nu_range": [0.008, 0.012]}}
GRID = {"burgers": {"nx": 32, "nt": 51}, "kdv": {"nx": 32, "nt": 41},
        "ns": {"nx": 8, "ny": 8, "nt": 11}}
ORDER = {"burgers": 3, "kdv": 2, "ns": 3}
TINY_PINN = {"hidden": [12, 12], "fourier_modes": 2, "n_interior": 100, "n_ic": 16, "n_bc": 8,
             "batch_interior": 64, "batch_ic": 16, "batch_bc": 8, "steps": 10, "log_every": 5,
             "val_every": 1000, "val_nx": 8, "val_nt": 5, "checkpoint_every": 1000}
VALIDATE = {"mc_samples": 300, "mc_seeds": 2, "reference_mc_samples": 40,
            "reference_mc_seeds": 2, "mc_chunk": 150, "mc_stride": {"t": 5, "x": 2, "y": 2},
            "times": [1.0], "quadrature_sweep": [2, 3, 4], "fine_nodes": 12, "max_degree": 8}


@pytest.fixture(scope="module", params=["burgers", "kdv", "ns"])
def pipeline(request, tmp_path_factory):
    """Train (10 steps), reference, project, decay and validate one case in a temp folder."""
    case = request.param
    root: Path = tmp_path_factory.mktemp(case)
    quadrature = {"family": "legendre", "n_nodes": 5}
    pce_params = {"order": ORDER[case], **quadrature}
    files = {name: root / name for name in (
        "model.pt", "log.h5", "fields.h5", "reference.h5", "decay.h5", "validation.h5")}
    train.run(case, {"pde": PDE[case], "pinn": TINY_PINN, "quadrature": quadrature, "seed": 0,
                     "device": "cpu"}, {},
              {"model": files["model.pt"], "log_h5": files["log.h5"],
               "metrics": root / "train.json"})
    reference.run(case, {"pde": PDE[case], "quadrature": quadrature, "grid": GRID[case],
                         "reference": {}}, {},
                  {"fields": files["reference.h5"], "metrics": root / "reference.json"})
    project.run(case, {"pde": PDE[case], "pce": pce_params, "grid": GRID[case]},
                {"model": files["model.pt"]},
                {"fields": files["fields.h5"], "metrics": root / "project.json"})
    decay_params = {"pde": PDE[case], "decay": {"n_nodes": 12, "max_degree": 8},
                    "grid": GRID[case], "reference": {}}
    decay_metrics = decay.run(case, decay_params, {"model": files["model.pt"]},
                              {"decay": files["decay.h5"], "metrics": root / "decay.json"})
    validate_params = {"pde": PDE[case], "pce": pce_params, "grid": GRID[case],
                       "validate": VALIDATE, "seed": 0}
    inputs = {"model": files["model.pt"], "fields": files["fields.h5"],
              "reference": files["reference.h5"]}
    validate_metrics = validate.run(case, validate_params, inputs,
                                    {"validation": files["validation.h5"],
                                     "metrics": root / "validate.json"})
    return {"case": case, "root": root, "files": files, "decay": decay_metrics,
            "validate": validate_metrics, "validate_params": validate_params,
            "inputs": inputs}


def test_metric_keys_of_the_contract_for_every_case(pipeline):
    case, root = pipeline["case"], pipeline["root"]
    metrics = pipeline["decay"] | pipeline["validate"]
    required = ["decay.r_fit", "mc.mean_rel", "mc.std_rel", "pinn.Ep", "pinn.val_rel_l2",
                "pce.mean_rel_l2_max", "pce.std_rel_l2_max", "budget.truncation",
                "budget.quadrature_max", "budget.pinn_term", "budget.bound", "budget.measured",
                "budget.measured_l1", "budget.l1_bound", "budget.epsilon_P",
                "mc.mean_rel_seed_std", "mc.reference_mean_rel", "assume.aliasing_safe",
                "assume.r", "decay.norm_degree_0", "decay.decades", "pinn.Ep_u",
                "decay.norm_ratio_max"]
    missing = [k for k in required if f"{case}.{k}" not in metrics]
    assert not missing
    assert all(key.startswith(f"{case}.") for key in metrics)
    assert all(np.isfinite(v) for k, v in metrics.items() if "noise_floor" not in k)
    assert json.loads((root / "decay.json").read_text()) == pytest.approx(pipeline["decay"])
    assert json.loads((root / "validate.json").read_text()) == pytest.approx(pipeline["validate"])


def test_decay_artifact_matches_a_direct_projection(pipeline):
    case, files = pipeline["case"], pipeline["files"]
    art = read_artifact(files["decay.h5"], "decay", ("degree", "pinn_norms", "reference_norms"))
    pde_case = get_case(case, **PDE[case])
    grid = output_grid(pde_case, GRID[case])
    rule, basis = pce.gauss_rule(["legendre"], 12), pce.total_degree(["legendre"], 8)
    values = reference_solution(pde_case, pde_case.parameter.from_standard(rule.nodes[:, 0]),
                                grid, fill_section("reference", {}))
    coefficients = pce.project(values, rule, basis).coefficients
    np.testing.assert_allclose(art["reference_norms"],
                               l2_norm(coefficients, spacetime_weights(grid)), rtol=1e-10)
    assert art["degree"].tolist() == list(range(9))
    assert art.attrs["r_fit"] == pytest.approx(pipeline["decay"][f"{case}.decay.r_fit"])
    assert "trapezoid" in art.attrs["norm"]
    resolved = art["reference_norms"] > 1e-12 * art["reference_norms"][0]
    ratio = art["pinn_norms"][resolved] / art["reference_norms"][resolved]
    assert pipeline["decay"][f"{case}.decay.norm_ratio_max"] == pytest.approx(ratio.max())
    # The paper's normalisation: Legendre polynomials orthonormal under dxi on [-1, 1],
    # psi_k = sqrt((2k + 1)/2) P_k, c_k = int w psi_k dxi = 2 sum_j omega_j w_j psi_k(xi_j).
    legendre = np.polynomial.legendre.legvander(rule.nodes[:, 0], 8) * np.sqrt(
        (2 * np.arange(9) + 1) / 2)
    lebesgue = 2 * np.einsum("j,jk,j...->k...", rule.weights, legendre, values)
    np.testing.assert_allclose(l2_norm(lebesgue, spacetime_weights(grid)),
                               decay.LEBESGUE_FACTOR * art["reference_norms"], rtol=1e-8,
                               atol=1e-14 * art["reference_norms"][0])
    for k in range(9):
        assert pipeline["decay"][f"{case}.decay.norm_degree_{k}_lebesgue"] == pytest.approx(
            decay.LEBESGUE_FACTOR * art["pinn_norms"][k], rel=1e-14)
    if case == "ns":
        assert art["pinn_amplitude_norms"].shape == (9,)


def test_validation_artifact_holds_what_the_metrics_summarise(pipeline):
    case, files, metrics = pipeline["case"], pipeline["files"], pipeline["validate"]
    art = read_artifact(files["validation.h5"], "validation")
    fields = read_artifact(files["fields.h5"], "pce_fields")
    ref = read_artifact(files["reference.h5"], "reference_fields")
    grid = output_grid(get_case(case, **PDE[case]), GRID[case])
    weights = spacetime_weights(grid)
    node_err = l2_norm(fields["node_fields"] - ref["node_fields"], weights)
    assert metrics[f"{case}.pinn.Ep"] == pytest.approx(node_err.max(), rel=1e-12)
    assert art.attrs["epsilon_P"] == pytest.approx(metrics[f"{case}.budget.bound"])
    assert art.attrs["epsilon_P"] == pytest.approx(metrics[f"{case}.budget.epsilon_P"])
    assert art.attrs["epsilon_P_rms"] == pytest.approx(
        art.attrs["epsilon_P"] / np.sqrt(metrics[f"{case}.budget.domain_measure"]))
    assert art["mc_pinn_mean"].shape[0] == VALIDATE["mc_seeds"]
    assert "| bound = ε_P |" in art.attrs["budget_table"] and art.attrs["verdict"] in (
        art.attrs["budget_table"])
    assert art["mc_mean_rel"].mean() == pytest.approx(metrics[f"{case}.mc.field_mean_rel"
                                                              if case == "ns"
                                                              else f"{case}.mc.mean_rel"])
    assert np.nanmax(art["mean_rel_l2_t"]) == pytest.approx(
        metrics[f"{case}.pce.mean_rel_l2_max"])
    late = grid["t"] >= min(VALIDATE["times"])
    for name in ("mean", "std"):
        assert metrics[f"{case}.pce.{name}_rel_l2_max_from_t1"] == pytest.approx(
            np.nanmax(art[f"{name}_rel_l2_t"][late]))
    assert metrics[f"{case}.pce.std_rel_l2_max_from_t1"] <= metrics[f"{case}.pce.std_rel_l2_max"]
    assert art["node_rel_l2_t"].shape == (5, len(grid["t"]))
    assert not list(pipeline["root"].glob(".validation.h5.mc_*"))  # checkpoints removed
    assert art["budget_truncation_by_order"].shape == (8,)
    assert np.all(np.diff(np.log(art["budget_truncation_by_order"][:5])) < 0)
    # Monte Carlo of the reference against its own quadrature moments: at the noise level
    noise = np.linalg.norm(art["mc_reference_std"][0]) / np.sqrt(
        VALIDATE["reference_mc_samples"]) / np.linalg.norm(art["mc_reference_mean"][0])
    assert np.all(art["mc_reference_mean_rel"] < 6 * noise)
    if case == "ns":
        for name in ("amplitude_pce_mean", "amplitude_mc_mean", "amplitude_pce_std",
                     "amplitude_mc_std"):
            assert art[name].shape == art["amplitude_t"].shape
        assert f"{case}.mc.reference_field_mean_rel" in metrics


def test_taylor_green_reference_amplitude_moments_are_closed_form(pipeline):
    if pipeline["case"] != "ns":
        pytest.skip("Taylor-Green only")
    art = read_artifact(pipeline["files"]["validation.h5"], "validation")
    t = art["amplitude_t"]
    a = 0.004 * t
    mean = np.exp(-0.02 * t) * np.where(a > 0, np.sinh(a) / np.where(a > 0, a, 1.0), 1.0)
    np.testing.assert_allclose(art["reference_amplitude_pce_mean"], mean, rtol=1e-10)
    se = art["reference_amplitude_mc_std_runs"] / np.sqrt(VALIDATE["reference_mc_samples"])
    assert np.all(np.abs(art["reference_amplitude_mc_mean_runs"] - mean) <= 5 * se + 1e-15)


def test_bad_inputs_name_the_key_and_the_fix(pipeline, tmp_path):
    case, inputs = pipeline["case"], pipeline["inputs"]
    outputs = {"validation": tmp_path / "v.h5", "metrics": tmp_path / "m.json"}
    params = dict(pipeline["validate_params"])
    with pytest.raises(ValueError, match=rf"{case}\.validate\.mc_sample: unknown key"):
        validate.run(case, params | {"validate": {"mc_sample": 3}}, inputs, outputs)
    with pytest.raises(AnalysisError, match="max_degree=2 must exceed pce.order"):
        validate.run(case, params | {"validate": VALIDATE | {"max_degree": 2}}, inputs, outputs)
    with pytest.raises(AnalysisError, match="rerun the train stage"):
        validate.run(case, params | {"pde": {"nu_range": [1.0, 2.0]}}, inputs, outputs)
    with pytest.raises(AnalysisError, match="n_nodes >= 9"):
        decay.run(case, {"pde": PDE[case], "decay": {"n_nodes": 5, "max_degree": 8},
                         "grid": GRID[case]}, {"model": inputs["model"]},
                  {"decay": tmp_path / "d.h5", "metrics": tmp_path / "d.json"})
    with pytest.raises(AnalysisError, match="another 't' grid"):
        validate.run(case, params | {"grid": {**GRID[case], "nt": 7}}, inputs, outputs)
    assert not outputs["validation"].exists()


def test_interpolated_monte_carlo_reproduces_the_direct_one(pipeline, tmp_path):
    """mc_evaluation: interpolant (the default) against direct, the same draws: every
    non-timing metric to 1e-9 relative, the interpolants measured and reported."""
    case, metrics = pipeline["case"], pipeline["validate"]
    params = dict(pipeline["validate_params"])
    direct = validate.run(case, params | {"validate": VALIDATE | {"mc_evaluation": "direct"}},
                          pipeline["inputs"], {"validation": tmp_path / "v.h5",
                                               "metrics": tmp_path / "m.json"})
    timing = ("seconds", "interpolation_")
    shared = [k for k in direct if not any(t in k for t in timing)]
    assert shared and set(shared) <= set(metrics)
    for key in shared:
        assert metrics[key] == pytest.approx(direct[key], rel=1e-9, abs=1e-15), key
    for label in ("pinn", "reference"):
        assert metrics[f"{case}.validate.mc_{label}_interpolation_deviation"] <= 1e-12
        assert metrics[f"{case}.validate.mc_{label}_interpolation_degree"] in (16, 32, 64, 128,
                                                                               256)
        assert f"{case}.validate.mc_{label}_interpolation_degree" not in direct
    art = read_artifact(pipeline["files"]["validation.h5"], "validation")
    assert art.attrs["mc_pinn_evaluation"].startswith("Chebyshev interpolant in xi of degree")


def test_monte_carlo_field_function_equals_the_surrogate_evaluation(pipeline):
    """The pressure-free fast path (raw network outputs) gives exactly ``evaluate``'s values."""
    from pinnpce.analysis import surrogate_components_function
    from pinnpce.pinn.surrogate import load_surrogate

    case = pipeline["case"]
    surrogate = load_surrogate(pipeline["files"]["model.pt"])
    grid = output_grid(surrogate.case, GRID[case])
    xi = np.array([[-0.7], [0.1], [0.9]])
    velocity = [i for i, c in enumerate(surrogate.case.components) if c != "p"]
    np.testing.assert_array_equal(surrogate_components_function(surrogate, grid, velocity)(xi),
                                  surrogate.evaluate(grid, xi)[:, velocity])


def test_decay_of_a_polynomial_in_xi_network_is_reported_not_fitted(tmp_path):
    """pinn.pce_output: 2 makes the network exactly quadratic in ξ: the stage must finish,
    fitting the PINN on degrees 1..2 (and saying so), with round-off norms above degree 2."""
    case = "ns"
    quadrature = {"family": "legendre", "n_nodes": 5}
    train.run(case, {"pde": PDE[case], "pinn": {**TINY_PINN, "pce_output": 2},
                     "quadrature": quadrature, "seed": 0, "device": "cpu"}, {},
              {"model": tmp_path / "model.pt", "log_h5": tmp_path / "log.h5",
               "metrics": tmp_path / "train.json"})
    metrics = decay.run(case, {"pde": PDE[case], "decay": {"n_nodes": 12, "max_degree": 8},
                               "grid": GRID[case], "reference": {}},
                        {"model": tmp_path / "model.pt"},
                        {"decay": tmp_path / "decay.h5", "metrics": tmp_path / "decay.json"})
    assert metrics["ns.decay.r_fit_min_degree"] == 1.0
    art = read_artifact(tmp_path / "decay.h5", "decay")
    assert "degrees 1..2" in art.attrs["pinn_fit_note"]
    norms = art["pinn_norms"]
    assert norms[2] > 1e6 * norms[3:].max()
    expected = np.log(norms[1] / norms[2]) / np.log(3.0 / 2.0)  # two points: exact slope
    np.testing.assert_allclose(metrics["ns.decay.r_fit"], expected, rtol=1e-10)
