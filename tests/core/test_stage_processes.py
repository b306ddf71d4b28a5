"""Stages whose ``--threads`` are worker processes: the registry says which, ``pinnpce run``
keeps one BLAS thread per process for them, and their CPU summary counts the workers."""

from __future__ import annotations

import os
import sys
import types
from pathlib import Path

import pytest

from pinnpce import cli
from pinnpce.config import STAGE_SPECS, stage_spec


def test_the_plant_batch_stages_spend_their_threads_as_processes() -> None:
    assert stage_spec("smpc").resources.processes
    assert stage_spec("actuator_sweep").resources.processes
    assert stage_spec("smpc").resources.threads >= 2
    assert not stage_spec("train").resources.processes  # torch threads there


def _fake_stage(seen: dict[str, str], fork: bool) -> types.ModuleType:
    module = types.ModuleType("fake_stage")

    def run(case, params, inputs, outputs, threads=1, log=None):  # noqa: ANN001, ANN202
        seen["OMP_NUM_THREADS"] = os.environ["OMP_NUM_THREADS"]
        seen["OPENBLAS_NUM_THREADS"] = os.environ["OPENBLAS_NUM_THREADS"]
        if fork:  # a worker that burns CPU, then ends (its time is the parent's children's)
            pid = os.fork()
            if pid == 0:
                total = 0
                for i in range(3_000_000):
                    total += i * i
                os._exit(0)
            os.waitpid(pid, 0)
        for path in outputs.values():
            Path(path).write_text("{}")
        return {}

    module.run = run
    return module


@pytest.mark.parametrize("stage", sorted(STAGE_SPECS))
def test_run_sets_blas_threads_by_what_the_threads_are(stage: str, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    seen: dict[str, str] = {}
    monkeypatch.setattr(cli, "check_job_paths", lambda *args: None)
    monkeypatch.setitem(sys.modules, "pinnpce.stages",
                        types.SimpleNamespace(load_stage=lambda name: _fake_stage(seen, False)))
    for variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        monkeypatch.setenv(variable, "7")
    cli.run_stage(stage, "burgers", {}, {}, {"metrics": tmp_path / "m.json"}, 3, None)
    expected = "1" if stage_spec(stage).resources.processes else "3"
    assert seen == {"OMP_NUM_THREADS": expected, "OPENBLAS_NUM_THREADS": expected}


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_the_summary_cpu_counts_ended_worker_processes(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture) -> None:
    seen: dict[str, str] = {}
    monkeypatch.setattr(cli, "check_job_paths", lambda *args: None)
    monkeypatch.setitem(sys.modules, "pinnpce.stages",
                        types.SimpleNamespace(load_stage=lambda name: _fake_stage(seen, True)))
    before = cli._cpu_seconds()
    cli.run_stage("smpc", "burgers", {}, {}, {"metrics": tmp_path / "m.json"}, 2, None)
    # the child's loop (~0.1 s of CPU or more) is in the parent's count of ended children
    assert cli._cpu_seconds() - before > 0.05
    assert "CPU" in capsys.readouterr().err
