"""ε_P of the chance-constraint tightening (eq. smpc_chance_tightened): ``epsilon_p: measured``.

A PINN bias at the constrained output, measured against reference node states, enters
the tightening and restores the risk level that the Φ⁻¹(1 − δ)σ back-off alone misses.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from paper_sections import paper_params, paper_smpc

from pinnpce.io import read_artifact, write_artifact
from pinnpce.pdes import get_case
from pinnpce.smpc.control.problem import ChanceConstraints, measured_output_error
from pinnpce.smpc.experiments.experiment import run_experiment
from pinnpce.smpc.experiments.metrics import experiment_metrics
from pinnpce.smpc.experiments.model_error import measured_epsilon
from pinnpce.stages import smpc as smpc_stage

BIAS = 0.01  # amplitude offset of the biased NS "PINN" (the node spread of A(5) is ~0.01)


def _hand_error(rows: np.ndarray, pred: np.ndarray, ref: np.ndarray, shifts: range) -> np.ndarray:
    """max over nodes i, times k, shifts r of |Σ_m C_jm Δ_{i,k,(m − r) mod n}| / ‖C_j‖."""
    n_s, n_t, n = pred.shape
    out = np.zeros(rows.shape[0])
    for j, row in enumerate(rows):
        for i in range(n_s):
            for k in range(n_t):
                for r in shifts:
                    value = sum(row[m] * (pred[i, k, (m - r) % n] - ref[i, k, (m - r) % n])
                                for m in range(n))
                    out[j] = max(out[j], abs(value))
        out[j] /= np.sqrt(np.sum(row**2))
    return out


def test_measured_output_error_equals_a_hand_computation() -> None:
    rng = np.random.default_rng(3)
    pred, ref = rng.normal(size=(2, 3, 4, 5))
    rows = np.array([[1.0, 0, 0, 0, 0], [0, 0, -2.0, 0, 0], [0.5, 0, 0, 0.5, 0]])
    fixed = measured_output_error(rows, pred, ref)
    moving = measured_output_error(rows, pred, ref, translations=True)
    np.testing.assert_allclose(fixed, _hand_error(rows, pred, ref, range(1)), rtol=1e-13)
    np.testing.assert_allclose(moving, _hand_error(rows, pred, ref, range(5)), rtol=1e-13)
    # a pointwise row: the plain max |Δz| at that point, and over translations at any point
    assert fixed[0] == pytest.approx(np.abs(pred - ref)[..., 0].max(), rel=1e-14)
    assert moving[0] == pytest.approx(np.abs(pred - ref).max(), rel=1e-14)
    assert np.all(moving >= fixed)


def test_measured_output_error_rejects_bad_input() -> None:
    rows = np.eye(3)[:1]
    with pytest.raises(ValueError, match="one shape"):
        measured_output_error(rows, np.zeros((2, 4, 3)), np.zeros((2, 5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        measured_output_error(rows, np.full((2, 4, 3), np.nan), np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match="zero"):
        measured_output_error(np.zeros((1, 3)), np.zeros((2, 4, 3)), np.zeros((2, 4, 3)))


def test_per_row_epsilon_margin_and_validation() -> None:
    rows = np.array([[2.0, 0.0], [0.0, -1.0]])
    cons = ChanceConstraints(rows, np.zeros(2), np.full(2, 0.05), epsilon_p=np.array([0.1, 0.3]))
    np.testing.assert_allclose(cons.error_margin(), [0.2, 0.3])
    np.testing.assert_allclose(cons.with_epsilon(0.5).error_margin(), [1.0, 0.5])
    np.testing.assert_allclose(cons.with_tightening(False).error_margin(), [0.0, 0.0])
    with pytest.raises(ValueError, match="one per row"):
        ChanceConstraints(rows, np.zeros(2), np.full(2, 0.05), epsilon_p=np.ones(3))
    with pytest.raises(ValueError, match=">= 0"):
        ChanceConstraints(rows, np.zeros(2), np.full(2, 0.05), epsilon_p=np.array([0.1, -1.0]))


def _biased_ns(ns_fields: dict, bias: float) -> dict:
    """NS node fields + bias × the Taylor–Green mode in (u, v): amplitude A + bias everywhere."""
    xx, yy = np.meshgrid(ns_fields["x"], ns_fields["y"], indexing="ij")
    mode = np.stack([-np.sin(yy) * np.cos(xx), np.sin(xx) * np.cos(yy)])  # (2, nx, ny)
    out = dict(ns_fields)
    node_fields = np.array(ns_fields["node_fields"], copy=True)
    node_fields[:, :2] += bias * mode[None, :, None]
    out["node_fields"] = node_fields
    return out


def test_burgers_measured_epsilon_covers_translations(burgers_fields: dict) -> None:
    """A bias bump away from the sensors: invisible at the sensor, caught over translations."""
    case = get_case("burgers")
    x = burgers_fields["x"]
    # resolved on the grid (h = 0.125): the shift map drops the Nyquist mode, ~1e-7 here
    bump = 0.02 * np.exp(-((x - 1.5) / 0.3) ** 2)  # sensors at 0.5 and 2.5
    biased = dict(burgers_fields)
    biased["node_fields"] = burgers_fields["node_fields"] + bump
    got = measured_epsilon(case, biased, burgers_fields, paper_smpc("burgers"))
    assert got["epsilon_p"].shape == (2,)  # u <= 0.2 at x = 0.5 and x = 2.5
    np.testing.assert_allclose(got["epsilon_p"], bump.max(), rtol=1e-5)
    sensor = [int(np.argmin(np.abs(x - s))) for s in (0.5, 2.5)]
    np.testing.assert_allclose(got["epsilon_p_untranslated"], bump[sensor], atol=1e-7)
    assert got["epsilon_p_untranslated"].max() < 1e-3 * bump.max()


def _write_pair(tmp_path, fields: dict, reference: dict) -> dict:
    inputs = {"fields": tmp_path / "fields.h5", "reference": tmp_path / "reference.h5"}
    write_artifact(inputs["fields"], "pce_fields", fields, attrs={"case": "ns"})
    write_artifact(inputs["reference"], "reference_fields", reference, attrs={"case": "ns"})
    return inputs


@pytest.fixture(scope="module")
def biased_stage(ns_fields: dict, tmp_path_factory) -> tuple[dict, object]:
    """The smpc stage (the paper's loop, feedback: none) on a biased NS surrogate with the exact
    fields as the reference."""
    tmp_path = tmp_path_factory.mktemp("eps")
    inputs = _write_pair(tmp_path, _biased_ns(ns_fields, BIAS), ns_fields)
    outputs = {"closed_loop": tmp_path / "closed_loop.h5", "metrics": tmp_path / "metrics.json"}
    params = paper_params("ns", "smpc", pde={"nu_range": [0.008, 0.012]},
                          smpc={"n_true": 64, "open_loop": False, "verification": False,
                                "feedback": "none",
                                "chance": {"epsilon_p": "measured", "delta_sweep": []}})
    metrics = smpc_stage.run("ns", params, inputs, outputs)
    art = read_artifact(outputs["closed_loop"], "closed_loop",
                        ("epsilon_p", "constrained_control_eps0", "constrained_rows_true_eps0"))
    assert json.loads(outputs["metrics"].read_text()) == pytest.approx(metrics)
    return metrics, art


def test_measured_epsilon_equals_the_injected_bias(biased_stage) -> None:
    metrics, art = biased_stage
    assert metrics["ns.smpc.epsilon_p"] == pytest.approx(BIAS, rel=1e-9)
    assert metrics["ns.smpc.epsilon_p_row0"] == pytest.approx(BIAS, rel=1e-9)
    np.testing.assert_allclose(art["epsilon_p"], [BIAS], rtol=1e-9)
    assert art.attrs["epsilon_p_source"] == "measured"
    assert art.attrs["epsilon_p"] == pytest.approx([BIAS], rel=1e-9)


def test_epsilon_tightening_restores_the_risk_level(biased_stage) -> None:
    """Biased surrogate: Φ⁻¹(1 − δ)σ alone violates δ; with ‖C‖ε_P it holds; no failed solves."""
    metrics, art = biased_stage
    delta = metrics["ns.smpc.delta"]
    assert metrics["ns.smpc.violation_rate"] <= delta
    assert metrics["ns.smpc.violation_rate_eps0"] > 2 * delta
    assert metrics["ns.smpc.violation_rate_untightened"] >= metrics["ns.smpc.violation_rate_eps0"]
    assert art.attrs["violation_rate_eps0"] == metrics["ns.smpc.violation_rate_eps0"]
    assert metrics["ns.smpc.n_fallback"] == 0
    assert metrics["ns.smpc.n_fallback_tightened_eps0"] == 0


def test_no_eps0_loop_without_error_bound(ns_fields: dict) -> None:
    """ε_P = 0 (exact reference as the surrogate): the ε_P = 0 loop would be the tightened one."""
    case = get_case("ns")
    got = measured_epsilon(case, ns_fields, ns_fields, paper_smpc("ns"))
    np.testing.assert_array_equal(got["epsilon_p"], [0.0])
    exp = run_experiment(case, ns_fields, paper_smpc("ns", {"n_true": 8, "open_loop": False,
                                           "chance": {"delta_sweep": []}}),
                         feedback="none", seed=0, epsilon_p=got["epsilon_p"])
    assert set(exp.constrained) == {"tightened", "untightened"}
    assert experiment_metrics(exp)["ns.smpc.epsilon_p"] == 0.0


def test_reference_on_a_finer_time_grid_is_sampled_exactly(ns_fields: dict, tmp_path) -> None:
    """A reference sharing every fields time (here twice as fine) is taken at those times."""
    t = ns_fields["t"]
    fine_t = np.linspace(t[0], t[-1], 2 * t.size - 1)
    nu = get_case("ns").parameter.from_standard(ns_fields["nodes"][:, 0])
    xx, yy = np.meshgrid(ns_fields["x"], ns_fields["y"], indexing="ij")
    amp = np.exp(-2 * nu[:, None] * fine_t[None])[:, :, None, None]
    u, v = -amp * np.sin(yy) * np.cos(xx), amp * np.sin(xx) * np.cos(yy)
    fine = {**ns_fields, "t": fine_t, "node_fields": np.stack([u, v, 0 * u], axis=1)}
    inputs = _write_pair(tmp_path, _biased_ns(ns_fields, BIAS), fine)
    fields = read_artifact(inputs["fields"], "pce_fields")
    measured = paper_smpc("ns").with_chance(epsilon_p="measured")
    eps, info = smpc_stage.resolve_epsilon(measured, inputs, get_case("ns"), fields)
    np.testing.assert_allclose(eps, [BIAS], rtol=1e-9)
    assert info["epsilon_p_source"] == "measured"


def test_misaligned_reference_is_a_clear_error(ns_fields: dict, tmp_path) -> None:
    shifted = {**ns_fields, "t": ns_fields["t"] + 0.013}
    inputs = _write_pair(tmp_path, ns_fields, shifted)
    fields = read_artifact(inputs["fields"], "pce_fields")
    with pytest.raises(ValueError, match="'t' grid .* does not contain"):
        smpc_stage.resolve_epsilon(paper_smpc("ns").with_chance(epsilon_p="measured"), inputs,
                                   get_case("ns"), fields)
    other_nodes = {**ns_fields, "nodes": ns_fields["nodes"][:4],
                   "weights": ns_fields["weights"][:4], "node_fields": ns_fields["node_fields"][:4]}
    inputs = _write_pair(tmp_path, ns_fields, other_nodes)
    with pytest.raises(ValueError, match="same n_nodes"):
        smpc_stage.resolve_epsilon(paper_smpc("ns").with_chance(epsilon_p="measured"), inputs,
                                   get_case("ns"), fields)
    with pytest.raises(ValueError, match="needs the input reference"):
        smpc_stage.resolve_epsilon(paper_smpc("ns").with_chance(epsilon_p="measured"),
                                   {"fields": inputs["fields"]}, get_case("ns"), fields)
    with pytest.raises(ValueError, match="'measured', 'conformal' or 'budget'"):
        smpc_stage.resolve_epsilon(paper_smpc("ns").with_chance(epsilon_p="guess"), inputs)


def test_numbers_and_budget_still_resolve(tmp_path) -> None:
    assert smpc_stage.resolve_epsilon(paper_smpc("ns").with_chance(epsilon_p=0.02), {}) == (
        0.02, {"epsilon_p_source": "config"})
    assert smpc_stage.resolve_epsilon(paper_smpc("ns").with_chance(epsilon_p=None), {})[0] is None
    budget = tmp_path / "validation.h5"
    write_artifact(budget, "validation", {"t": np.zeros(2)},
                   attrs={"case": "ns", "epsilon_P": 0.5, "epsilon_P_rms": 0.125})
    eps, info = smpc_stage.resolve_epsilon(paper_smpc("ns").with_chance(epsilon_p="budget"),
                                           {"budget": budget})
    assert (eps, info["epsilon_p_source"]) == (0.125, "budget")
    with pytest.raises(ValueError, match="needs the input budget"):
        smpc_stage.resolve_epsilon(paper_smpc("ns").with_chance(epsilon_p="budget"), {})


def test_smpc_rule_reads_the_reference_artifact() -> None:
    from pinnpce.config import artifact_paths

    paths = artifact_paths("kdv", "smpc", "results")
    assert paths["inputs"]["reference"] == artifact_paths("kdv", "reference",
                                                          "results")["outputs"]["fields"]
