"""What the figures draw, checked against closed forms (the drawn data, not just the files)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pinnpce.io import read_artifact, write_artifact
from pinnpce.plotting import control, error_budget, forward, navier_stokes
from pinnpce.plotting.common import times_in_grid
from pinnpce.plotting.training import phase_runs, time_to_accuracy


def _capture(monkeypatch: pytest.MonkeyPatch, module: Any) -> list[Any]:
    """Replace ``module.save_figure`` so the figure is kept for inspection."""
    figures: list[Any] = []

    def keep(fig: Any, outputs: Any) -> list[Path]:
        figures.append(fig)
        return [Path(o) for o in outputs]

    monkeypatch.setattr(module, "save_figure", keep)
    return figures


def test_relative_l2_over_space_closed_form() -> None:
    x = np.linspace(0, 1, 50, endpoint=False)
    reference = np.sin(2 * np.pi * x)[None] * np.array([1.0, 2.0, 3.0])[:, None]
    estimate = reference * np.array([1.01, 1.05, 0.9])[:, None]
    error = forward.relative_l2_over_space(estimate, reference)
    np.testing.assert_allclose(error, [0.01, 0.05, 0.1], rtol=1e-12)


def test_burgers_analysis_inset_is_the_relative_error_of_the_mean(
        synthetic_results: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    figures = _capture(monkeypatch, forward)
    fields = synthetic_results / "burgers" / "pce" / "fields.h5"
    reference = synthetic_results / "burgers" / "reference" / "reference.h5"
    forward.fig_Burgers_analysis(fields, reference, ["unused.png"])
    main = figures[0].axes[0]
    inset = main.child_axes[0]
    t = read_artifact(fields, "pce_fields")["t"]
    times, error = inset.lines[0].get_data()
    np.testing.assert_allclose(times, t)
    finite = np.isfinite(error)
    # the synthetic PINN-PCE mean is 1.02 x the reference mean: a 2 % error at every time
    np.testing.assert_allclose(error[finite], 2.0, rtol=1e-9)
    # three solid mean profiles and three dotted reference profiles, at t = 1, 3, 5
    assert len(main.lines) == 6
    assert [line.get_linestyle() for line in main.lines[::2]] == ["-"] * 3
    # with the validation artifact the inset is the validate stage's series (the metric)
    validation = synthetic_results / "burgers" / "validation" / "validation.h5"
    forward.fig_Burgers_analysis(fields, reference, ["unused.png"], validation=validation)
    drawn = figures[1].axes[0].child_axes[0].lines[0].get_ydata()
    np.testing.assert_allclose(drawn, 100 * read_artifact(validation, "validation")
                               ["mean_rel_l2_t"])


def test_control_inset_draws_the_pointwise_relative_error(
        synthetic_results: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    figures = _capture(monkeypatch, control)
    loop_path = synthetic_results / "burgers" / "smpc" / "closed_loop.h5"
    control.fig_Burgers_control(loop_path, ["unused.png"])
    loop = read_artifact(loop_path, "closed_loop")
    main = figures[0].axes[0]
    insets = main.child_axes
    assert len(insets) == 6  # three (state, error) pairs at t = 1, 2, 3
    i = int(np.argmin(np.abs(loop["t"] - 2.0)))
    mean, reference = loop["mean"][i], loop["reference"][i]
    x, drawn = insets[3].lines[0].get_data()
    expected = np.abs((mean - reference) / mean)
    np.testing.assert_allclose(drawn, expected[np.isin(loop["x"], x)], rtol=1e-12)
    np.testing.assert_allclose(insets[2].lines[0].get_ydata(), mean)
    np.testing.assert_allclose(insets[2].lines[2].get_ydata(), loop["plant_mean"][i])


def test_control_steps_holds_each_input_until_the_next() -> None:
    from pinnpce.io import Artifact

    artifact = Artifact(Path("cl.h5"), "closed_loop", {
        "t": np.linspace(0, 1, 11), "control": np.array([1.0, -1.0, 0.5]),
        "control_t": np.array([0.0, 0.4, 0.8])})
    edges, values = control.control_steps(artifact)
    np.testing.assert_allclose(edges, [0.0, 0.4, 0.8, 1.2])
    np.testing.assert_allclose(values, [1.0, -1.0, 0.5])
    distributed = Artifact(Path("cl.h5"), "closed_loop", {
        "t": np.linspace(0, 1, 11), "control": np.ones((3, 2)),
        "control_t": np.array([0.0, 0.4, 0.8])})
    assert control.control_steps(distributed)[1].shape == (3, 2)
    no_times = Artifact(Path("cl.h5"), "closed_loop", {
        "t": np.linspace(0, 1, 3), "control": np.ones(5)})
    with pytest.raises(Exception, match="control_t"):
        control.control_steps(no_times)


def test_expected_tracking_error_is_bias_squared_plus_variance() -> None:
    mean, ref, std = np.array([1.0, 2.0]), np.array([0.5, 2.0]), np.array([0.1, 0.2])
    np.testing.assert_allclose(navier_stokes.expected_tracking_error(mean, ref, std),
                               [0.25 + 0.01, 0.04])
    np.testing.assert_allclose(navier_stokes.expected_tracking_error(mean, ref, None),
                               [0.25, 0.0])


def test_taylor_green_mode_matches_the_closed_form_and_has_norm_half_the_cells() -> None:
    x = y = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    phi = navier_stokes.taylor_green_mode(x, y)
    assert phi.shape == (2, 16, 16)
    assert phi[0, 3, 5] == pytest.approx(-np.sin(y[5]) * np.cos(x[3]))
    assert phi[1, 3, 5] == pytest.approx(np.sin(x[3]) * np.cos(y[5]))
    assert float(np.sum(phi**2)) == pytest.approx(16 * 16 / 2)


def test_controlled_fields_without_stored_fields_are_amplitude_times_mode(
        synthetic_results: Path) -> None:
    loop = read_artifact(synthetic_results / "ns" / "smpc" / "closed_loop.h5", "closed_loop")
    x = y = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    mean, reference, note = navier_stokes._controlled_fields(loop, [10, 30], x, y)
    phi = navier_stokes.taylor_green_mode(x, y)
    np.testing.assert_allclose(mean[:, 1], loop["amplitude_mean"][30] * phi)
    np.testing.assert_allclose(reference[:, 0], loop["amplitude_reference"][10] * phi)
    assert "Taylor–Green" in note


def test_error_budget_bars_scale_the_projection_terms_by_sqrt_2NP(tmp_path: Path) -> None:
    path = tmp_path / "validation.h5"
    write_artifact(path, "validation", {"t": np.zeros(1)},
                   attrs={"budget_n_terms": 4, "budget_truncation": 1e-4,
                          "budget_quadrature_max": 1e-6, "budget_pinn_term": 1e-3,
                          "budget_bound": 2e-3})
    bars, missing = error_budget.budget_bars(read_artifact(path, "validation"))
    values = {label.split(" ")[0] + label.split(" ")[-1]: value for label, value, _ in bars}
    assert len(bars) == 4
    assert "budget_truncation_fit" in missing and "budget_pinn_term_paper" in missing
    scaled = [value for label, value, _ in bars if label.startswith("√")]
    np.testing.assert_allclose(scaled, [math.sqrt(8) * 1e-6, math.sqrt(8) * 1e-3])
    assert any(v == pytest.approx(2e-3) for v in values.values())


def test_time_to_accuracy_is_the_first_crossing() -> None:
    seconds = np.array([0.0, 1.0, 2.0, 3.0])
    errors = np.array([0.5, 0.08, 0.12, 0.009])
    assert time_to_accuracy(seconds, errors, 0.1) == 1.0
    assert time_to_accuracy(seconds, errors, 0.01) == 3.0
    assert time_to_accuracy(seconds, errors, 1e-3) is None


def test_times_in_grid_drops_times_beyond_the_horizon() -> None:
    t = np.linspace(0.0, 2.0, 21)
    assert times_in_grid(t, [1.0, 3.0, 5.0], Path("f.h5")) == [1.0]
    assert times_in_grid(t, [7.0], Path("f.h5")) == pytest.approx([2 / 3, 4 / 3, 2.0])


def test_speedup_uses_the_same_run_pce_times_and_variant_medians(
        synthetic_results: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from pinnpce.plotting import speedup

    figures = _capture(monkeypatch, speedup)
    speedup.fig_speedup_vs_samples(synthetic_results / "kdv" / "baseline" / "mc_smpc.h5",
                                   synthetic_results / "kdv" / "smpc" / "closed_loop.h5",
                                   ["unused.png"], case="kdv")
    ax_speed = figures[0].axes[1]
    points = {line.get_label().split(":")[0]: line.get_ydata()[0]
              for line in ax_speed.lines if line.get_marker() == "o"}
    # medians 500, 58, 3 ms over the PINN-PCE median 2 ms of the same run
    assert points == pytest.approx({"MC (a) extrapolated": 250.0, "MC (b)": 29.0,
                                    "MC (c)": 1.5})


def test_per_step_violation_agrees_with_the_smpc_violation_rate() -> None:
    from pinnpce.plotting.violation import per_step_violation
    from pinnpce.smpc.experiments.metrics import violation_rates

    rng = np.random.default_rng(3)
    rows = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, -1.0]])
    bounds = np.array([0.8, 1.2])
    states = rng.normal(size=(7, 50, 3))  # (K+1, B, n)
    rows_true = np.einsum("qn,kbn->bkq", rows, states)
    fraction = per_step_violation(rows_true, bounds)
    assert fraction.shape == (7,)
    expected = violation_rates(rows, bounds, states[1:])["max_step"]
    assert float(fraction[1:].max()) == pytest.approx(expected)
    by_hand = max(np.mean(states[3, :, 1] - states[3, :, 2] > 1.2),
                  np.mean(states[3, :, 0] > 0.8))
    assert fraction[3] == pytest.approx(by_hand)



@pytest.mark.parametrize("sweep", [False, True])
def test_violation_figure_draws_the_eps0_loop(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              sweep: bool) -> None:
    """The loop tightened with ε_P = 0 is drawn in both panels: its per-step fraction and,
    with or without a δ sweep, its rate at the configured δ."""
    from pinnpce.plotting import violation

    t = np.linspace(0.0, 1.0, 6)
    rows = np.zeros((10, t.size, 1))
    rows[:3, 2, 0] = 2.0  # 3 of 10 draws violate at t_2 in the ε_P = 0 loop
    ds = {"t": t, "constraint_bounds": np.array([1.0]), "constrained_rows_true": rows * 0,
          "constrained_rows_true_untightened": rows * 0, "constrained_rows_true_eps0": rows}
    if sweep:
        ds.update({"deltas": np.array([0.05, 0.1]), "violation_rate": np.array([0.0, 0.0]),
                   "violation_rate_untightened": np.array([0.1, 0.2])})
    path = tmp_path / "closed_loop.h5"
    write_artifact(path, "closed_loop", ds, attrs={
        "delta": 0.1, "violation_rate": 0.0, "violation_rate_untightened": 0.0,
        "violation_rate_eps0": 0.3})
    figures = _capture(monkeypatch, violation)
    violation.fig_violation_rates(path, [tmp_path / "v.png"], "burgers")
    ax_t, ax = figures[0].axes
    eps0 = [line for line in ax_t.lines if "ε_P = 0" in line.get_label()]
    assert len(eps0) == 1 and float(np.max(eps0[0].get_ydata())) == pytest.approx(0.3)
    points = [line for line in ax.lines if "ε_P = 0" in line.get_label()]
    assert len(points) == 1
    assert (points[0].get_xdata()[0], points[0].get_ydata()[0]) == pytest.approx((0.1, 0.3))


def test_phase_runs_split_a_log_into_phases() -> None:
    assert phase_runs(np.array([0, 0, 1, 1, 1, 2])) == [(0, 0, 2), (1, 2, 5), (2, 5, 6)]
    assert phase_runs(np.array([], dtype=int)) == []


def _phased_log(path: Path, lm_from: int, seconds_per_step: float) -> None:
    val_step = np.arange(1, 11) * 100
    phase = (val_step > lm_from).astype(float)
    write_artifact(path, "train_log", {
        "step": val_step, "loss": 1.0 / val_step, "loss_pde": 1.0 / val_step,
        "loss_ic": 0 * val_step, "loss_bc": 0 * val_step, "lr": np.full(10, 1e-3),
        "wall_seconds": val_step * seconds_per_step, "phase": phase, "val_step": val_step,
        "val_rel_l2": 0.5 ** np.arange(1, 11), "val_wall_seconds": val_step * seconds_per_step,
        "val_phase": phase,
    }, attrs={"train_seconds": 10.0, "phases": ["first_order", "lm", "lbfgs"],
              "phase_labels": ["AdamW", "LM", "L-BFGS"]})


def test_time_to_accuracy_marks_phases_and_draws_the_comparison(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from pinnpce.plotting import training

    figures = _capture(monkeypatch, training)
    _phased_log(tmp_path / "run.h5", lm_from=400, seconds_per_step=0.01)
    _phased_log(tmp_path / "ablation.h5", lm_from=10**6, seconds_per_step=0.03)
    training.fig_time_to_accuracy(tmp_path / "run.h5", ["unused.png"], "burgers",
                                  comparison=tmp_path / "ablation.h5",
                                  comparison_label="Adam + L-BFGS")
    ax = figures[0].axes[0]
    labels = [line.get_label() for line in ax.lines]
    assert "this run: AdamW" in labels and "this run: LM" in labels
    assert "Adam + L-BFGS: AdamW" in labels and "Adam + L-BFGS: LM" not in labels
    lm = ax.lines[labels.index("this run: LM")]
    np.testing.assert_allclose(lm.get_xdata(), np.arange(5, 11))  # steps 500..1000 x 0.01 s
    # the LM phase starts at 5 s: one vertical line there (axvline x data is [5, 5])
    starts = [line.get_xdata()[0] for line in ax.lines if line.get_linestyle() == "--"]
    assert starts == [5.0]
    text = "\n".join(t.get_text() for t in ax.texts)
    # 0.5^k <= 0.01 first at k = 7: step 700, 7 s in this run and 21 s in the ablation
    assert "Adam + L-BFGS:" in text and "≤ 0.01: 7 s" in text and "≤ 0.01: 21 s" in text
