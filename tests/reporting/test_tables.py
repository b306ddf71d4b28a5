"""Tables: metrics merge, paper comparison, scaling and timing tables, and the tables stage."""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

import pytest

from pinnpce.config import CASE_STAGES, artifact_paths, load_config, stage_params
from pinnpce.io import write_json
from pinnpce.pdes import CASES
from pinnpce.reporting import (
    MetricsMergeError,
    PaperClaim,
    PaperValuesError,
    compare_with_paper,
    derived_metrics,
    load_paper_values,
    merge_metrics,
    read_benchmarks,
    scaling_metrics,
    scaling_rows,
    timing_metrics,
    write_paper_comparison,
    write_timing_table,
)
from pinnpce.reporting.metric_kinds import deterministic_keys
from pinnpce.reporting.paper_comparison import TARGET_TOLERANCE
from pinnpce.reporting.timing_table import run_totals
from pinnpce.stages import tables as tables_stage

REPO = Path(__file__).resolve().parents[2]
PAPER_VALUES = REPO / "config" / "paper_values.yaml"
CONTRACT_KEY = re.compile(r"^(burgers|kdv|ns)\.[a-z_]+\.[A-Za-z0-9_]+$")

BENCHMARK_HEADER = "\t".join(["s", "h:m:s", "max_rss", "max_vms", "max_uss", "max_pss", "io_in",
                              "io_out", "mean_load", "cpu_time"])


def _benchmark(path: Path, seconds: float, rss: str = "120.5", cpu: str = "1.0",
               finished: float | None = None) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"{BENCHMARK_HEADER}\n{seconds}\t0:00:01\t{rss}\t200\t100\t100\t0\t0\t"
                    f"90.0\t{cpu}\n")
    if finished is not None:
        os.utime(path, (finished, finished))
    return path


def _claim(metric: str, comparison: str, value: float | None = None,
           low: float | None = None, high: float | None = None, **extra: str) -> PaperClaim:
    return PaperClaim(metric=metric, value=value, low=low, high=high, comparison=comparison,
                      approx=False, description="d", source="s", **extra)


def test_paper_values_file_is_valid_and_uses_metric_keys() -> None:
    claims = load_paper_values(PAPER_VALUES)
    assert len(claims) >= 30
    for claim in claims:
        assert CONTRACT_KEY.match(claim.metric), claim.metric
        assert claim.description and claim.source


def test_paper_numbers_live_only_in_the_paper_values_file() -> None:
    """The code computing and reporting reproduced values never spells a paper number."""
    distinctive = [c.value for c in load_paper_values(PAPER_VALUES)
                   if c.value is not None and len(f"{c.value:g}".strip("0.-")) >= 3]
    assert len(distinctive) >= 10
    sources = [*sorted((REPO / "src" / "pinnpce" / "reporting").glob("*.py")),
               *sorted((REPO / "src" / "pinnpce" / "plotting").glob("*.py")),
               REPO / "src" / "pinnpce" / "stages" / "tables.py",
               REPO / "src" / "pinnpce" / "stages" / "figures.py"]
    for source in sources:
        text = source.read_text()
        for value in distinctive:
            for spelling in {f"{value:g}", repr(value)}:
                assert not re.search(rf"(?<![\w.]){re.escape(spelling)}(?![\w])", text), (
                    f"{source.name} contains the paper value {spelling}")


def test_bad_paper_values_file_names_the_key(tmp_path: Path) -> None:
    bad = tmp_path / "pv.yaml"
    bad.write_text("burgers.decay.r_fit:\n  value: 6\n  comparison: roughly\n"
                   "  description: x\n  source: y\n")
    with pytest.raises(PaperValuesError, match=r"burgers\.decay\.r_fit\.comparison"):
        load_paper_values(bad)
    bad.write_text("burgers.decay.r_fit:\n  value: 6\n  range: [1, 2]\n  comparison: target\n"
                   "  description: x\n  source: y\n")
    with pytest.raises(PaperValuesError, match="exactly one of"):
        load_paper_values(bad)


