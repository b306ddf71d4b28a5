"""A full disk and an unreadable intermediate, on one stage (a figure job, through the stage
CLI that every rule calls): each gives one line naming the file, leaves nothing half-written,
and a rerun once the fault is gone writes the outputs.

The full disk is a small tmpfs mounted over the job's output folder (root only: skipped
without it), then remounted larger; the unreadable input is the job's HDF5 training log,
truncated to half its bytes or replaced by a directory (root reads a ``chmod 000`` file),
then put back. Inputs come from the session's shared quick run.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from small_disk import remount, small_tmpfs
from workflow_helpers import quick_config, shared_quick_run

from pinnpce import cli
from pinnpce.config import artifact_paths, stage_params
from pinnpce.io import read_provenance

pytestmark = [pytest.mark.slow, pytest.mark.quick_run]

FIGURE = "fig_time_to_accuracy_allen_cahn"
NEEDS = [("allen_cahn", "train")]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The figure's inputs, copied from the shared quick run into a folder of this file."""
    repo, _, result = shared_quick_run()
    assert result.returncode == 0, f"quick run failed:\n{result.stderr[-3000:]}"
    paths = artifact_paths(None, "figures", repo / "results", figure=FIGURE,
                           figure_inputs=NEEDS)["inputs"]
    folder = tmp_path_factory.mktemp("figure_inputs")
    copies = {}
    for name, path in paths.items():
        copies[name] = folder / name / path.name
        copies[name].parent.mkdir()
        shutil.copy2(path, copies[name])
    return copies


def run_figure(inputs: dict[str, Path], out: Path) -> int:
    params = stage_params(quick_config(), None, "figures", figure=FIGURE, figure_needs=NEEDS)
    argv = ["run", "figures", "--params", json.dumps(params)]
    argv += [f"--input={name}={path}" for name, path in inputs.items()]
    argv += [f"--output={kind}={out / f'{FIGURE}.{kind}'}" for kind in ("pdf", "png")]
    return cli.main(argv)


def files_under(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if not p.is_dir())


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    return lines[0]


def test_full_disk_is_one_line_naming_the_file_and_a_rerun_recovers(
        inputs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "figures"
    out.mkdir()
    with small_tmpfs(out, "16k"):
        assert run_figure(inputs, out) == 1
        line = one_line(capsys.readouterr().err)
        assert "DiskFullError" in line and "No space left on device" in line, line
        assert str(out / FIGURE) in line and "was not written" in line, line
        assert files_under(out) == [], "a half-written file or temporary was left"
        # the fault gone: the same mount with room
        remount(out, "16m")
        assert run_figure(inputs, out) == 0, capsys.readouterr().err
        assert files_under(out) == [f"{FIGURE}.pdf", f"{FIGURE}.png"]
        for kind in ("pdf", "png"):
            assert read_provenance(out / f"{FIGURE}.{kind}")["config_sha256"]


@pytest.mark.parametrize("fault", ["truncated", "directory"])
def test_unreadable_input_is_one_line_naming_it_and_a_rerun_recovers(
        inputs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str],
        fault: str) -> None:
    source = inputs["allen_cahn_train_log_h5"]
    broken = dict(inputs)
    broken["allen_cahn_train_log_h5"] = tmp_path / "inputs" / source.name
    broken["allen_cahn_train_log_h5"].parent.mkdir()
    if fault == "truncated":
        data = source.read_bytes()
        broken["allen_cahn_train_log_h5"].write_bytes(data[:len(data) // 2])
    else:
        broken["allen_cahn_train_log_h5"].mkdir()
    out = tmp_path / "figures"
    assert run_figure(broken, out) == 1
    line = one_line(capsys.readouterr().err)
    assert str(broken["allen_cahn_train_log_h5"]) in line and "run " in line, line
    assert not out.exists() or files_under(out) == [], "an output was written from a bad input"
    # the fault gone: the file put back
    target = broken["allen_cahn_train_log_h5"]
    if target.is_dir():
        os.rmdir(target)
    shutil.copy2(source, target)
    assert run_figure(broken, out) == 0, capsys.readouterr().err
    assert files_under(out) == [f"{FIGURE}.pdf", f"{FIGURE}.png"]
