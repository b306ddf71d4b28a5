"""Interrupted training: a `train_pinn` job killed mid-run through
Snakemake (SIGTERM to the whole run, as Ctrl-C or a batch scheduler sends it, and
SIGKILL, as the OOM killer or a power cut) leaves no output under its final name;
rerunning `snakemake` (after `snakemake --unlock` for SIGKILL, which leaves Snakemake's
lock behind) resumes from the last checkpoint and reaches the same result as an
uninterrupted run.

Tolerance: the resumed run restores model, optimiser, scheduler, batch RNG and log,
so on CPU it repeats the same float32 operations; we still compare with rtol 1e-5
rather than bitwise, since a thread-count change between runs may reorder sums.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from workflow_helpers import copy_repo, job_env

from pinnpce.io import read_artifact

pytestmark = pytest.mark.slow

TARGET = "results/burgers/pinn/model.pt"
#: Long enough that the kill lands mid-run (it comes within 20 ms of the first checkpoint,
#: at step 50 of 300) and that the resumed run goes through every phase after it (the rest of
#: the first-order steps with their checkpoints, validation and the L-BFGS polish), short
#: enough that the four trainings of this file stay under a minute on 2 cores. The polish
#: runs on 1024 interior points (quick.yaml: 8192; its 43 iterations there took 7.5 s of
#: each training's 11.5 s): what is checked is that it resumes to the same result, at any size.
OVERRIDE = {
    "cases": ["burgers"],
    "burgers": {"pinn": {"steps": 300, "checkpoint_every": 50, "log_every": 50,
                         "val_every": 150, "lbfgs_steps": 100, "lbfgs_batch": 1024}},
}


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    repo = copy_repo(tmp_path_factory.mktemp("interrupt") / "repo")
    (repo / "config" / "interrupt.yaml").write_text(yaml.safe_dump(OVERRIDE))
    return repo


def command() -> list[str]:
    return [sys.executable, "-m", "snakemake", TARGET, "-j1", "--configfile",
            "config/quick.yaml", "config/interrupt.yaml"]


def clean(repo: Path) -> None:
    for name in ("results", ".snakemake"):
        shutil.rmtree(repo / name, ignore_errors=True)


def train_result(repo: Path) -> dict:
    metrics = json.loads((repo / "results/burgers/pinn/metrics.json").read_text())
    log = read_artifact(repo / "results/burgers/pinn/train_log.h5", "train_log")
    return {"metrics": metrics, "loss": log.datasets["loss"], "attrs": log.attrs}


@pytest.fixture(scope="module")
def uninterrupted(repo: Path) -> dict:
    clean(repo)
    subprocess.run(command(), cwd=repo, env=job_env(repo), check=True, capture_output=True,
                   timeout=300)
    result = train_result(repo)
    clean(repo)
    return result


def kill_after_checkpoint(repo: Path, sig: signal.Signals) -> None:
    """Start the run, wait for the first checkpoint, then send ``sig`` to every process."""
    checkpoint = repo / "results/burgers/pinn/checkpoint.pt"
    process = subprocess.Popen(command(), cwd=repo, env=job_env(repo), start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while not checkpoint.exists():
            if process.poll() is not None:
                pytest.fail(f"training ended (status {process.returncode}) before a checkpoint")
            if time.monotonic() > deadline:
                pytest.fail("no checkpoint within 240 s")
            time.sleep(0.02)
        assert not (repo / TARGET).exists(), "model written before training ended"
        os.killpg(process.pid, sig)
        process.wait(timeout=300)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    time.sleep(0.5)  # then make sure no job of that run is left
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_killed_training_resumes_to_the_same_result(repo: Path, uninterrupted: dict,
                                                    sig: signal.Signals) -> None:
    clean(repo)
    kill_after_checkpoint(repo, sig)
    pinn = repo / "results/burgers/pinn"
    assert not (repo / TARGET).exists(), "a killed job left its model under the final name"
    assert not (pinn / "metrics.json").exists() and not (pinn / "train_log.h5").exists()
    assert not [p for p in pinn.iterdir() if p.name.startswith("model.pt")], \
        "a partial model file is left where a later rule would read it"
    assert (pinn / "checkpoint.pt").is_file(), "the checkpoint must survive the kill"

    rerun = subprocess.run(command(), cwd=repo, env=job_env(repo), capture_output=True, text=True,
                           timeout=300)
    if sig == signal.SIGKILL or (rerun.returncode != 0 and "--unlock" in rerun.stderr):
        # Snakemake could not release its lock (always after SIGKILL; after SIGTERM only
        # when it was killed before it finished cleaning up): it refuses to run and says
        # what to do.
        assert rerun.returncode != 0 and "--unlock" in rerun.stderr, rerun.stderr[-2000:]
        subprocess.run([*command(), "--unlock"], cwd=repo, env=job_env(repo), check=True,
                       capture_output=True, timeout=120)
        rerun = subprocess.run(command(), cwd=repo, env=job_env(repo), capture_output=True,
                               text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    resumed = train_result(repo)
    assert int(resumed["attrs"]["resumed_from_step"]) >= 50, resumed["attrs"]
    assert not (pinn / "checkpoint.pt").exists(), "checkpoint removed once the model is written"
    key = "burgers.pinn.train_val_rel_l2"
    assert resumed["metrics"][key] == pytest.approx(uninterrupted["metrics"][key], rel=1e-5)
    for name in ("burgers.pinn.final_loss", "burgers.pinn.final_loss_pde"):
        assert resumed["metrics"][name] == pytest.approx(uninterrupted["metrics"][name],
                                                         rel=1e-5), name
    assert resumed["loss"].shape == uninterrupted["loss"].shape
    assert resumed["loss"] == pytest.approx(uninterrupted["loss"], rel=1e-5)