def test_merge_keeps_sources_and_rejects_conflicts_and_nesting(tmp_path: Path) -> None:
    a = write_json(tmp_path / "a.json", {"burgers.pinn.Ep": 0.01, "burgers.pinn.x": None})
    b = write_json(tmp_path / "b.json", {"burgers.smpc.tracking_error": 2e-3})
    merged = merge_metrics([a, b])
    assert merged.values == {"burgers.pinn.Ep": 0.01, "burgers.pinn.x": None,
                             "burgers.smpc.tracking_error": 2e-3}
    assert merged.sources["burgers.smpc.tracking_error"] == str(b)
    c = write_json(tmp_path / "c.json", {"burgers.pinn.Ep": 0.02})
    with pytest.raises(MetricsMergeError, match=r"burgers\.pinn\.Ep.*a\.json.*c\.json"):
        merge_metrics([a, c])
    d = write_json(tmp_path / "d.json", {"burgers.pinn.Ep": [1, 2]})
    with pytest.raises(MetricsMergeError, match="nested"):
        merge_metrics([d])
    e = write_json(tmp_path / "e.json", {"Ep": 1.0})
    with pytest.raises(MetricsMergeError, match="<case>.<group>.<metric>"):
        merge_metrics([e])


def test_comparison_ratios_and_verdicts() -> None:
    claims = [
        _claim("kdv.smpc.tracking_error", "within_range", low=4e-4, high=7e-4),
        _claim("ns.smpc.rmse_controlled", "lower_is_better", 2e-4),
        _claim("burgers.smpc.speedup_online", "higher_is_better", 25.0),
        _claim("burgers.decay.r_fit", "target", 6.0),
        _claim("burgers.pce.mean_rel_l2_max", "upper_bound", 0.06),
        _claim("kdv.timing.controlled_pinn_train_seconds", "lower_is_better", 250.0,
               not_applicable="no controlled PINN"),
        _claim("ns.mc.std_rel", "lower_is_better", 1e-4),
    ]
    values = {"kdv.smpc.tracking_error": 8e-4, "ns.smpc.rmse_controlled": 1e-4,
              "burgers.smpc.speedup_online": 10.0, "burgers.decay.r_fit": 6.3,
              "burgers.pce.mean_rel_l2_max": 0.07}
    sources = {key: f"results/{key.split('.')[0]}/x/metrics.json" for key in values}
    rows = compare_with_paper(claims, values, sources)
    verdicts = [row.verdict for row in rows]
    assert verdicts == ["above range", "meets", "worse", "matches", "exceeds",
                        "not applicable", "not computed"]
    assert rows[0].ratio_low == pytest.approx(2.0) and rows[0].ratio_high == pytest.approx(8 / 7)
    assert rows[1].ratio == pytest.approx(0.5)
    assert rows[3].ratio == pytest.approx(1.05)
    assert rows[1].read_from == "results/ns/x/metrics.json"
    assert "ns" in rows[6].reason and "ns.mc.std_rel" in rows[6].reason


def test_rounded_paper_numbers_match_within_the_tolerance_on_either_side() -> None:
    """A lower/higher-is-better claim within 1 ± TARGET_TOLERANCE of the paper's rounded
    number "matches" (NS tracking error 1.005 x the paper's, reduction 0.9999 x); beyond
    it the direction decides (meets / worse)."""
    claims = [
        _claim("ns.smpc.tracking_error", "lower_is_better", 1.90e-4),
        _claim("ns.smpc.tracking_reduction_pct", "higher_is_better", 98.2),
        _claim("ns.mc.mean_rel", "lower_is_better", 2e-5),
        _claim("ns.mc.std_rel", "lower_is_better", 2e-4),
        _claim("burgers.smpc.speedup_online", "higher_is_better", 25.0),
    ]
    values = {"ns.smpc.tracking_error": 1.005 * 1.90e-4,
              "ns.smpc.tracking_reduction_pct": 0.9999 * 98.2,
              "ns.mc.mean_rel": (1 + 1.01 * TARGET_TOLERANCE) * 2e-5,
              "ns.mc.std_rel": (1 - 1.01 * TARGET_TOLERANCE) * 2e-4,
              "burgers.smpc.speedup_online": (1 - 0.99 * TARGET_TOLERANCE) * 25.0}
    rows = compare_with_paper(claims, values, {})
    assert [r.verdict for r in rows] == ["matches", "matches", "worse", "meets", "matches"]


