"""``smpc.chance.epsilon_p: conformal``: split-conformal ε_P, the risk split δ = δ_ξ + δ_model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from paper_sections import paper_params, paper_smpc, smpc_section

from pinnpce.config import ConfigError, fill_section
from pinnpce.io import read_artifact, write_artifact
from pinnpce.pdes import get_case
from pinnpce.smpc.control.problem import ChanceConstraints, measured_output_error
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.conformal_margin import (
    CALIBRATION_PLANT_OFFSET,
    ConformalMargin,
    calibration_scores,
    conformal_quantile,
    conformal_rank,
    corrected_epsilon,
    corrected_scores,
    epsilon_at,
    increment_scores,
    row_errors,
    split_risk,
    tightening_at,
)
from pinnpce.smpc.experiments.experiment import run_batch, run_experiment
from pinnpce.smpc.experiments.metrics import experiment_metrics
from pinnpce.stages import smpc as smpc_stage


@pytest.mark.parametrize(("n", "alpha", "rank"), [(19, 0.1, 18), (99, 0.1, 90), (9, 0.1, 9),
                                                  (400, 0.025, 391), (39, 0.05, 38)])
def test_conformal_rank_is_the_finite_sample_formula(n: int, alpha: float, rank: int) -> None:
    """k = ⌈(n + 1)(1 − a)⌉, written out by hand for each case."""
    assert conformal_rank(n, alpha) == rank
    assert rank == math.ceil((n + 1) * (1 - alpha) - 1e-9)


def test_conformal_quantile_is_the_order_statistic_of_that_rank() -> None:
    rng = np.random.default_rng(0)
    scores = rng.permutation(np.arange(1.0, 100.0))           # 1..99 shuffled
    assert conformal_quantile(scores, 0.1) == 90.0             # the 90th smallest
    columns = np.stack([scores, 2.0 * scores], axis=1)[:, None, :]
    np.testing.assert_array_equal(conformal_quantile(columns, 0.1), [[90.0, 180.0]])


def test_too_few_scores_for_the_level_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"calibration_draws: 9 scores .* n >= \(1 - a\)/a = 19"):
        conformal_quantile(np.arange(9.0), 0.05)
    with pytest.raises(ValueError, match="NaN or inf"):
        conformal_quantile(np.array([1.0, np.nan, 2.0]), 0.5)
    with pytest.raises(ValueError, match="miscoverage"):
        conformal_rank(10, 1.0)


def test_coverage_on_exchangeable_data_matches_the_guarantee() -> None:
    """i.i.d. scores: P[s_{n+1} ≤ q̂] = k/(n + 1) exactly (continuous law, no ties), which is
    in [1 − a, 1 − a + 1/(n + 1)]; estimated over 20 000 seeded repetitions."""
    rng = np.random.default_rng(12345)
    n, alpha, trials = 40, 0.1, 20000
    draws = rng.lognormal(size=(trials, n + 1))                 # heavy right tail
    q_hat = np.sort(draws[:, :n], axis=1)[:, conformal_rank(n, alpha) - 1]
    covered = np.mean(draws[:, n] <= q_hat)
    exact = conformal_rank(n, alpha) / (n + 1)                  # 37/41 = 0.9024
    assert 1 - alpha <= exact <= 1 - alpha + 1 / (n + 1)
    assert abs(covered - exact) < 4 * np.sqrt(exact * (1 - exact) / trials)
    # the vectorised quantile gives the same q̂
    np.testing.assert_array_equal(conformal_quantile(draws[:, :n].T, alpha), q_hat)


def test_delta_split_sums_to_delta() -> None:
    d_xi, d_model = split_risk(np.array([0.05, 0.2]), 0.25)
    np.testing.assert_allclose(d_xi + d_model, [0.05, 0.2], rtol=1e-15)
    np.testing.assert_allclose(d_model, [0.0125, 0.05], rtol=1e-15)
    for bad in (0.0, 1.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="model_risk_fraction: must lie in"):
            split_risk(0.1, bad)
    with pytest.raises(ValueError, match="smpc.chance.delta"):
        split_risk(1.2, 0.5)


def test_margin_per_delta_and_settings_at_delta_xi() -> None:
    rng = np.random.default_rng(1)
    scores = np.abs(rng.normal(size=(199, 6, 2))) * np.linspace(0.1, 1.0, 6)[None, :, None]
    margin = ConformalMargin(scores, 0.5, np.zeros(199))
    profile = margin.epsilon_profile(0.2)                       # a = 0.1: rank 180
    np.testing.assert_array_equal(profile, np.sort(scores, axis=0)[179])
    np.testing.assert_array_equal(margin.epsilon(0.2), profile.max(axis=0))
    assert np.all(margin.epsilon(0.05) >= margin.epsilon(0.2))   # smaller risk, larger bound
    settings = paper_smpc("kdv")
    at, eps = tightening_at(settings, 0.2, margin)
    assert at.chance.delta == pytest.approx(0.1)
    np.testing.assert_array_equal(eps, margin.epsilon(0.2))
    same, number = tightening_at(settings, 0.2, 0.01)            # measured / a number
    assert same.chance.delta == 0.2 and number == 0.01
    assert epsilon_at(0.01, 0.2) == 0.01


def test_row_errors_translate_as_measured_output_error() -> None:
    rng = np.random.default_rng(5)
    error = rng.normal(size=(3, 4, 7))
    rows = np.array([[1.0, 0, 0, 0, 0, 0, 0], [0, 0, -2.0, 0, 0, 0, 0], [0.5, 0, 0, 0.5, 0, 0, 1]])
    for translations in (False, True):
        per_time = row_errors(rows, error, translations=translations)         # (B, nt, q)
        for b in range(3):
            expected = measured_output_error(rows, error[b:b + 1], np.zeros((1, 4, 7)),
                                             translations=translations)
            np.testing.assert_allclose(per_time[b].max(axis=0), expected, rtol=1e-12)


def test_epsilon_window_takes_the_horizon_times() -> None:
    con = ChanceConstraints(np.eye(2), np.ones(2), np.full(2, 0.1), epsilon_p=0.5)
    np.testing.assert_array_equal(con.epsilon_window(3, 4), [0.5, 0.5])   # no profile
    profile = np.stack([np.arange(10.0), 10.0 - np.arange(10.0)], axis=1)
    con = con.with_epsilon_profile(profile)
    np.testing.assert_array_equal(con.epsilon_window(2, 3), [4.0, 8.0])   # k = 2, 3, 4
    np.testing.assert_array_equal(con.epsilon_window(8, 5), [9.0, 2.0])   # past the end
    with pytest.raises(ValueError, match="epsilon_profile: expected"):
        con.with_epsilon_profile(np.ones((4, 3)))


def test_config_refuses_bad_values_by_key() -> None:
    base = smpc_section("kdv")
    for key, value, word in (("model_risk_fraction", 1.0, "model_risk_fraction"),
                             ("model_risk_fraction", 0.0, "model_risk_fraction"),
                             ("calibration_draws", 0, "calibration_draws"),
                             ("epsilon_p", "conformall", "epsilon_p")):
        section = {**base, "chance": {**base["chance"], key: value}}
        with pytest.raises(ConfigError, match=word):
            fill_section("smpc", section, where="kdv.smpc")
    filled = fill_section("smpc", {**base, "chance": {**base["chance"], "epsilon_p": "conformal"}},
                          where="kdv.smpc")
    assert filled["chance"]["model_risk_fraction"] == 0.5
    assert filled["chance"]["calibration_draws"] == 400


def test_scores_of_a_biased_surrogate_are_the_bias(ns_fields: dict) -> None:
    """NS with the node fields 2 % low: e(ξ, t) = A(ξ, t) − 0.98 A_PCE(ξ, t) ≈ 0.02 e^{−2νt}
    (the order-3 expansion of e^{−2νt} over ν ∈ [0.008, 0.012] is exact to ~1e-9); the
    calibration draws are prior draws independent of the true plants' stream."""
    biased = {**ns_fields, "node_fields": 0.98 * ns_fields["node_fields"]}
    case = get_case("ns")
    settings = paper_smpc("ns", {"chance": {"epsilon_p": "conformal", "calibration_draws": 50}})
    margin = calibration_scores(case, biased, settings, seed=3)
    t = np.asarray(biased["t"])
    nu = case.parameter.from_standard(margin.xi)
    np.testing.assert_allclose(margin.scores[:, :, 0], 0.02 * np.exp(-2 * nu[:, None] * t),
                               atol=1e-6)
    assert np.all(np.abs(margin.xi) <= 1) and margin.n_draws == 50
    again = calibration_scores(case, biased, settings, seed=3)
    np.testing.assert_array_equal(again.scores, margin.scores)           # seeded
    other = calibration_scores(case, biased, settings, seed=4)
    assert not np.array_equal(other.xi, margin.xi)


