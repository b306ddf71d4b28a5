"""The train stage on config/quick.yaml: each case trains in seconds and learns something.

Burgers is trained here, in-process (``pinnpce.stages.train.run`` with one thread); every
case of the quick config is checked by the same :func:`check_trained` on what the suite's
shared quick run trained through ``snakemake`` (``test_pinn_quick_run.py``), so the suite
trains each quick model once.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from pinnpce.config import load_config, stage_params
from pinnpce.io import read_artifact, read_json
from pinnpce.pdes import CASES
from pinnpce.pinn.surrogate import load_surrogate
from pinnpce.stages import train as train_stage

ROOT = Path(__file__).resolve().parents[2]

LOG_FIELDS = ("step", "loss", "loss_pde", "loss_ic", "loss_bc", "lr", "wall_seconds",
              "val_step", "val_rel_l2", "val_wall_seconds")
#: CPU seconds one quick training may take. quick.yaml is read merged over config.yaml, as
#: Snakemake does (so the paper's L-BFGS polish and loss weights apply): measured 7 s
#: (Burgers), 33 s (KdV), 28 s (NS) of process time on a 2-core machine.
CPU_SECONDS_LIMIT = 90.0
#: Largest final validation error (relative L2 on the validation grid) a quick model may
#: have, unless its case declares ``smoke_val_rel_l2_limit`` (a class attribute of the case
#: dataclass: Allen-Cahn's 1.0, see pinnpce/pdes/allen_cahn.py). The three paper cases take
#: this generic limit (measured 0.25 Burgers, 0.011 KdV, 0.007 NS).
DEFAULT_VAL_REL_L2_LIMIT = 0.3


def val_rel_l2_limit(case: str) -> float:
    """The quick-model validation limit of ``case``: its own, else the generic default."""
    return float(getattr(CASES[case], "smoke_val_rel_l2_limit", DEFAULT_VAL_REL_L2_LIMIT))


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_case_has_a_quick_validation_limit_below_the_zero_prediction(case: str) -> None:
    """A limit at or above 1 (the error of predicting zero) would let any model pass."""
    assert 0.0 < val_rel_l2_limit(case) <= 1.0


def test_the_limits_of_the_four_cases_are_the_measured_ones() -> None:
    assert {case: val_rel_l2_limit(case) for case in ("burgers", "kdv", "ns", "allen_cahn")} \
        == {"burgers": 0.3, "kdv": 0.3, "ns": 0.3, "allen_cahn": 1.0}


def check_trained(case: str, metrics: dict, log_h5: Path, model: Path) -> None:
    """What a quick training must have reached: metrics of the case, a logged loss at least
    halved from the first logged step, a validation error in (0, val_rel_l2_limit(case)) with
    >= 2 finite validation points, and a model file that loads as that case's surrogate.

    Measured loss reduction from the first logged step: 2.4x (Burgers, hard IC, so no IC
    misfit in the first loss), 74x (KdV), 140x (NS); final validation errors 0.25, 0.011,
    0.007 (quick.yaml's L-BFGS caps)."""
    assert metrics[f"{case}.pinn.train_seconds"] > 0
    log = read_artifact(log_h5, "train_log", required=LOG_FIELDS).datasets
    assert log["loss"][-1] < log["loss"][0] / 2.0, log["loss"]
    val = metrics[f"{case}.pinn.train_val_rel_l2"]
    assert 0.0 < val < val_rel_l2_limit(case), val
    assert len(log["val_rel_l2"]) >= 2 and np.all(np.isfinite(log["val_rel_l2"]))
    assert load_surrogate(model).case.name == case


def test_quick_config_trains_burgers_in_process_in_seconds(tmp_path: Path) -> None:
    case = "burgers"
    config = load_config([ROOT / "config" / "config.yaml", ROOT / "config" / "quick.yaml"])
    params = stage_params(config, case, "train") | {"device": "cpu"}
    outputs = {"model": tmp_path / "model.pt", "log_h5": tmp_path / "train_log.h5",
               "metrics": tmp_path / "metrics.json"}
    cpu_before = time.process_time()
    metrics = train_stage.run(case, params, {}, outputs, threads=1)
    cpu_seconds = time.process_time() - cpu_before
    assert read_json(outputs["metrics"]) == metrics
    # CPU time, not wall time, so a busy shared machine does not fail it.
    assert cpu_seconds < CPU_SECONDS_LIMIT
    assert not (tmp_path / "checkpoint.pt").exists()
    check_trained(case, metrics, outputs["log_h5"], outputs["model"])