def test_a_claim_can_show_a_second_metric_beside_the_reproduced_value(tmp_path: Path) -> None:
    """The decay norms compare in the paper's normalisation with ours beside them."""
    claim = _claim("burgers.decay.norm_degree_0_lebesgue", "target", 0.24,
                   beside="burgers.decay.norm_degree_0")
    rows = compare_with_paper([claim], {"burgers.decay.norm_degree_0_lebesgue": 0.2367,
                                        "burgers.decay.norm_degree_0": 0.1674}, {})
    assert rows[0].verdict == "matches" and rows[0].beside == pytest.approx(0.1674)
    assert "`burgers.decay.norm_degree_0`: 0.1674" in rows[0].reproduced_text()
    written = write_paper_comparison(rows, csv_path=tmp_path / "c.csv")
    with written["csv"].open() as handle:
        row = next(csv.DictReader(handle))
    assert row["beside_metric"] == "burgers.decay.norm_degree_0"
    assert float(row["beside_value"]) == pytest.approx(0.1674)
    bad = tmp_path / "bad.yaml"
    bad.write_text("burgers.decay.norm_degree_0_lebesgue: {value: 0.24, comparison: target, "
                   "description: d, source: s, beside: norm}\n")
    with pytest.raises(PaperValuesError, match=r"beside.*metric key"):
        load_paper_values(bad)
    claims = {c.metric: c for c in load_paper_values(PAPER_VALUES)}
    assert claims["burgers.decay.norm_degree_0_lebesgue"].beside == "burgers.decay.norm_degree_0"


def test_scaling_table_from_the_paper_config_matches_the_paper_table() -> None:
    config = load_config(REPO / "config" / "config.yaml", known_cases=list(CASES))
    specs = {case: tables_stage.scaling_spec(case, config[case]) for case in config["cases"]}
    rows = scaling_rows(specs)
    produced = scaling_metrics(rows)
    claims = [c for c in load_paper_values(PAPER_VALUES) if ".scaling." in c.metric]
    assert len(claims) == 12
    for claim in claims:
        assert produced[claim.metric] == claim.value, claim.metric
    burgers = next(r for r in rows if r.case == "burgers")
    assert burgers.distribution_text() == "ν ~ U[0.008, 0.012]"
    assert burgers.N_P == 4


def test_timing_from_benchmark_files_and_derived_speedups(tmp_path: Path) -> None:
    bench = tmp_path / "benchmarks"
    _benchmark(bench / "train_pinn" / "kdv.tsv", 100.0)
    _benchmark(bench / "project_pce" / "kdv.tsv", 5.0, rss="NA")
    _benchmark(bench / "smpc" / "kdv.tsv", 15.0)
    _benchmark(bench / "mc_smpc_baseline" / "kdv.tsv", 480.0)
    timings = read_benchmarks(bench)
    assert {t.stage for t in timings} == {"train", "project", "smpc", "baseline"}
    metrics = timing_metrics(timings, ["kdv"])
    assert metrics["kdv.timing.pipeline_seconds"] == pytest.approx(120.0)
    assert metrics["kdv.timing.baseline_seconds"] == pytest.approx(480.0)
    derived = derived_metrics({**metrics, "kdv.mc_smpc.solve_ms_median": 50.0,
                               "kdv.smpc.solve_ms_median": 2.0,
                               "kdv.mc_smpc.pce_solve_ms_median": 2.0,
                               "kdv.decay.norm_degree_0": 0.2,
                               "kdv.decay.norm_degree_10": 2e-6,
                               "kdv.pinn.train_seconds": 90.0, "kdv.pce.project_seconds": 2.0,
                               "kdv.smpc.n_updates": 4000.0,
                               "kdv.mc_smpc.closed_loop_seconds_extrapolated_a": 700.0})
    # PINN-PCE: 90 + 2 + 4000 x 2 ms = 100 s; MC: 700 s (no offline work stored)
    assert derived["kdv.smpc.end_to_end_seconds"] == pytest.approx(100.0)
    assert derived["kdv.mc_smpc.end_to_end_seconds"] == pytest.approx(700.0)
    assert derived["kdv.smpc.speedup_end_to_end"] == pytest.approx(7.0)
    assert "kdv.smpc.end_to_end_seconds" not in derived_metrics(
        {"kdv.pinn.train_seconds": 90.0, "kdv.pce.project_seconds": 2.0})
    assert derived["kdv.smpc.speedup_online"] == pytest.approx(25.0)
    assert derived["kdv.decay.decades"] == pytest.approx(5.0)
    assert "kdv.smpc.speedup_online" not in derived_metrics(
        {"kdv.smpc.speedup_online": 3.0, "kdv.mc_smpc.solve_ms_median": 50.0,
         "kdv.mc_smpc.pce_solve_ms_median": 2.0})