def test_shift_map_scores_take_every_translation(burgers_fields: dict) -> None:
    case = get_case("burgers")
    settings = paper_smpc("burgers", {"n_steps": 20, "chance": {"epsilon_p": "conformal",
                                                                "calibration_draws": 8}})
    margin = calibration_scores(case, burgers_fields, settings, seed=0)
    assert margin.scores.shape[0] == 8 and margin.scores.shape[2] == 2
    # pointwise rows at two sensors: over every translation both read max_x |e|
    np.testing.assert_allclose(margin.scores[..., 0], margin.scores[..., 1], rtol=1e-12)
    assert np.all(np.isfinite(margin.scores)) and np.all(margin.scores >= 0)


def test_measured_loops_use_the_split_and_the_window(ns_fields: dict) -> None:
    biased = {**ns_fields, "node_fields": 0.995 * ns_fields["node_fields"]}
    case = get_case("ns")
    settings = paper_smpc("ns", {"n_true": 3, "n_steps": 20, "open_loop": False,
                                 "measurement": {"learning": False},
                                 "chance": {"delta": 0.2, "delta_sweep": [0.2],
                                            "epsilon_p": "conformal", "calibration_draws": 60,
                                            "model_risk_fraction": 0.5}})
    margin = calibration_scores(case, biased, settings, seed=1)
    exp = run_experiment(case, biased, settings, seed=1, epsilon_p=margin,
                                  model_error_std=0.0)
    tight = exp.constrained["tightened"]
    assert tight.constraints.delta_rows[0] == pytest.approx(0.1)         # δ_ξ
    np.testing.assert_allclose(tight.constraints.epsilon_rows(), margin.epsilon(0.2))
    used = tight.stacked("backoff_epsilon")                               # (B, U, q)
    profile = margin.epsilon_profile(0.2)
    steps = tight.loops[0].update_steps
    horizon = int(settings.horizon)
    for u, k in enumerate(steps):
        window = profile[min(k + 1, profile.shape[0] - 1): k + 1 + horizon].max(axis=0)
        np.testing.assert_allclose(used[:, u], np.broadcast_to(window, used[:, u].shape),
                                   rtol=1e-12)
    assert exp.constrained["tightened_eps0"].constraints.delta_rows[0] == pytest.approx(0.2)
    metrics = experiment_metrics(exp)
    assert metrics["ns.smpc.delta_xi_d0p2"] == pytest.approx(0.1)
    assert metrics["ns.smpc.epsilon_p_d0p2"] == pytest.approx(float(margin.epsilon(0.2).max()))
    shares = [metrics[f"ns.smpc.{k}_d0p2"] for k in ("epsilon_share", "quantile_share",
                                                     "noise_share")]
    assert sum(shares) == pytest.approx(1.0)
    assert np.isfinite(metrics["ns.smpc.tracking_error_d0p2"])
    assert np.isfinite(metrics["ns.smpc.tracking_error_sample"])
    main_plants = exp.true_states(exp.main.states())[..., 0]                # (K + 1, B)
    ref = exp.reference_series()[:, 0]
    assert metrics["ns.smpc.tracking_error_sample_unconstrained"] == pytest.approx(
        exp.setup.dt * np.sum(np.mean((main_plants - ref[:, None]) ** 2, axis=1)), rel=1e-12)
    tight_plants = tight.states()[..., 0]
    assert metrics["ns.smpc.tracking_error_sample"] == pytest.approx(
        exp.setup.dt * np.sum(np.mean((tight_plants - ref[:, None]) ** 2, axis=1)), rel=1e-12)


