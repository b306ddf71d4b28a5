"""An SMPC solve that fails is logged, the closed loop goes on with the
fallback plan, and metrics.json counts it.

The failure is a real one: OSQP (an allowed `smpc.qp_solver`) cannot take the
second-order-cone rows of the tightened chance constraint of the Navier–Stokes QP,
so every update's solve raises inside cvxpy. Uses the fields.h5 of the session's
quick run (shared with test_end_to_end.py).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from workflow_helpers import quick_config, shared_quick_run

from pinnpce import cli
from pinnpce.config import artifact_paths, stage_params
from pinnpce.io import read_artifact

pytestmark = [pytest.mark.slow, pytest.mark.quick_run]

CASE = "ns"


def test_failed_qp_solves_are_logged_counted_and_the_loop_goes_on(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    repo, _, result = shared_quick_run()
    assert result.returncode == 0, f"quick run failed:\n{result.stderr[-3000:]}"
    config = copy.deepcopy(quick_config())
    config[CASE]["smpc"]["qp_solver"] = "OSQP"
    config[CASE]["smpc"]["controller"] = "qp"
    config[CASE]["smpc"]["chance"]["quantile"] = "gaussian"  # the second-order-cone form
    config[CASE]["smpc"]["feedback"] = "none"  # the loop whose per-loop fallbacks are metrics
    params = stage_params(config, CASE, "smpc")
    inputs = artifact_paths(CASE, "smpc", repo / "results")["inputs"]
    outputs = {"closed_loop": tmp_path / "closed_loop.h5", "metrics": tmp_path / "metrics.json"}
    log = tmp_path / "smpc.log"
    argv = ["run", "smpc", "--case", CASE, "--params", json.dumps(params), "--log", str(log)]
    argv += [f"--input={name}={path}" for name, path in inputs.items()]
    argv += [f"--output={name}={path}" for name, path in outputs.items()]
    status = cli.main(argv)
    err = capsys.readouterr().err
    assert status == 0, err[-3000:]
    metrics = json.loads(outputs["metrics"].read_text())
    n_updates, n_fallback = metrics[f"{CASE}.smpc.n_updates"], metrics[f"{CASE}.smpc.n_fallback"]
    assert n_updates >= 2 and n_fallback >= 1, metrics
    assert "QP solve failed (OSQP)" in err + log.read_text()
    assert outputs["closed_loop"].is_file()
    # every event is in the artifact too: per-update fallback flags of each closed loop
    datasets = read_artifact(outputs["closed_loop"], "closed_loop").datasets
    recorded = {label: int(datasets[f"update_fallback{suffix}"].sum())
                for label, suffix in [("controlled", ""), ("tightened", "_tightened"),
                                      ("untightened", "_untightened")]
                if f"update_fallback{suffix}" in datasets}
    # OSQP fails on the cone rows, which only the tightened closed loop has
    assert recorded["tightened"] >= 1, recorded
    for label, count in recorded.items():
        assert count == metrics[f"{CASE}.smpc.n_fallback_{label}"], (label, recorded, metrics)
    assert datasets["update_fallback"].shape == datasets["update_slack"].shape
    if "delta_sweep_n_fallback" in datasets:  # the configured δ's loop is reused in the sweep
        artifact = read_artifact(outputs["closed_loop"], "closed_loop")
        reused = bool(np.any(np.isclose(datasets["deltas"], artifact.attrs["delta"])))
        assert int(datasets["delta_sweep_n_fallback"].sum()) == \
            metrics[f"{CASE}.smpc.n_fallback_delta_sweep"] + reused * recorded["tightened"]