def test_tables_stage_writes_every_table(tmp_path: Path) -> None:
    results = tmp_path / "results"
    config = load_config([REPO / "config" / "config.yaml", REPO / "config" / "quick.yaml"],
                         known_cases=list(CASES))  # merged, as snakemake --configfile does
    cases = list(config["cases"])
    paths = artifact_paths(None, "tables", results, cases=cases, paper_values=PAPER_VALUES)
    stage_metrics = {
        ("burgers", "decay"): {"burgers.decay.r_fit": 6.5, "burgers.decay.norm_degree_0": 0.25,
                               "burgers.decay.norm_degree_10": 2.5e-6,
                               "burgers.decay.norm_degree_0_lebesgue": 0.35},
        ("kdv", "smpc"): {"kdv.smpc.tracking_error": 5e-4, "kdv.smpc.solve_ms_median": 4.0,
                          "kdv.smpc.n_updates": 100.0},
        ("kdv", "baseline"): {"kdv.mc_smpc.solve_ms_median": 400.0,
                              "kdv.mc_smpc.pce_solve_ms_median": 5.0,
                              "kdv.mc_smpc.closed_loop_seconds_extrapolated_a": 8.0,
                              "kdv.mc_smpc.offline_seconds_a": 2.0},
        ("kdv", "train"): {"kdv.pinn.train_seconds": 9.0},
        ("kdv", "project"): {"kdv.pce.project_seconds": 0.5},
        ("ns", "validate"): {"ns.mc.mean_rel": 1e-5, "ns.mc.std_rel": None},
    }
    for case in cases:
        for stage in CASE_STAGES:
            write_json(paths["inputs"][f"{case}_{stage}_metrics"],
                       stage_metrics.get((case, stage), {}))
    for stage in ("train", "project", "smpc", "baseline"):
        _benchmark(paths["inputs"][f"kdv_{stage}_benchmark"], {"train": 30.0}.get(stage, 5.0))
    params = stage_params(config, None, "tables")
    returned = tables_stage.run(None, params, paths["inputs"], paths["outputs"])

    merged = json.loads(paths["outputs"]["metrics"].read_text())
    assert merged["burgers.decay.r_fit"] == 6.5
    assert merged["ns.mc.std_rel"] is None and "ns.mc.std_rel" not in returned
    assert merged["burgers.scaling.N_P"] == 4.0
    assert merged["kdv.timing.pipeline_seconds"] == pytest.approx(40.0)
    assert merged["kdv.smpc.speedup_online"] == pytest.approx(80.0)  # 400 / 5 ms
    # PINN-PCE 9 + 0.5 + 100 x 5 ms = 10 s; MC 8 + 2 s = 10 s
    assert merged["kdv.smpc.end_to_end_seconds"] == pytest.approx(10.0)
    assert merged["kdv.smpc.speedup_end_to_end"] == pytest.approx(1.0)
    assert merged["burgers.decay.decades"] == pytest.approx(5.0)
    sources = json.loads((paths["outputs"]["metrics"].parent / "metrics_sources.json")
                         .read_text())
    assert sources["kdv.smpc.speedup_online"] == (
        "derived: kdv.mc_smpc.solve_ms_median / kdv.mc_smpc.pce_solve_ms_median")

    with paths["outputs"]["paper_comparison_csv"].open() as handle:
        rows = {row["metric"]: row for row in csv.DictReader(handle)}
    claims = load_paper_values(PAPER_VALUES)
    assert set(rows) == {c.metric for c in claims}
    r_fit = rows["burgers.decay.r_fit"]
    assert float(r_fit["reproduced"]) == 6.5
    assert float(r_fit["ratio"]) == pytest.approx(6.5 / float(r_fit["paper_value"]))
    assert r_fit["read_from"].endswith("results/burgers/decay/metrics.json")
    assert rows["kdv.smpc.tracking_error"]["verdict"] == "in range"
    assert rows["ns.smpc.rmse_controlled"]["verdict"] == "not computed"
    assert rows["kdv.timing.controlled_pinn_train_seconds"]["verdict"] == "not applicable"
    md = paths["outputs"]["paper_comparison_md"].read_text()
    assert "| `burgers.decay.r_fit` |" in md
    assert r"\label{tab:paper_comparison}" in paths["outputs"]["paper_comparison_tex"].read_text()
    scaling = paths["outputs"]["scaling_parameters_tex"].read_text()
    assert r"\label{tab:scaling_parameters}" in scaling and r"\nu\sim\mathbb{U}" in scaling
    assert "| burgers | ν ~ U[0.008, 0.012] | 1 | 3 | 4 | 5 |" in (
        paths["outputs"]["scaling_parameters_md"].read_text())
    timing = paths["outputs"]["timing_md"].read_text()
    assert "| train | train_pinn | kdv | 30 |" in timing
    assert "## Speedups" in timing and "| kdv | 40 | 10 | 10 | 5 | 400 | 80 | 1 |" in timing


