"""The train stage on config/quick.yaml: each case trains in seconds and learns something."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from pinnpce.config import load_config, stage_params
from pinnpce.io import read_artifact, read_json
from pinnpce.pinn.surrogate import load_surrogate
from pinnpce.stages import train as train_stage

ROOT = Path(__file__).resolve().parents[2]
LOG_FIELDS = ("step", "loss", "loss_pde", "loss_ic", "loss_bc", "lr", "wall_seconds",
              "val_step", "val_rel_l2", "val_wall_seconds")


@pytest.mark.parametrize("case", ["burgers", "kdv", "ns"])
def test_quick_config_trains_each_case_in_seconds(case, tmp_path):
    config = load_config([ROOT / "config" / "config.yaml", ROOT / "config" / "quick.yaml"])
    params = stage_params(config, case, "train") | {"device": "cpu"}
    outputs = {"model": tmp_path / "model.pt", "log_h5": tmp_path / "train_log.h5",
               "metrics": tmp_path / "metrics.json"}
    cpu_before = time.process_time()
    metrics = train_stage.run(case, params, {}, outputs, threads=1)
    cpu_seconds = time.process_time() - cpu_before
    assert read_json(outputs["metrics"]) == metrics
    # CPU time, not wall time, so a busy shared machine does not fail it. quick.yaml is
    # read merged over config.yaml, as Snakemake does (so the paper's L-BFGS polish and
    # loss weights apply): measured 6 s (Burgers), 33 s (KdV, NS) at load 3.
    assert cpu_seconds < 90.0
    assert metrics[f"{case}.pinn.train_seconds"] > 0
    assert not (tmp_path / "checkpoint.pt").exists()
    log = read_artifact(outputs["log_h5"], "train_log", required=LOG_FIELDS).datasets
    # measured loss reduction from the first logged step (50): 2.4x (Burgers, hard IC, so
    # no IC misfit in the first loss), 270x (KdV), 1200x (NS); final validation errors
    # 0.25, 0.007, 0.001
    assert log["loss"][-1] < log["loss"][0] / 2.0, log["loss"]
    val = metrics[f"{case}.pinn.train_val_rel_l2"]
    assert 0.0 < val < 0.3
    assert len(log["val_rel_l2"]) >= 2 and np.all(np.isfinite(log["val_rel_l2"]))
    surrogate = load_surrogate(outputs["model"])
    assert surrogate.case.name == case
