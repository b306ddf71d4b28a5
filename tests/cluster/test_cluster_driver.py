"""The pieces of `make test-cluster` that need no cluster (the run itself is
tests/cluster/run_slurm_cluster.py, outside pytest): the one-node slurm.conf, the
preflight messages, and the comparisons that decide pass or fail."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import run_slurm_cluster as driver

from pinnpce import io


def test_slurm_conf_is_one_node_of_this_machine(tmp_path: Path) -> None:
    files = driver.ClusterFiles(tmp_path)
    text = driver.render_slurm_conf(files, "nodeA", cpus=3, memory_mb=7000, ports=(7001, 7002))
    lines = dict(line.split("=", 1) for line in text.splitlines() if not line.startswith(
        ("NodeName", "PartitionName")))
    assert lines["ProctrackType"] == "proctrack/linuxproc"
    assert lines["TaskPlugin"] == "task/none"
    assert lines["SelectType"] == "select/cons_tres"
    assert lines["AccountingStorageType"] == "accounting_storage/none"
    assert int(lines["MinJobAge"]) >= 120  # the plugin's squeue status needs >= 3 intervals
    assert (lines["SlurmctldPort"], lines["SlurmdPort"]) == ("7001", "7002")
    for key in ("StateSaveLocation", "SlurmdSpoolDir", "SlurmctldPidFile", "SlurmdPidFile",
                "SlurmctldLogFile", "SlurmdLogFile"):
        assert Path(lines[key]).is_relative_to(tmp_path), key  # nothing outside its folder
    assert lines["AuthInfo"] == f"socket={files.socket}"
    node = next(line for line in text.splitlines() if line.startswith("NodeName"))
    assert "NodeName=nodeA" in node and "CPUs=3" in node and "RealMemory=7000" in node
    assert "Default=YES" in next(line for line in text.splitlines()
                                 if line.startswith("PartitionName"))


def test_preflight_says_what_is_missing_in_one_line() -> None:
    def nothing(name: str) -> None:
        return None

    def everything(name: str) -> str:
        return f"/usr/bin/{name}"

    with pytest.raises(driver.ClusterTestError, match="needs root") as error:
        driver.preflight(which=everything, euid=1000)
    assert "\n" not in str(error.value)
    with pytest.raises(driver.ClusterTestError, match="needs apt-get"):
        driver.preflight(which=nothing, euid=0)
    assert driver.preflight(which=everything, euid=0) is False  # installed: no apt-get
    assert driver.preflight(which=lambda n: None if n == "slurmd" else f"/bin/{n}", euid=0)


def test_driver_without_root_exits_at_once_with_one_line(tmp_path: Path) -> None:
    """As a user without root: one line, exit status 1, nothing started (no hang)."""
    if shutil.which("setpriv") is None or os.geteuid() != 0:
        pytest.skip("needs root and setpriv to run the driver as another user")
    result = subprocess.run(
        ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable,
         str(Path(driver.__file__)), "--timeout", "60"],
        capture_output=True, text=True, timeout=60, check=False, cwd=tmp_path)
    assert result.returncode == 1
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 1 and "needs root" in lines[0], result.stdout + result.stderr


def test_timing_names_follow_the_determinism_test() -> None:
    for name in ("ns.pinn.train_seconds", "solve_ms_median", "kdv.smpc.speedup_online",
                 "val_wall_seconds", "solve_time", "burgers.smpc.break_even_loops_c"):
        assert driver.is_timing(name), name
    for name in ("coefficients", "ns.pce.mean_rel_l2_max", "burgers.smpc.violation_rate"):
        assert not driver.is_timing(name), name


def test_metric_comparison_ignores_only_timings() -> None:
    one = {"a.pce.err": 0.5, "a.pinn.train_seconds": 3.0, "a.x.nan": float("nan")}
    assert driver.compare_metrics(one, {**one, "a.pinn.train_seconds": 4.0}) == []
    problems = driver.compare_metrics(one, {**one, "a.pce.err": 0.5000000001})
    assert len(problems) == 1 and "a.pce.err" in problems[0]
    assert driver.compare_metrics(one, {"a.pce.err": 0.5})  # a missing key


def test_a_wall_clock_metric_present_in_one_run_only_is_no_difference() -> None:
    """break_even_loops_<v> is written only where the variant's loop was measured slower
    (the CI failure of stop 17: SLURM had burgers.smpc.break_even_loops_c, local not)."""
    one = {"a.pce.err": 0.5, "a.smpc.break_even_loops_a": 3.1}
    two = {**one, "a.smpc.break_even_loops_a": 5.5, "a.smpc.break_even_loops_c": 0.2}
    assert driver.compare_metrics(one, two) == []
    assert driver.compare_metrics(one, {**two, "a.smpc.violation_rate": 0.0})


def test_array_comparison_is_bitwise(tmp_path: Path) -> None:
    base = {"coefficients": np.linspace(0, 1, 7), "solve_ms": np.ones(2)}
    assert driver.compare_arrays("f.h5", base, {**base, "solve_ms": np.zeros(2)}) == []
    flipped = base["coefficients"].copy()
    flipped.view(np.uint64)[3] ^= 1  # one bit of one value
    assert driver.compare_arrays("f.h5", base, {**base, "coefficients": flipped})
    assert driver.compare_arrays("f.h5", base, {**base, "coefficients":
                                                base["coefficients"].astype(np.float32)})


def test_runs_with_one_differing_artifact_fail(tmp_path: Path) -> None:
    def run(root: Path, value: float) -> Path:
        io.write_artifact(root / "results" / "c" / "pce" / "fields.h5", "pce_fields",
                          {"mean": np.full(3, value), "solve_seconds": np.array([value])},
                          attrs={"order": 3}, provenance={"config": {"order": 3}})
        io.write_json(root / "results" / "tables" / "metrics.json", {"c.pce.err": value})
        return root

    local, same, other = run(tmp_path / "l", 1.0), run(tmp_path / "s", 1.0), \
        run(tmp_path / "o", 2.0)
    problems, compared = driver.compare_runs(local, same)
    assert problems == [] and compared == 2
    problems, _ = driver.compare_runs(local, other)
    assert any("fields.h5:mean differs" in p for p in problems)
    assert any("c.pce.err" in p for p in problems)
    assert not any("solve_seconds" in p for p in problems)
    head = ("0" * 40, False)
    problems, _ = driver.compare_runs(local, same, head)
    assert any("the repository is at" in p for p in problems)  # not made from that commit


def test_job_check_refuses_gpus_and_failures() -> None:
    done = {"id": "1", "name": "x", "state": "COMPLETED", "gres": "N/A", "cpus": "1",
            "memory": "4000M"}
    assert driver.check_jobs([done], expected=1) == []
    assert driver.check_jobs([done], expected=2)
    assert driver.check_jobs([{**done, "state": "FAILED"}], expected=1)
    assert driver.check_jobs([{**done, "gres": "gres/gpu:1"}], expected=1)


def test_attribute_comparison_leaves_out_only_timings_and_run_history() -> None:
    """A resumed training says where it resumed (``resumed_from_step``): no difference; any
    other attribute that differs is one."""
    clean = {"resumed_from_step": 0, "val_rel_l2": 0.01, "cpu_seconds": 3.0}
    resumed = {"resumed_from_step": 250, "val_rel_l2": 0.01, "cpu_seconds": 5.0}
    assert driver.compare_attrs("train_log.h5", clean, resumed) == []
    moved = {**resumed, "val_rel_l2": 0.02}
    problems = driver.compare_attrs("train_log.h5", clean, moved)
    assert len(problems) == 1 and "val_rel_l2" in problems[0]