def test_scaling_table_names_each_parameter_family() -> None:
    base = {"parameter": "nu", "range": [0.008, 0.012], "M": 1, "P": 3, "N_s": 5}
    rows = scaling_rows({
        "a": {**base, "family": "jacobi", "shape": {"jacobi_alpha": 1.0, "jacobi_beta": 0.5}},
        "b": {**base, "family": "laguerre", "shape": {"laguerre_shape": 3.0}},
        "c": {**base, "family": "lognormal"}, "d": {**base, "family": "hermite"},
    })
    assert [r.distribution_text() for r in rows] == [
        "ν ~ 0.008 + (0.012 − 0.008) Beta(1.5, 2)", "ν ~ Gamma(k=3), mean 0.01, std 0.002",
        "ν ~ LogNormal, mean 0.01, std 0.002", "ν ~ N(0.01, 0.002²)"]
    assert rows[0].distribution_text(latex=True) == (
        r"$\nu\sim0.008+(0.012-0.008)\,\mathrm{Beta}(1.5,2)$")
    spec = tables_stage.scaling_spec("kdv", {"pde": {"family": "laguerre", "laguerre_shape": 2},
                                             "pce": {"order": 3}, "quadrature": {"n_nodes": 4}})
    assert spec["family"] == "laguerre" and spec["shape"] == {"laguerre_shape": 2.0}


def _speed_inputs(**extra: float) -> dict[str, float]:
    """One case's stage metrics: 100 s offline, 10 updates of 2 ms; MC (a) loop 30 s,
    (b) 300 s with 5 s of sampling, (c) 0.01 s with 20 s offline; two constrained loops."""
    return {"kdv.pinn.train_seconds": 98.0, "kdv.pce.project_seconds": 2.0,
            "kdv.smpc.n_updates": 10.0, "kdv.mc_smpc.pce_solve_ms_median": 2.0,
            "kdv.mc_smpc.closed_loop_seconds_extrapolated_a": 30.0,
            "kdv.mc_smpc.closed_loop_seconds_extrapolated_b": 300.0,
            "kdv.mc_smpc.offline_seconds_b": 5.0,
            "kdv.mc_smpc.closed_loop_seconds_extrapolated_c": 0.01,
            "kdv.mc_smpc.offline_seconds_c": 20.0,
            "kdv.smpc.constrained_solve_ms_median": 50.0,
            "kdv.smpc.constrained_solve_ms_median_untightened": 40.0, **extra}


def test_speed_story_break_even_and_amortised_speedups() -> None:
    """K* = (T_off − T_v)/(L_v − L), the amortised speedup over the recorded loops, and no
    break-even where the variant's loop is not slower."""
    derived = derived_metrics(_speed_inputs())
    assert derived["kdv.smpc.offline_seconds"] == pytest.approx(100.0)
    assert derived["kdv.smpc.loop_seconds"] == pytest.approx(0.02)
    assert derived["kdv.smpc.reproduction_loops"] == 3  # controlled + 2 constrained
    # (a): nothing offline; K* = 100 / (30 − 0.02); K = 3 loops
    assert derived["kdv.smpc.break_even_loops_a"] == pytest.approx(100.0 / 29.98)
    assert derived["kdv.smpc.speedup_end_to_end_a"] == pytest.approx(30.0 / 100.02)
    assert derived["kdv.smpc.speedup_amortised_a"] == pytest.approx(90.0 / 100.06)
    # (b) samples the trained surrogate: T_b = 100 + 5 > T_off, so ahead from the first loop
    assert derived["kdv.mc_smpc.offline_total_seconds_b"] == pytest.approx(105.0)
    assert derived["kdv.smpc.break_even_loops_b"] == 0.0
    assert derived["kdv.smpc.speedup_end_to_end_b"] == pytest.approx(405.0 / 100.02)
    # (c): its loop is faster than the PINN-PCE's: no break-even
    assert "kdv.smpc.break_even_loops_c" not in derived
    assert derived["kdv.smpc.speedup_amortised_c"] == pytest.approx(
        (120.0 + 3 * 0.01) / (100.0 + 3 * 0.02))
    # a stage's own value wins; a missing input leaves the metric out
    assert "kdv.smpc.break_even_loops_a" not in derived_metrics(
        _speed_inputs(**{"kdv.smpc.break_even_loops_a": 7.0}))
    assert "kdv.smpc.speedup_amortised_a" not in derived_metrics(
        {k: v for k, v in _speed_inputs().items() if k != "kdv.pce.project_seconds"})


