"""Determinism: two runs with the same seed give bitwise identical PCE
coefficients and metrics on CPU; a different seed changes them.

Run 1 is the session's full quick run (shared with test_end_to_end.py); run 2 redoes
Burgers' whole per-case chain (train, reference, project, decay, validate, smpc,
baseline) in a fresh copy, and run 3, at seed 1, its train and project stages in another
copy; runs 2 and 3 go side by side (two Snakemake processes, -j2 each: run 3 fills the
cores run 2's chain leaves idle). Compared bitwise: every dataset of fields.h5 and
reference.h5 and every metric, except wall-clock measurements (keys naming seconds,
milliseconds, speedups or times), which no two runs share. Both runs use one thread
per job (OMP_NUM_THREADS=1, torch.set_num_threads(threads)), so floating-point sums
are reduced in the same order.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from workflow_helpers import (
    QUICK,
    copy_repo,
    shared_quick_run,
    snakemake_background,
    wait_for_snakemake,
)

from pinnpce.config import CASE_STAGES, artifact_paths
from pinnpce.io import read_artifact
from pinnpce.reporting.metric_kinds import deterministic_keys

pytestmark = [pytest.mark.slow, pytest.mark.quick_run]

CASE = "burgers"


def metrics_of(repo: Path) -> dict[str, float]:
    merged: dict[str, float] = {}
    for stage in CASE_STAGES:
        path = artifact_paths(CASE, stage, repo / "results")["outputs"]["metrics"]
        merged |= json.loads(path.read_text())
    return merged


def fields_of(repo: Path, stage: str, kind: str) -> dict[str, np.ndarray]:
    path = artifact_paths(CASE, stage, repo / "results")["outputs"]["fields"]
    return read_artifact(path, kind).datasets


@pytest.fixture(scope="module")
def first_run() -> Path:
    repo, _, result = shared_quick_run()
    assert result.returncode == 0, f"quick run failed:\n{result.stderr[-3000:]}"
    return repo


def chain_targets() -> list[str]:
    return [str(artifact_paths(CASE, stage, "results")["outputs"]["metrics"])
            for stage in CASE_STAGES]


@pytest.fixture(scope="module")
def second_runs(first_run: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Run 2 (same seed, the whole Burgers chain) and run 3 (seed 1, train and project),
    started together from copies of run 1 and both waited for."""
    root = tmp_path_factory.mktemp("determinism")
    same = copy_repo(root / "same", source=first_run)
    other = copy_repo(root / "seed1", source=first_run)
    override = other / "config" / "seed1.yaml"
    override.write_text(yaml.safe_dump({"seed": 1}))
    target = str(artifact_paths(CASE, "project", "results")["outputs"]["metrics"])
    logs = {"same": root / "same.log", "seed1": root / "seed1.log"}
    runs = {
        "same": snakemake_background(same, *chain_targets(), "-j2", "--configfile", QUICK,
                                     log=logs["same"]),
        "seed1": snakemake_background(other, target, "-j2", "--configfile", QUICK,
                                      str(override.relative_to(other)), log=logs["seed1"]),
    }
    try:
        for name, process in runs.items():
            wait_for_snakemake(process, logs[name], f"determinism run {name!r}")
    finally:
        for process in runs.values():
            if process.poll() is None:
                process.kill()
                process.wait()
    return {"same": same, "seed1": other}


def test_same_seed_gives_identical_coefficients_and_metrics(first_run: Path,
                                                            second_runs: dict[str, Path]
                                                            ) -> None:
    second = second_runs["same"]
    for stage, kind in (("project", "pce_fields"), ("reference", "reference_fields")):
        one, two = fields_of(first_run, stage, kind), fields_of(second, stage, kind)
        assert one.keys() == two.keys(), stage
        for name in one:
            assert np.array_equal(one[name], two[name], equal_nan=True), f"{stage}: {name}"
    one, two = metrics_of(first_run), metrics_of(second)
    assert deterministic_keys(one) == deterministic_keys(two)
    compared = sorted(deterministic_keys(one))
    assert len(compared) >= 10, compared
    differing = {key: (one[key], two[key]) for key in compared
                 if not (one[key] == two[key] or (one[key] != one[key] and two[key] != two[key]))}
    assert not differing, f"metrics differ between same-seed runs: {differing}"


def test_different_seed_changes_them(first_run: Path, second_runs: dict[str, Path]) -> None:
    other = second_runs["seed1"]
    one = fields_of(first_run, "project", "pce_fields")["coefficients"]
    two = fields_of(other, "project", "pce_fields")["coefficients"]
    assert one.shape == two.shape
    assert float(np.max(np.abs(one - two))) > 1e-6, "seed 1 gave the same PINN-PCE as seed 0"
    train = artifact_paths(CASE, "train", "results")["outputs"]["metrics"]
    loss = f"{CASE}.pinn.final_loss"
    assert json.loads((first_run / train).read_text())[loss] != \
        json.loads((other / train).read_text())[loss]
