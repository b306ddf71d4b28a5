"""The measured-state loop: feedback, learning of ξ, NaN measurements, the realised risk."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from paper_sections import paper_smpc

from pinnpce.pdes import get_case
from pinnpce.smpc.estimation.measurement import TaylorGreenSensors
from pinnpce.smpc.experiments import feedback as feedback_module
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.closed_loop_artifact import closed_loop_datasets
from pinnpce.smpc.experiments.experiment import run_batch, run_experiment
from pinnpce.smpc.experiments.feedback import measurement_model
from pinnpce.smpc.experiments.metrics import experiment_metrics
from pinnpce.smpc.experiments.settings import ActuatorSettings
from pinnpce.smpc.loops.loop import UpdateView

NS_SMALL = {"n_true": 4, "n_steps": 30, "open_loop": False,
            "chance": {"delta_sweep": [0.05, 0.2]}}


@pytest.fixture(scope="module")
def ns_measured(ns_fields: dict):
    exp = run_experiment(get_case("ns"), ns_fields, paper_smpc("ns", NS_SMALL), seed=3,
                                  epsilon_p=2e-3, model_error_std=0.0)
    return exp, experiment_metrics(exp), *closed_loop_datasets(exp)


def test_measured_feedback_corrects_a_biased_surrogate(ns_fields: dict) -> None:
    """A surrogate whose amplitude is 2 % low: the paper's loop (node states advanced by the
    surrogate) tracks the biased model; the measured loop tracks the plant."""
    biased = dict(ns_fields)
    biased["node_fields"] = 0.98 * ns_fields["node_fields"]
    case = get_case("ns")
    settings = paper_smpc("ns", {"chance": {"enabled": False}})
    setup = build_setup(case, biased, settings)
    nu = np.array([0.0105])
    paper_loop = run_batch(case, setup, None, nu, np.array([0]), 0, biased).loops[0]
    ref = setup.reference(np.arange(setup.n_steps + 1))[:, 0]
    err_paper = np.sqrt(np.mean((paper_loop.states[:, 0, 0] - ref) ** 2))
    for learning in (False, True):
        model = measurement_model(case, biased, settings, setup, model_error_std=0.02,
                                  learning=learning)
        run = run_batch(case, setup, model, nu, np.array([0]), 0, biased)
        err = np.sqrt(np.mean((run.loops[0].states[:, 0, 0] - ref) ** 2))
        assert err_paper > 5e-3
        assert err < 0.2 * err_paper, (learning, err, err_paper)


def test_learning_narrows_the_posterior_and_covers_the_truth(ns_measured) -> None:
    exp, metrics, ds, _ = ns_measured
    std = ds["posterior_std"][:, -1]
    assert np.all(std <= 0.1 / np.sqrt(3))                  # issue 12: <= 0.1 x the prior std
    assert metrics["ns.smpc_learning.posterior_std_ratio_max"] <= 0.1
    error = np.abs(ds["posterior_mean"][:, -1] - exp.xi_batch)
    assert np.all(error <= 4 * std)                          # exact surrogate: calibrated
    assert metrics["ns.smpc_learning.n_posterior_fallbacks"] == 0
    assert np.all(ds["posterior_std"][:, 10] < 0.5 / np.sqrt(3))  # narrow after 10 updates


def test_metrics_and_artifact_of_the_measured_experiment(ns_measured) -> None:
    exp, m, ds, attrs = ns_measured
    assert attrs["feedback"] == "measured" and attrs["learning"] is True
    plants = exp.n_true + 5
    assert ds["control_plants"].shape == (plants, 30)
    assert ds["posterior_mean"].shape == (plants, 30)
    assert ds["nan_measurement"].sum() == 0 and m["ns.smpc.n_nan_measurements"] == 0
    for tag in ("d0p05", "d0p2"):
        rate = m[f"ns.smpc_learning.violation_rate_{tag}"]
        low, high = (m[f"ns.smpc_learning.violation_ci_{s}_{tag}"] for s in ("low", "high"))
        assert 0.0 <= low <= rate <= high <= 1.0
        shares = [m[f"ns.smpc_learning.{s}_share_{tag}"] for s in ("epsilon", "quantile", "noise")]
        assert sum(shares) == pytest.approx(1.0)
        assert m[f"ns.smpc_learning.rate_over_delta_{tag}"] == pytest.approx(rate / float(
            tag[1:].replace("p", ".")))
    np.testing.assert_array_equal(ds["deltas"], [0.05, 0.2])
    assert np.all(ds["violation_rate"] <= ds["deltas"])
    assert ds["violation_rate_untightened"][0] > ds["violation_rate"][0]
    assert m["ns.smpc.update_ms_median"] >= m["ns.smpc.solve_ms_median"]
    loop_walls = [loop.wall_seconds for loop in exp.main.loops]  # one plant's closed loop each
    assert 0 < min(loop_walls) <= m["ns.smpc.loop_seconds_median"] <= max(loop_walls)
    assert m["ns.smpc.loop_seconds_median"] == float(np.median(loop_walls))
    assert m["ns.smpc_learning.tracking_error"] == m["ns.smpc.tracking_error"]
    assert "ns.smpc_learning.tracking_error_no_learning" in m
    assert ds["backoff_quantile"].shape == (exp.n_true, 30, 1)


def test_plant_noise_is_seeded_per_plant(ns_fields: dict) -> None:
    """Plant p's noise depends on (seed, p) only: rerun equal, another seed different."""
    case = get_case("ns")
    settings = paper_smpc("ns", {"chance": {"enabled": False}, "n_true": 2})
    setup = build_setup(case, ns_fields, settings)
    model = measurement_model(case, ns_fields, settings, setup, model_error_std=0.0)
    nu = case.parameter.from_standard(np.array([0.2, -0.4]))
    a = run_batch(case, setup, model, nu, np.array([0, 1]), 5, ns_fields)
    b = run_batch(case, setup, model, nu[1:], np.array([1]), 5, ns_fields)
    c = run_batch(case, setup, model, nu[1:], np.array([1]), 6, ns_fields)
    np.testing.assert_array_equal(a.loops[1].inputs, b.loops[0].inputs)
    assert np.max(np.abs(a.loops[1].inputs - c.loops[0].inputs)) > 0


