"""END-TO-END: `snakemake -j2 --configfile config/quick.yaml` in a temporary copy.

One real run of the whole quick pipeline (every stage of every case, every figure,
every table), then checks on what it produced: every artifact exists, metrics.json
holds every contract key of docs/ARCHITECTURE.md with a finite value, the figures are
non-empty images, a second invocation has nothing to do, edits rerun exactly what
they touch (on the real artifacts), and `snakemake --report` builds report.html.
Target: the run under 10 minutes on 2 cores (`pytest -m e2e` runs only this file).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from workflow_helpers import (
    CASES,
    CROSS_RUN_FILES,
    QUICK,
    REPO,
    bumped_setting,
    case_runs,
    dry_run,
    edit_config,
    figure_jobs,
    quick_config,
    shared_quick_run,
    snakemake,
)

from pinnpce.config import (
    RULE_NAMES,
    TABLE_FILES,
    artifact_paths,
    multi_xi_cases,
    stage_params,
)
from pinnpce.io import config_sha256, read_provenance
from pinnpce.pdes import CASES as PDE_CASES
from pinnpce.reporting.provenance_table import RECORDED_SUFFIXES
from pinnpce.stages.figures import FIGURES, figure_applies

pytestmark = [pytest.mark.e2e, pytest.mark.quick_run]

TIME_LIMIT_SECONDS = 600

#: The metrics contract of docs/ARCHITECTURE.md ("Artifact contract").
CONTRACT_PER_CASE = (
    "pinn.train_seconds", "pinn.val_rel_l2", "pinn.Ep",
    "pce.mean_rel_l2_max", "pce.std_rel_l2_max",
    "decay.r_fit", "mc.mean_rel", "mc.std_rel",
    "smpc.tracking_error", "smpc.solve_ms_median",
    "mc_smpc.solve_ms_median", "smpc.speedup_online",
    "smpc.speedup_end_to_end", "smpc.violation_rate",
)
CONTRACT_NS = (
    "ns.smpc.rmse_uncontrolled", "ns.smpc.rmse_controlled", "ns.smpc.control_min",
    "ns.smpc.control_max", "ns.smpc.tracking_reduction_pct",
)


def contract_keys() -> list[str]:
    """The contract's keys for the quick config's cases (``smpc.violation_rate`` only where the
    case's chance constraint is enabled)."""
    quick = quick_config()
    keys = [f"{case}.{metric}" for case in CASES for metric in CONTRACT_PER_CASE
            if metric != "smpc.violation_rate"
            or quick[case]["smpc"].get("chance", {}).get("enabled", True)]
    return keys + (list(CONTRACT_NS) if "ns" in CASES else [])


def expected_figures() -> list[str]:
    """The figures of the quick run: every case drawn configured and running the stages
    drawn (:func:`pinnpce.stages.figures.figure_applies`)."""
    multi = multi_xi_cases(quick_config(), dict(PDE_CASES))
    return [name for name in FIGURES if figure_applies(name, case_runs(), multi)]


@pytest.fixture(scope="session")
def quick_run() -> tuple[Path, float | None]:
    """The repo copy after one full quick run, and the run's wall time in seconds."""
    repo, elapsed, result = shared_quick_run()
    if result.returncode != 0:
        failed = sorted({line.split("Error in rule ")[1].rstrip(":")
                         for line in result.stderr.splitlines() if "Error in rule " in line})
        logs = []
        for log in sorted((repo / "results" / "logs").rglob("*.log")):
            text = log.read_text(errors="replace")
            if "Error" in text or "Traceback" in text:
                logs.append(f"--- {log.relative_to(repo)}\n{text[-1500:]}")
        pytest.fail(f"quick workflow failed after {elapsed or 0:.0f} s; failed rules {failed}\n"
                    f"{result.stderr[-4000:]}\n" + "\n".join(logs[:6]), pytrace=False)
    return repo, elapsed


def test_quick_workflow_runs_under_ten_minutes(quick_run: tuple[Path, float]) -> None:
    _, elapsed = quick_run
    if elapsed is None:
        pytest.skip("PINNPCE_E2E_REUSE: an earlier run was reused, its wall time is unknown")
    repo = quick_run[0]
    job_seconds = cpu_seconds = 0.0
    for tsv in (repo / "results" / "benchmarks").rglob("*.tsv"):
        header, values = tsv.read_text().splitlines()[:2]
        row = dict(zip(header.split("\t"), values.split("\t"), strict=False))
        job_seconds += float(row.get("s", 0) or 0)
        cpu_seconds += float(row.get("cpu_time", 0) or 0)
    print(f"quick workflow: wall {elapsed:.1f} s; jobs' wall times sum {job_seconds:.0f} s, "
          f"their CPU times {cpu_seconds:.0f} s (Snakemake's sampled cpu_time: a lower bound)")
    assert elapsed < TIME_LIMIT_SECONDS, f"quick workflow took {elapsed:.0f} s"


def test_every_artifact_exists(quick_run: tuple[Path, float]) -> None:
    repo, _ = quick_run
    missing = []
    for case in CASES:
        for stage in case_runs()[case]:
            paths = artifact_paths(case, stage, repo / "results")
            for path in [*paths["outputs"].values(), paths["log"], paths["benchmark"]]:
                if not path.is_file() or (path.suffix != ".log" and path.stat().st_size == 0):
                    missing.append(str(path.relative_to(repo)))
            for name, path in paths["outputs"].items():
                if path.suffix == ".h5":
                    with h5py.File(path, "r") as handle:
                        assert len(handle.keys()) > 0, f"{path}: no datasets"
                if name == "metrics":
                    metrics = json.loads(path.read_text())
                    assert metrics and all(key.startswith(f"{case}.") for key in metrics), path
    for file in TABLE_FILES.values():
        path = repo / "results" / "tables" / file
        if not path.is_file() or path.stat().st_size == 0:
            missing.append(str(path.relative_to(repo)))
    for name in expected_figures():
        for suffix in (".pdf", ".png"):
            path = repo / "results" / "figures" / f"{name}{suffix}"
            if not path.is_file():
                missing.append(str(path.relative_to(repo)))
    assert not missing, f"missing or empty: {missing}"
    assert not list((repo / "results").rglob("*.tmp*")), "temporary files left behind"
    assert not list((repo / "results").rglob("checkpoint.pt")), "training checkpoint left"


def test_metrics_json_has_every_contract_key(quick_run: tuple[Path, float]) -> None:
    repo, _ = quick_run
    metrics = json.loads((repo / "results" / "tables" / "metrics.json").read_text())
    missing = [key for key in contract_keys() if key not in metrics]
    assert not missing, f"metrics.json lacks contract keys {missing}"
    not_numbers = {key: metrics[key] for key in contract_keys()
                   if not isinstance(metrics[key], int | float) or isinstance(metrics[key], bool)
                   or not math.isfinite(metrics[key])}
    assert not not_numbers, f"contract keys without a finite number: {not_numbers}"
    # The contract as written in docs/ARCHITECTURE.md, in case it grew beyond the lists here.
    text = (REPO / "docs" / "ARCHITECTURE.md").read_text()
    block = text.split("## Artifact contract", 1)[1].split("```")[1]
    tokens = block.split()
    assert {f"<case>.{metric}" for metric in CONTRACT_PER_CASE} <= set(tokens)
    for token in tokens:
        if token.startswith("<case>."):
            for case in CASES:
                key = token.replace("<case>", case)
                # a case with its chance constraint off has no violation rate (contract_keys)
                assert key in metrics or (token == "<case>.smpc.violation_rate"
                                          and key not in contract_keys()), key
        elif token.startswith("ns.") and "ns" in CASES:
            assert token in metrics, token


def test_figures_are_nonempty_images(quick_run: tuple[Path, float]) -> None:
    from matplotlib import image

    repo, _ = quick_run
    for name in expected_figures():
        png = repo / "results" / "figures" / f"{name}.png"
        pdf = repo / "results" / "figures" / f"{name}.pdf"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
        pixels = image.imread(png)
        assert pixels.ndim == 3 and pixels.shape[0] > 100 and pixels.shape[1] > 100, png
        assert float(np.std(pixels[..., :3])) > 0.01, f"{png} is a blank image"
        data = pdf.read_bytes()
        assert data[:5] == b"%PDF-" and len(data) > 2000, pdf


def test_second_invocation_has_nothing_to_do(quick_run: tuple[Path, float]) -> None:
    repo, _ = quick_run
    assert dry_run(repo, "--configfile", QUICK) == []


@pytest.fixture()
def run_copy(quick_run: tuple[Path, float], tmp_path: Path) -> Path:
    """A private copy of the finished run (artifacts, mtimes and .snakemake metadata)."""
    repo = tmp_path / "repo"
    shutil.copytree(quick_run[0], repo, symlinks=True)
    return repo


def test_smpc_edit_reruns_smpc_downstream_on_real_artifacts(run_copy: Path) -> None:
    case = CASES[-1]
    key, value = bumped_setting(case, "smpc")
    edit_config(run_copy / QUICK, case, "smpc", key, value)
    jobs = set(dry_run(run_copy, "--configfile", QUICK))
    before = quick_config()
    after = copy.deepcopy(before)
    after[case]["smpc"][key] = value
    touched = {(case, "smpc"), (case, "baseline")}
    if "actuator_sweep" in case_runs()[case] and stage_params(
            after, case, "actuator_sweep") != stage_params(before, case, "actuator_sweep"):
        touched.add((case, "actuator_sweep"))  # the sweep reads smpc too (not chance)
    expected = ({(RULE_NAMES[stage], case) for _, stage in touched}
                | {("tables", None), ("provenance", None), ("all", None)}
                | figure_jobs(touched))
    assert jobs == expected, sorted(jobs ^ expected, key=str)


def test_pinn_edit_reruns_one_chain_on_real_artifacts(run_copy: Path) -> None:
    case = CASES[0]
    key, value = bumped_setting(case, "pinn")
    edit_config(run_copy / QUICK, case, "pinn", key, value)
    jobs = set(dry_run(run_copy, "--configfile", QUICK))
    chain = [s for s in case_runs()[case] if s != "reference"]
    expected = ({(RULE_NAMES[s], case) for s in chain}
                | {("tables", None), ("provenance", None), ("all", None)}
                | figure_jobs({(case, s) for s in chain}))
    assert jobs == expected, sorted(jobs ^ expected, key=str)


#: The shipped ablation with the fewest own stages in the quick config (NS smpc and
#: baseline; every other one retrains a PINN).
CHEAPEST_ABLATION = "config/ablations/ns_cvxpy_qp.yaml"


def paper_run_checksums(repo: Path) -> dict[str, str]:
    """SHA-256 of every file of the paper run under results/ (not results/runs/, not the
    cross-run ablations table)."""
    sums = {}
    for path in sorted((repo / "results").rglob("*")):
        name = path.relative_to(repo).as_posix()
        if path.is_file() and not name.startswith(("results/runs/", *CROSS_RUN_FILES)):
            sums[name] = hashlib.sha256(path.read_bytes()).hexdigest()
    return sums


def test_an_ablation_run_leaves_the_paper_run_bitwise_unchanged(run_copy: Path) -> None:
    """Running an ablation beside the finished (quick) paper run writes only under
    results/runs/<run>/ and the ablations table: every paper artifact keeps its bytes, no
    file is added or removed there, and the paper run still has nothing to do."""
    before = paper_run_checksums(run_copy)
    assert len(before) > 100, sorted(before)[:5]
    snakemake(run_copy, "-j2", "--configfile", QUICK, CHEAPEST_ABLATION, check=True)
    after = paper_run_checksums(run_copy)
    changed = sorted(name for name in before.keys() & after.keys() if before[name] != after[name])
    assert not changed, f"the ablation rewrote paper artifacts: {changed}"
    assert before.keys() == after.keys(), sorted(before.keys() ^ after.keys())
    run = yaml.safe_load((run_copy / CHEAPEST_ABLATION).read_text())["run"]
    own = artifact_paths("ns", "smpc", run_copy / "results" / "runs" / run)["outputs"]
    assert all(path.is_file() for path in own.values()), own
    assert run in (run_copy / "results/tables/ablations.md").read_text()
    assert dry_run(run_copy, "--configfile", QUICK) == []


def test_every_artifact_records_its_provenance(quick_run: tuple[Path, float]) -> None:
    """Each HDF5 artifact, model file, figure and Markdown/LaTeX table records the hash of
    the params its rule was given, the git state and the versions; provenance.csv lists
    every one of them."""
    repo, _ = quick_run
    config = quick_config()
    expected: dict[Path, str] = {}
    for case in CASES:
        for stage in case_runs()[case]:
            digest = config_sha256(stage_params(config, case, stage))
            for path in artifact_paths(case, stage, repo / "results")["outputs"].values():
                expected[path] = digest
    for name in expected_figures():
        needs = [(case, stage) for case, stage in FIGURES[name] if case in CASES]
        digest = config_sha256(stage_params(config, None, "figures", figure=name,
                                            figure_needs=needs))
        for suffix in (".pdf", ".png"):
            expected[repo / "results" / "figures" / f"{name}{suffix}"] = digest
    tables = config_sha256(stage_params(config, None, "tables"))
    for file in TABLE_FILES.values():
        expected[repo / "results" / "tables" / file] = tables
    recorded = {path: digest for path, digest in expected.items()
                if path.suffix in RECORDED_SUFFIXES}
    assert {p.suffix for p in recorded} >= {".h5", ".pt", ".pdf", ".png", ".md", ".tex"}
    commits = set()
    for path, digest in recorded.items():
        record = read_provenance(path)
        assert record["config_sha256"] == digest, path
        assert {"torch", "numpy", "scipy", "cvxpy", "snakemake"} <= record["versions"].keys()
        commits.add((record["git_commit"], record["git_dirty"]))
    assert len(commits) == 1, commits  # one source tree made the whole run
    rows = (repo / "results" / "tables" / "provenance.csv").read_text().splitlines()[1:]
    listed = {line.split(",")[0] for line in rows}
    assert listed == {str(path.relative_to(repo)) for path in recorded}
    assert not [line for line in rows if "none recorded" in line]


def test_report_html_is_built(run_copy: Path) -> None:
    result = snakemake(run_copy, "--configfile", QUICK, "--report", "results/report.html",
                       timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    report = run_copy / "results" / "report.html"
    assert report.is_file() and report.stat().st_size > 10_000
    text = report.read_text(errors="replace")
    assert "<html" in text.lower()
    assert "fig_pce_decay" in text or "fig_Burgers_analysis" in text
    assert "Provenance" in text and "provenance.csv" in text  # the provenance table


def test_readme_library_example_runs(quick_run: tuple[Path, float], monkeypatch) -> None:
    """The first example of README.md's "Library API" runs, on this run's model."""
    repo, _ = quick_run
    section = (REPO / "README.md").read_text().split("## Library API", 1)[1]
    code = section.split("```python", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(repo)  # the example loads results/burgers/pinn/model.pt
    namespace: dict = {}
    exec(compile(code, "README.md (Library API)", "exec"), namespace)
    assert namespace["mean"].shape == namespace["u"].shape[1:]
    assert namespace["u_pinn"].shape == namespace["u"].shape
    assert np.all(np.isfinite(namespace["u_pinn"]))