def test_stage_resolves_conformal_beside_measured(ns_fields: dict, tmp_path) -> None:
    """The smpc stage (paper loop) on an NS surrogate whose amplitude is off by +0.01 at every
    ξ and t: the conformal ε_P is that bias (scores constant up to the expansion's ~1e-9), as
    is the measured one written beside it, and the tightened loop's back-off is at δ_ξ."""
    bias = 0.01
    xx, yy = np.meshgrid(ns_fields["x"], ns_fields["y"], indexing="ij")
    mode = np.stack([-np.sin(yy) * np.cos(xx), np.sin(xx) * np.cos(yy)])
    node_fields = np.array(ns_fields["node_fields"], copy=True)
    node_fields[:, :2] += bias * mode[None, :, None]
    inputs = {"fields": tmp_path / "fields.h5", "reference": tmp_path / "reference.h5"}
    write_artifact(inputs["fields"], "pce_fields", {**ns_fields, "node_fields": node_fields},
                   attrs={"case": "ns"})
    write_artifact(inputs["reference"], "reference_fields", ns_fields, attrs={"case": "ns"})
    outputs = {"closed_loop": tmp_path / "closed_loop.h5", "metrics": tmp_path / "metrics.json"}
    params = paper_params("ns", "smpc", pde={"nu_range": [0.008, 0.012]},
                          smpc={"n_true": 16, "n_steps": 20, "open_loop": False,
                                "verification": False, "feedback": "none",
                                "chance": {"epsilon_p": "conformal", "delta": 0.1,
                                           "calibration_draws": 40, "delta_sweep": []}})
    metrics = smpc_stage.run("ns", params, inputs, outputs)
    assert metrics["ns.smpc.epsilon_p"] == pytest.approx(bias, rel=1e-6)
    assert metrics["ns.smpc.epsilon_p_measured"] == pytest.approx(bias, rel=1e-9)
    assert metrics["ns.smpc.calibration_draws"] == 40
    art = read_artifact(outputs["closed_loop"], "closed_loop")
    assert art.attrs["epsilon_p_source"] == "conformal"
    assert art.attrs["model_risk_fraction"] == 0.5
    with pytest.raises(ValueError, match=r"calibration_draws: 40 scores"):
        smpc_stage.run("ns", paper_params("ns", "smpc", pde={"nu_range": [0.008, 0.012]},
                                          smpc={**params["smpc"],
                                                "chance": {**params["smpc"]["chance"],
                                                           "delta": 0.01}}),
                       inputs, outputs)


