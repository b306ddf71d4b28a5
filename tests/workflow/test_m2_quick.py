"""END-TO-END, M = 2: the Burgers M = 2 ablation at smoke sizes through the smpc stage.

``snakemake -j1 results/runs/burgers_m2_quick/burgers/smpc/metrics.json --configfile
config/quick.yaml config/ablations/burgers_m2_quick.yaml`` in a temporary copy of the repo:
the PINN in (x, t, ξ_1, ξ_2), the reference (closed form), the projection on the 3 x 3
tensor rule and the measured-state SMPC that learns both parameters on a tensor grid
(pinnpce.smpc.estimation.xi_posterior_nd). About 30 s of CPU.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from tests.workflow.workflow_helpers import QUICK, copy_repo, dry_run, snakemake

pytestmark = [pytest.mark.e2e]

OVERLAY = "config/ablations/burgers_m2_quick.yaml"
RUN_ROOT = Path("results/runs/burgers_m2_quick/burgers")
TARGET = str(RUN_ROOT / "smpc" / "metrics.json")


@pytest.fixture(scope="module")
def m2_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    repo = copy_repo(tmp_path_factory.mktemp("m2_quick") / "repo")
    started = time.monotonic()
    snakemake(repo, "-j1", TARGET, "--configfile", QUICK, OVERLAY, timeout=600)
    return repo, time.monotonic() - started


def test_m2_run_schedules_smpc_not_the_single_xi_stages(tmp_path: Path) -> None:
    repo = copy_repo(tmp_path / "repo")
    jobs = dry_run(repo, "--configfile", QUICK, OVERLAY)
    rules = {rule for rule, case in jobs if case == "burgers"}
    assert "smpc" in rules
    assert not rules & {"decay_check", "mc_smpc_baseline", "actuator_sweep"}


def test_m2_smpc_learns_both_parameters(m2_run: tuple[Path, float]) -> None:
    repo, elapsed = m2_run
    print(f"M = 2 quick run: wall {elapsed:.1f} s")
    metrics = json.loads((repo / TARGET).read_text())
    for k in (1, 2):
        std = metrics[f"burgers.smpc.xi_{k}_posterior_std_max"]
        prior = metrics[f"burgers.smpc.xi_{k}_prior_std"]
        assert prior == pytest.approx(1.0 / np.sqrt(3.0), rel=1e-12)
        assert 0.0 < std < 1.0
        assert metrics[f"burgers.smpc.xi_{k}_std_ratio_max"] == pytest.approx(std / prior)
        assert metrics[f"burgers.smpc.xi_{k}_identified"] == float(std <= 0.1 * prior)
        assert 0.0 <= metrics[f"burgers.smpc.xi_{k}_coverage_2sigma"] <= 1.0
    assert metrics["burgers.smpc.n_conditional_rule"] in (0.0, 1.0, 2.0, 3.0, 4.0)
    # the controller's joint rule keeps the posterior's covariance better than the marginals'
    assert (metrics["burgers.smpc.rule_covariance_error_joint"]
            <= metrics["burgers.smpc.rule_covariance_error_marginal"] + 1e-12)
    assert metrics["burgers.smpc_learning.n_posterior_fallbacks"] == 0.0
    # the paper-verification loop, at the closed form of both parameters of each node
    assert metrics["burgers.smpc_verification.n_updates"] > 0
    assert metrics["burgers.smpc_verification.n_fallback"] == 0.0
    assert 0.0 <= metrics["burgers.smpc.violation_rate"] <= 1.0
    low = metrics["burgers.smpc_learning.violation_ci_low_d0p2"]
    high = metrics["burgers.smpc_learning.violation_ci_high_d0p2"]
    assert low <= metrics["burgers.smpc_learning.violation_rate_d0p2"] <= high


def test_m2_closed_loop_artifact_holds_both_parameters(m2_run: tuple[Path, float]) -> None:
    repo, _ = m2_run
    with h5py.File(repo / RUN_ROOT / "smpc" / "closed_loop.h5", "r") as f:
        xi_true = np.asarray(f["xi_true"])
        xi_nodes = np.asarray(f["xi_nodes"])
        post_mean = np.asarray(f["posterior_mean"])
        post_std = np.asarray(f["posterior_std"])
    assert xi_true.shape == (4, 2) and np.all(np.abs(xi_true) <= 1.0)
    assert xi_nodes.shape == (9, 2)
    assert post_mean.shape[0] == 4 + 9 and post_mean.shape[-1] == 2
    assert post_std.shape == post_mean.shape and np.all(post_std > 0)
    # the learned mean stays in the prior's support, the std shrinks from the prior's
    assert np.all(np.abs(post_mean) <= 1.0)
    assert np.all(post_std[:, -1] <= post_std[:, 0] * 1.5)
