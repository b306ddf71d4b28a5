"""Sweeps: closed-loop violation rate vs δ (smpc stage), MC SMPC cost vs samples (baseline)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest
from paper_sections import paper_baseline, paper_params, paper_smpc
from scipy.stats import norm

from pinnpce.io import read_artifact, write_artifact
from pinnpce.pdes import get_case
from pinnpce.plotting.speedup import fig_speedup_vs_samples, variant_times
from pinnpce.plotting.violation import fig_violation_rates
from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.control.problem import ChanceConstraints
from pinnpce.smpc.experiments.baseline import run_baseline, sample_counts
from pinnpce.smpc.experiments.closed_loop_artifact import closed_loop_datasets
from pinnpce.smpc.experiments.experiment import run_experiment
from pinnpce.smpc.experiments.metrics import experiment_metrics
from pinnpce.smpc.prediction.moments import SampleMoments
from pinnpce.solvers.fd_burgers import UpwindImplicitBurgers
from pinnpce.stages import baseline as baseline_stage

DELTAS = [0.2, 0.01, 0.05]  # unsorted on purpose: the artifact sorts them


@pytest.fixture(scope="module")
def ns_sweep(ns_fields: dict):
    exp = run_experiment(get_case("ns"), ns_fields,
                         paper_smpc("ns", {"n_true": 64, "open_loop": False, "verification": False,
                          "chance": {"delta_sweep": DELTAS, "quantile": "gaussian"}}),
                         feedback="none", seed=0)
    return exp, *closed_loop_datasets(exp)


def test_delta_sweep_arrays_and_risk_levels(ns_sweep) -> None:
    exp, ds, attrs = ns_sweep
    deltas = ds["deltas"]
    np.testing.assert_array_equal(deltas, sorted(DELTAS))
    for name in ("violation_rate", "violation_rate_untightened", "violation_rate_pooled",
                 "delta_sweep_solve_ms_median"):
        assert ds[name].shape == deltas.shape, name
    # Exact node amplitudes: A(t) = exp(-2 nu t) is monotone and nearly affine in xi ~ U[-1, 1]
    # (std 1/sqrt(3)), so the tightened bound mu + Phi^-1(1 - delta) sigma <= b (eq.
    # smpc_chance_tightened, Gaussian quantile) admits exactly the draws with
    # xi <= Phi^-1(1 - delta)/sqrt(3): the violated fraction is the fraction of draws above.
    # (Its expectation (1 - Phi^-1(1 - delta)/sqrt(3))/2 is 0.025, 0.130, 0.257 at delta =
    # 0.05, 0.1, 0.2: the Gaussian quantile is not conservative for a uniform response at
    # delta >~ 0.08; measured here 0, 0.031, 0.234 at delta = 0.01, 0.05, 0.2.)
    xi = exp.xi_true
    beyond = np.array([np.mean(xi > norm.ppf(1.0 - d) / np.sqrt(3.0)) for d in deltas])
    np.testing.assert_array_equal(ds["violation_rate"], beyond)
    assert ds["violation_rate"][0] == 0.0  # delta = 0.01: no draw violates
    assert ds["violation_rate"][1] <= 0.05  # the configured delta holds
    assert np.all(np.diff(ds["violation_rate"]) >= 0)  # more risk allowed, more violations
    # the nominal constraint C mu <= b does not depend on delta and is violated far above it
    assert np.all(ds["violation_rate_untightened"] == attrs["violation_rate_untightened"])
    assert np.all(ds["violation_rate_untightened"] > 2 * deltas.max())
    assert np.all(ds["violation_rate_untightened"] > ds["violation_rate"])
    # the configured delta (0.05) is the run of the main experiment, reused
    i = int(np.flatnonzero(deltas == 0.05)[0])
    assert ds["violation_rate"][i] == attrs["violation_rate"]
    assert exp.delta_sweep[0.05] is exp.constrained["tightened"]
    metrics = experiment_metrics(exp)
    assert metrics["ns.smpc.delta_sweep_max_excess"] == pytest.approx(
        float(np.max(ds["violation_rate"] - deltas)))
    assert metrics["ns.smpc.delta"] == 0.05  # existing keys keep their meaning


def test_delta_sweep_runs_are_real_closed_loops(ns_sweep) -> None:
    """A smaller δ backs the predicted mean further off the bound (eq. smpc_chance_tightened)."""
    exp, ds, _ = ns_sweep
    rows = np.atleast_2d(exp.setup.constraints.rows)
    bounds = np.asarray(exp.setup.constraints.bounds)
    margins = []
    for delta in ds["deltas"]:
        loop = exp.delta_sweep[float(delta)].loops[0]  # the one loop without feedback
        predicted = loop.predicted_mean[1:] @ rows.T  # (K, q) C mu of the controller
        margins.append(float(np.min(bounds[None] - predicted)))
    assert margins[0] > margins[1] > margins[2], margins
    assert not np.allclose(exp.delta_sweep[0.01].loops[0].inputs,
                           exp.delta_sweep[0.2].loops[0].inputs)


def test_delta_sweep_bad_or_empty(ns_fields: dict) -> None:
    case = get_case("ns")
    with pytest.raises(ValueError, match="delta_sweep"):
        run_experiment(case, ns_fields, paper_smpc("ns", {"n_true": 4, "open_loop": False,
                                         "chance": {"delta_sweep": [0.05, 1.5]}}),
                       feedback="none", seed=0)
    exp = run_experiment(case, ns_fields, paper_smpc("ns", {"n_true": 4, "open_loop": False,
                                           "chance": {"delta_sweep": []}}), feedback="none", seed=0)
    ds, _ = closed_loop_datasets(exp)
    assert "deltas" not in ds and "ns.smpc.delta_sweep_max_excess" not in experiment_metrics(exp)


def test_violation_figure_draws_the_sweep(ns_sweep, tmp_path) -> None:
    _, ds, attrs = ns_sweep
    path = tmp_path / "closed_loop.h5"
    write_artifact(path, "closed_loop", ds, attrs=attrs)
    out = fig_violation_rates(path, [tmp_path / "v.png"], "ns")
    assert out[0].stat().st_size > 1000


def test_sample_counts() -> None:
    assert sample_counts(paper_baseline("burgers", {"sample_counts": [1000, 100]}), 400) == [
        100, 400, 1000]
    assert sample_counts(paper_baseline("burgers", {"sample_counts": []}), 400) == [400]
    assert sample_counts(paper_baseline("burgers"), 400) == [100, 400, 1000, 10000]
    with pytest.raises(ValueError, match="sample_counts"):
        sample_counts(replace(paper_baseline("burgers"), sample_counts=(1,)), 400)


def _record_members(monkeypatch: pytest.MonkeyPatch, owner: type, method: str,
                    members: Callable[..., int]) -> list[int]:
    """Wrap ``owner.method`` so every call records ``members(self, *args)``: the ensemble size
    the call processed (a count of the work done, deterministic where a time is not)."""
    seen: list[int] = []
    original = getattr(owner, method)

    def spy(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        seen.append(int(members(self, *args)))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(owner, method, spy)
    return seen


def test_ns_mc_work_grows_with_samples(ns_fields: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each MC variant's timed QP updates process every sample: the deviations of 20 and of
    400 samples are formed at every update (CLARABEL: 15·N deviation rows), and the timed
    updates reuse the problem compiled before them."""
    seen = _record_members(monkeypatch, SampleMoments, "deviations",
                           lambda self, z: z.shape[-2])
    result = run_baseline(get_case("ns"), ns_fields, paper_smpc("ns", {"qp_solver": "CLARABEL"}),
                          paper_baseline("ns", {"mc_samples": 400, "timed_updates": 3,
                                                "sample_counts": [20]}), seed=0)
    arrays = result.sweep_arrays()
    np.testing.assert_array_equal(arrays["n_samples"], [20, 400])
    # per sample count and variant (a, b): one compile before the timings + 3 timed updates
    assert seen.count(20) >= 2 * 4 and seen.count(400) >= 2 * 4, seen
    assert set(seen) == {20, 400}
    for v in "ab":  # real QP updates with 20 vs 400 sample deviations
        ms = arrays[f"solve_ms_median_{v}"]
        assert np.all(arrays[f"extrapolated_{v}"] == 0)
        # the timed updates reuse the problem compiled before them (a rebuild inside the
        # timings once made the 20-sample update ~40x slower than it is)
        assert result.timed_rebuilds[v] == 0
        # the configured count is the run the metrics report
        assert ms[1] == pytest.approx(result.metrics()[f"ns.mc_smpc.solve_ms_median_{v}"])


