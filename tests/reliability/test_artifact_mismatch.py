"""Artifacts that do not fit the config that reads them: a grid that
differs between fields.h5 / reference.h5 and the config, or a PCE written for another
order, are reported with the artifact's path and what to rerun, never used.

Uses the real artifacts of the session's quick run (shared with test_end_to_end.py).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
from workflow_helpers import quick_config, shared_quick_run

from pinnpce import cli
from pinnpce.config import artifact_paths, stage_params

pytestmark = [pytest.mark.slow, pytest.mark.quick_run]

CASE = "burgers"


@pytest.fixture(scope="module")
def run_dir() -> Path:
    repo, _, result = shared_quick_run()
    assert result.returncode == 0, f"quick run failed:\n{result.stderr[-3000:]}"
    return repo


def validate_with(run_dir: Path, tmp_path: Path, edit) -> tuple[int, Path]:
    config = copy.deepcopy(quick_config())
    edit(config[CASE])
    params = stage_params(config, CASE, "validate")
    paths = artifact_paths(CASE, "validate", run_dir / "results")
    out = {"validation": tmp_path / "validation.h5", "metrics": tmp_path / "metrics.json"}
    argv = ["run", "validate", "--case", CASE, "--params", json.dumps(params)]
    argv += [f"--input={name}={path}" for name, path in paths["inputs"].items()]
    argv += [f"--output={name}={path}" for name, path in out.items()]
    return cli.main(argv), out["validation"]


def test_grid_mismatch_names_the_artifact(run_dir: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    def finer_grid(section: dict) -> None:
        section["grid"] = {**section["grid"], "nx": section["grid"]["nx"] * 2}

    status, output = validate_with(run_dir, tmp_path, finer_grid)
    err = capsys.readouterr().err
    fields = artifact_paths(CASE, "project", run_dir / "results")["outputs"]["fields"]
    assert status == 1
    assert str(fields) in err and "grid" in err and "rerun" in err, err
    assert not output.exists()


def test_pce_of_another_order_is_refused(run_dir: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    def other_order(section: dict) -> None:
        section["pce"] = {"order": section["pce"]["order"] - 1}

    status, output = validate_with(run_dir, tmp_path, other_order)
    err = capsys.readouterr().err
    fields = artifact_paths(CASE, "project", run_dir / "results")["outputs"]["fields"]
    assert status == 1
    assert str(fields) in err and "rerun project" in err, err
    assert not output.exists()