def test_increment_scores_by_hand() -> None:
    """s(k) = max_{h ≤ N} |C (e_{k+h} − e_k)| at the update times k = 0, r, …, laid out on the
    predicted times k < j ≤ k + N (max where horizons overlap)."""
    rng = np.random.default_rng(7)
    error = rng.normal(size=(2, 9, 3))
    rows = np.array([[1.0, 0, 0], [0, -1.0, 0]])
    got = increment_scores(rows, error, update_every=2, horizon=3)
    want = np.zeros((2, 9, 2))
    for k in range(0, 8, 2):
        hs = [h for h in range(1, 4) if k + h < 9]
        for b in range(2):
            for j, row in enumerate(rows):
                s = max(abs(row @ (error[b, k + h] - error[b, k])) for h in hs)
                for h in hs:
                    want[b, k + h, j] = max(want[b, k + h, j], s)
    np.testing.assert_allclose(got, want, rtol=1e-14)
    assert np.all(got[:, 0] == 0)
    with pytest.raises(ValueError, match="update_every and horizon"):
        increment_scores(rows, error, update_every=0, horizon=3)
    # a constant error is removed by re-anchoring: increments vanish, absolute scores do not
    constant = np.broadcast_to(error[:, :1], error.shape)
    assert np.all(increment_scores(rows, constant, update_every=2, horizon=3) == 0)
    assert np.all(row_errors(rows, constant)[:, 1:] > 0)


def test_window_covers_each_horizon_increment() -> None:
    """The loop's window max over j = k+1..k+N of the laid-out quantile is ≥ the quantile of
    s(k) itself (order statistics are monotone)."""
    rng = np.random.default_rng(8)
    error = np.cumsum(rng.normal(size=(199, 20, 2)), axis=1)
    rows = np.eye(2)
    laid_out = increment_scores(rows, error, update_every=4, horizon=6)
    profile = conformal_quantile(laid_out, 0.1)
    for k in range(0, 19, 4):
        hs = np.arange(1, min(6, 19 - k) + 1)
        s_k = np.abs(error[:, k + hs] - error[:, k:k + 1]).max(axis=1)          # (n, q)
        con = ChanceConstraints(rows, np.ones(2), np.full(2, 0.1)).with_epsilon_profile(profile)
        assert np.all(con.epsilon_window(k + 1, 6) >= conformal_quantile(s_k, 0.1) - 1e-15)