def test_the_paper_timings_compare_one_closed_loop_with_one_closed_loop() -> None:
    """"MPC simulation time" reads one closed loop's wall time (the whole smpc rule beside
    it), "total execution time" train + project + that one loop."""
    claims = {c.metric: c for c in load_paper_values(PAPER_VALUES)}
    simulation = next(c for c in claims.values() if c.description.startswith("MPC simulation"))
    assert (simulation.metric, simulation.beside) == ("kdv.smpc.loop_seconds_median",
                                                      "kdv.timing.smpc_seconds")
    total = next(c for c in claims.values() if c.description.startswith("total execution"))
    assert (total.metric, total.beside) == ("kdv.timing.pipeline_one_loop_seconds",
                                            "kdv.timing.pipeline_seconds")
    values = {"kdv.timing.train_seconds": 100.0, "kdv.timing.project_seconds": 5.0,
              "kdv.timing.smpc_seconds": 700.0, "kdv.timing.pipeline_seconds": 805.0,
              "kdv.smpc.loop_seconds_median": 12.5}
    values.update(derived_metrics(values))
    assert values["kdv.timing.pipeline_one_loop_seconds"] == pytest.approx(117.5)
    rows = {r.claim.metric: r for r in compare_with_paper([simulation, total], values, {})}
    assert rows["kdv.smpc.loop_seconds_median"].reproduced == 12.5
    assert rows["kdv.smpc.loop_seconds_median"].beside == 700.0
    assert rows["kdv.timing.pipeline_one_loop_seconds"].beside == 805.0
    assert "kdv.timing.pipeline_one_loop_seconds" not in derived_metrics(
        {k: v for k, v in values.items() if k not in ("kdv.smpc.loop_seconds_median",
                                                      "kdv.timing.pipeline_one_loop_seconds")})


def test_cpu_seconds_totals_and_the_longest_jobs_open_timing_md(tmp_path: Path) -> None:
    """CPU beside wall per rule (``_cpu_seconds`` metrics, timing keys by metric_kinds), and
    the opening: the five longest jobs, the wall and CPU sums and the elapsed wall from the
    first job's start (file time minus wall) to the last job's end."""
    bench = tmp_path / "benchmarks"
    t0 = 1_700_000_000.0
    jobs = {("train_pinn", "kdv"): (100.0, "80.5", t0 + 100), ("smpc", "kdv"): (600.0, "550",
            t0 + 800), ("train_pinn", "ns"): (50.0, "NA", t0 + 50),
            ("project_pce", "kdv"): (5.0, "4", t0 + 110), ("validate", "kdv"): (7.0, "6",
            t0 + 120), ("reference", "kdv"): (2.0, "1", t0 + 2)}
    for (rule, case), (wall, cpu, end) in jobs.items():
        _benchmark(bench / rule / f"{case}.tsv", wall, cpu=cpu, finished=end)
    timings = read_benchmarks(bench)
    metrics = timing_metrics(timings, ["kdv", "ns"])
    assert metrics["kdv.timing.train_cpu_seconds"] == pytest.approx(80.5)
    assert metrics["kdv.timing.smpc_cpu_seconds"] == pytest.approx(550.0)
    assert "ns.timing.train_cpu_seconds" not in metrics  # NA: no CPU sample
    assert metrics["ns.timing.train_seconds"] == pytest.approx(50.0)
    assert not deterministic_keys(metrics)  # every timing key is left out of the comparisons
    totals = run_totals(timings)
    assert totals.jobs == 6 and totals.cpu_jobs == 5
    assert totals.wall_seconds == pytest.approx(764.0)
    assert totals.cpu_seconds == pytest.approx(641.5)
    assert totals.elapsed_seconds == pytest.approx(800.0)  # t0 (ns, kdv train) to t0 + 800
    assert [(t.rule, t.target) for t in totals.longest] == [
        ("smpc", "kdv"), ("train_pinn", "kdv"), ("train_pinn", "ns"), ("validate", "kdv"),
        ("project_pce", "kdv")]
    text = write_timing_table(tmp_path / "timing.md", timings, metrics, ["kdv"]).read_text()
    opening = text.split("## Every rule", 1)[0]
    assert "6 benchmarked jobs: wall 764 s in all" in opening
    assert "CPU 641.5 s (10.7 min) (5 of the 6 jobs have a CPU record)" in opening
    assert "elapsed wall 800 s (13.3 min)" in opening
    assert "| 1 | smpc | kdv | 600 | 550 | 0.9167 |" in opening
    assert "| 3 | train_pinn | ns | 50 | — | — |" in opening
    assert "reference" not in opening  # the sixth job is not among the five longest
    assert "| smpc | smpc | kdv | 600 | 550 |" in text.split("## Every rule", 1)[1]