class _DroppingSensors(TaylorGreenSensors):
    """Taylor–Green sensors that return NaN at every third measurement (a dropped reading)."""

    def measure(self, state, noise_std, rng):
        calls = self.__dict__.setdefault("calls", [0])
        calls[0] += 1
        y = super().measure(state, noise_std, rng)
        return np.full_like(y, np.nan) if calls[0] % 3 == 0 else y


def test_nan_measurement_keeps_the_previous_estimate_and_is_counted(
        ns_fields: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(feedback_module, "make_sensors",
                        lambda case, datasets, settings: _DroppingSensors(datasets["x"],
                                                                           datasets["y"]))
    exp = run_experiment(get_case("ns"), ns_fields,
                                  paper_smpc("ns", {"n_true": 2, "open_loop": False,
                                                    "chance": {"enabled": False}}),
                                  seed=0, model_error_std=0.0)
    ds, _ = closed_loop_datasets(exp)
    m = experiment_metrics(exp)
    n_nan = int(ds["nan_measurement"].sum())
    assert n_nan > 0 and m["ns.smpc.n_nan_measurements"] >= n_nan
    assert m["ns.smpc_learning.n_nan_measurements"] == m["ns.smpc.n_nan_measurements"]
    skipped = ds["posterior_event"] == 1
    np.testing.assert_array_equal(skipped, ds["nan_measurement"] == 1)
    # a skipped update keeps the previous posterior
    prev = np.roll(ds["posterior_std"], 1, axis=1)
    assert np.all(ds["posterior_std"][:, 1:][skipped[:, 1:]] == prev[:, 1:][skipped[:, 1:]])
    assert np.all(np.isfinite(ds["control_plants"]))
    assert m["ns.smpc.rmse_controlled"] < 1e-3               # the loop went on tracking


def test_discretized_map_learning_anchors_to_the_estimate(burgers_fields: dict) -> None:
    """16 Fourier actuators (the discretized map): learning loop and its bound, short run."""
    case = get_case("burgers")
    settings = paper_smpc("burgers", {"n_true": 1, "n_steps": 24, "horizon": 20,
                                      "chance": {"enabled": False}})
    exp = run_experiment(case, burgers_fields, settings, seed=0, model_error_std=0.0,
                                  actuators=ActuatorSettings("fourier", 4, None),
                                  compare_no_learning=True)
    ds, attrs = closed_loop_datasets(exp)
    assert ds["control_plants"].shape == (6, 24, 4)
    assert np.all(ds["posterior_std"][:, -1] < ds["posterior_std"][:, 0])
    # the estimate (offset with 8 Fourier modes of 32 values) is within a few noise stds
    assert np.median(ds["estimate_error"]) < 3 * attrs["output_noise_std"]
    assert np.all(np.isfinite(ds["plant_mean"]))


def test_the_loop_leaves_the_setup_as_it_found_it(ns_fields: dict) -> None:
    """A learning, constrained loop rebuilds the control map at the posterior's nodes every
    update, in a new view each time: the setup's predictor (its map, its moments) and the
    controller's problem are the same objects after the loop, the map back at k = 0; the
    per-update view is frozen."""
    case = get_case("ns")
    settings = paper_smpc("ns", {"n_true": 1, "n_steps": 10, "open_loop": False})
    setup = build_setup(case, ns_fields, settings, epsilon_p=0.0, with_constraints=True)
    predictor, step_map, moments = setup.predictor, setup.predictor.map, setup.predictor.moments
    constraints = setup.controller.constraints
    model = measurement_model(case, ns_fields, settings, setup, model_error_std=0.0)
    assert model.learning and constraints is not None
    run = run_batch(case, setup, model, np.array([0.0105]), np.array([0]), 0, ns_fields)
    loop = run.loops[0]
    assert np.all(loop.posterior_event == 0)          # every update learned
    assert np.all(loop.backoff_noise > 0)             # and tightened by the estimate noise
    assert setup.controller.predictor is predictor
    assert predictor.map is step_map and predictor.moments is moments
    assert setup.controller.constraints is constraints
    assert step_map.time_index == 0
    view = UpdateView(predictor, None, None, None)
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.offset = np.zeros(1)  # type: ignore[misc]