def test_corrected_scores_by_hand() -> None:
    """s_ik = (C z(t_k) − C ẑ(t_k) − m(u) − n(u)) / ‖C‖ with u the update before t_k."""
    rows = np.array([[0.0, 2.0]])                                         # ‖C‖ = 2
    states = np.zeros((1, 5, 2))
    states[0, :, 1] = [0.0, 1.0, 2.0, 3.0, 4.0]
    predicted = np.zeros((1, 5, 2))
    predicted[0, :, 1] = [0.0, 0.5, 1.0, 1.0, 5.0]
    steps = np.array([0, 2])
    backoff = np.array([[[0.2], [0.4]]])
    noise = np.array([[[0.1], [0.0]]])
    scores = corrected_scores(rows, states, predicted, steps, backoff, noise)
    expected = [(2 * 0.5 - 0.3) / 2, (2 * 1.0 - 0.3) / 2, (2 * 2.0 - 0.4) / 2,
                (2 * -1.0 - 0.4) / 2]
    np.testing.assert_allclose(scores[0, :, 0], expected, rtol=1e-14)
    with pytest.raises(ValueError, match="update_steps"):
        corrected_scores(rows, states, predicted, np.array([1, 3]), backoff, noise)


def test_corrected_epsilon_is_the_conformal_rank_per_step_clipped_at_zero() -> None:
    rng = np.random.default_rng(0)
    scores = rng.normal(size=(19, 4, 2))
    scores[:, :, 1] -= 10.0                                               # always inside
    eps = corrected_epsilon(scores, 0.1)                                  # rank ⌈20·0.9⌉ = 18
    np.testing.assert_array_equal(eps[0], np.sort(scores[:, :, 0], axis=0)[17].max())
    assert eps[1] == 0.0
    with pytest.raises(ValueError, match="calibration_draws"):
        corrected_epsilon(scores[:5], 0.05)


def test_corrected_score_calibrates_each_delta_in_closed_loop(ns_fields: dict) -> None:
    """The tightened loops at δ use the back-off at δ itself and ε from the calibration
    plants' own loops (ε = 0), recomputed here from an independent calibration batch."""
    biased = {**ns_fields, "node_fields": 0.995 * ns_fields["node_fields"]}
    case = get_case("ns")
    settings = paper_smpc("ns", {"n_true": 3, "n_steps": 12, "open_loop": False,
                                 "chance": {"delta": 0.2, "delta_sweep": [0.2],
                                            "epsilon_p": "conformal", "calibration_draws": 9,
                                            "conformal_score": "corrected"}})
    margin = calibration_scores(case, biased, settings, seed=1)
    assert margin.score == "corrected"
    exp = run_experiment(case, biased, settings, seed=1, epsilon_p=margin,
                                  model_error_std=0.0, compare_no_learning=False)
    tight = exp.constrained["tightened"]
    assert tight.constraints.delta_rows[0] == pytest.approx(0.2)
    calib = build_setup(case, biased, settings.with_chance(delta=0.2), epsilon_p=0.0,
                        with_constraints=True, tightened=True)
    nu = case.parameter.from_standard(margin.xi)
    run = run_batch(case, calib, exp.measurement, nu,
                             CALIBRATION_PLANT_OFFSET + np.arange(nu.size), 1, biased)
    scores = corrected_scores(calib.constraints.rows,
                              np.stack([lp.states[:, 0] for lp in run.loops]),
                              np.stack([lp.predicted_mean for lp in run.loops]),
                              run.loops[0].update_steps, run.stacked("backoff_first"),
                              run.stacked("backoff_noise"))
    eps = corrected_epsilon(scores, 0.2)
    np.testing.assert_array_equal(tight.constraints.epsilon_rows(), eps)
    # in sample, at every step at most ⌊δ (n + 1)⌋ calibration plants exceed ε
    assert np.all((scores > eps).sum(axis=0) <= math.floor(0.2 * (nu.size + 1)))
    assert exp.delta_sweep[0.2] is tight