def test_speed_story_in_timing_md_and_readings_in_the_comparison(tmp_path: Path) -> None:
    values = _speed_inputs(**{"kdv.smpc.speedup_online": 20.0,
                              "kdv.mc_smpc.extrapolated_a": 1.0})
    values.update(derived_metrics(values))
    text = write_timing_table(tmp_path / "timing.md", [], values, ["kdv"]).read_text()
    row_a = next(line for line in text.splitlines() if line.startswith("| kdv | (a)"))
    assert "30 (extrapolated)" in row_a and "3.336" in row_a  # L_a and K* = 100/29.98
    assert "none (MC loop not slower)" in next(
        line for line in text.splitlines() if line.startswith("| kdv | (c)"))
    claim = PaperClaim("kdv.smpc.speedup_end_to_end", None, 30.0, 100.0, "within_range", False,
                       "speedup", "sec:intro",
                       readings=(("online", "kdv.smpc.speedup_online"),
                                 ("end to end", "kdv.smpc.speedup_end_to_end_a"),
                                 ("amortised", "kdv.smpc.speedup_amortised_a"),
                                 ("missing", "kdv.smpc.speedup_nowhere")))
    row = compare_with_paper([claim], values, {})[0]
    verdicts = {r.label: r.verdict for r in row.readings}
    assert verdicts == {"online": "below range", "end to end": "below range",
                        "amortised": "below range", "missing": "not computed"}
    assert row.closest_reading().label == "online"  # 20 is nearest to 30
    assert "closest: online" in row.readings_text()
    written = write_paper_comparison([row], md_path=tmp_path / "c.md", csv_path=tmp_path / "c.csv")
    assert "Readings: online 20 (below range)" in written["md"].read_text()
    with written["csv"].open() as handle:
        assert next(csv.DictReader(handle))["closest_reading"] == "online"


def test_paper_speedup_claims_name_their_readings(tmp_path: Path) -> None:
    claims = [c for c in load_paper_values(PAPER_VALUES) if ".speedup" in c.metric]
    assert claims and all(c.readings for c in claims)
    for claim in claims:
        assert {label for label, _ in claim.readings} == {"online", "end to end", "amortised"}
    bad = tmp_path / "paper_values.yaml"
    bad.write_text("kdv.smpc.x: {value: 1, comparison: target, description: d, source: s, "
                   "readings: [kdv.smpc.y]}\n")
    with pytest.raises(PaperValuesError, match=r"kdv.smpc.x.readings: expected a mapping"):
        load_paper_values(bad)


def test_timing_says_where_the_sampled_cpu_misses_worker_processes(tmp_path: Path) -> None:
    from pinnpce.reporting.timing_table import StageTiming, write_timing_table

    timing = StageTiming(rule="smpc", stage="smpc", target="burgers", seconds=10.0,
                         max_rss_mb=1.0, repeats=1, path=tmp_path / "smpc.tsv",
                         cpu_seconds=6.0)
    with_note = write_timing_table(tmp_path / "a.md", [timing], {}, ["burgers"],
                                   worker_rules=["smpc"]).read_text()
    assert "The rules `smpc` run their plants in worker processes" in with_note
    plain = write_timing_table(tmp_path / "b.md", [timing], {}, ["burgers"]).read_text()
    assert "worker processes" not in plain