def test_burgers_sample_sweep_stage_and_figure(burgers_fields: dict, tmp_path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    rollouts = _record_members(monkeypatch, UpwindImplicitBurgers, "step_inputs",
                               lambda self, u, *args: np.shape(u)[0])
    objective_members = _record_members(monkeypatch, GradientController, "objective",
                                        lambda self, *args: self.predictor.map.n_members)
    fields = tmp_path / "fields.h5"
    write_artifact(fields, "pce_fields", burgers_fields, attrs={"case": "burgers"})
    outputs = {"baseline": tmp_path / "mc_smpc.h5", "metrics": tmp_path / "metrics.json"}
    params = paper_params("burgers", "baseline", smpc={"horizon": 40},
                          baseline={"mc_samples": 1000, "timed_updates": 2, "chunk": 500,
                           "sample_counts": [50]})
    metrics = baseline_stage.run("burgers", params, {"fields": fields}, outputs)
    art = read_artifact(outputs["baseline"], "mc_smpc", ("n_samples", "solve_ms_median"))
    np.testing.assert_array_equal(art["n_samples"], [50, 1000])
    assert art.attrs["n_samples"] == 1000
    for v in "abc":
        assert art[f"solve_ms_median_{v}"].shape == (2,)
        assert art[f"solve_ms_median_{v}"][1] == pytest.approx(
            metrics[f"burgers.mc_smpc.solve_ms_median_{v}"])
    np.testing.assert_array_equal(art["solve_ms_median"], art["solve_ms_median_a"])
    # sampling variants, 20x the samples: (a) rolls out 50, then one 500-sample chunk (scaled
    # by 1000/500, so the recorded time covers 1000), after a one-sample warm-up each;
    # (b) evaluates the cost over all 50, then all 1000 samples (two chunks) at each update
    assert rollouts == [1, 50, 1, 500], rollouts
    sampled = [n for n in objective_members if n > 5]  # not the 5 nodes nor the 1 mean (c)
    assert sampled == [50] * 2 + [500] * 4, objective_members
    assert set(variant_times(art)) == {"a", "b", "c"}  # the sweep arrays are not variants
    loop = tmp_path / "closed_loop.h5"
    write_artifact(loop, "closed_loop", {"t": np.arange(3.0)}, attrs={"solve_ms_median": 2.0})
    out = fig_speedup_vs_samples(outputs["baseline"], loop, [tmp_path / "s.png"], "burgers")
    assert out[0].stat().st_size > 1000


def test_cantelli_tightening_holds_every_swept_delta(ns_sweep, ns_fields: dict) -> None:
    """Cantelli κ = √((1 − δ)/δ) bounds P[C z > b] by δ for any law of ξ, unlike Φ⁻¹(1 − δ)."""
    rows = ChanceConstraints(np.eye(1), np.zeros(1), np.array([0.2]), quantile_kind="cantelli")
    assert rows.quantile() == pytest.approx([2.0])
    with pytest.raises(ValueError, match="quantile"):
        ChanceConstraints(np.eye(1), np.zeros(1), np.array([0.2]), quantile_kind="student")
    exp = run_experiment(get_case("ns"), ns_fields,
                         paper_smpc("ns", {"n_true": 64, "open_loop": False, "verification": False,
                          "chance": {"delta_sweep": [0.05, 0.2], "quantile": "cantelli"}}),
                         feedback="none", seed=0)
    ds, _ = closed_loop_datasets(exp)
    assert np.all(ds["violation_rate"] <= ds["deltas"]), ds["violation_rate"]
    gaussian = dict(zip(ns_sweep[1]["deltas"], ns_sweep[1]["violation_rate"], strict=True))
    assert gaussian[0.2] > 0.2  # the Gaussian back-off at the same draws (see above)
    assert ds["violation_rate"][-1] < gaussian[0.2]


def test_pce_quantile_calibrates_every_swept_delta(ns_fields: dict) -> None:
    """The expansion's own (1 − δ) quantile (``quantile: pce``; a linear constraint of the QP
    for this monotone amplitude): exact nodes, ε_P = 0, the paper's loop of node states.

    A(t; ξ) decreases in ξ, so the tightened lower bound admits exactly the draws with
    ξ ≤ F⁻¹(1 − δ) = 1 − 2δ of ξ ~ U[−1, 1]: the violated fraction is the fraction of the
    64 draws above, a Binomial(64, δ)/64 variable (mean δ: calibrated, unlike the Gaussian
    back-off's (1 − Φ⁻¹(1 − δ)/√3)/2 above).
    """
    exp = run_experiment(get_case("ns"), ns_fields,
                         paper_smpc("ns", {"n_true": 64, "open_loop": False, "verification": False,
                          "chance": {"delta_sweep": [0.05, 0.1, 0.2], "quantile": "pce"}}),
                         feedback="none", seed=0)
    ds, _ = closed_loop_datasets(exp)
    beyond = np.array([np.mean(exp.xi_true > 1.0 - 2.0 * d) for d in ds["deltas"]])
    np.testing.assert_array_equal(ds["violation_rate"], beyond)
    assert experiment_metrics(exp)["ns.smpc.n_fallback"] == 0
