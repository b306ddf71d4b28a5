"""What the suite's shared quick run (``workflow_helpers.shared_quick_run``: ``snakemake -j2
--configfile config/quick.yaml``, the end-to-end run) trained: each case of the quick config
in seconds of CPU time (Snakemake's benchmark of the ``train_pinn`` job) and to the bounds
of :func:`test_pinn_quick_config.check_trained`."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from pinnpce.config import artifact_paths
from pinnpce.io import read_json

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "workflow"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_pinn_quick_config import CPU_SECONDS_LIMIT, check_trained  # noqa: E402
from workflow_helpers import CASES, shared_quick_run  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.quick_run]


@pytest.fixture(scope="module")
def quick_results() -> Path:
    repo, _, result = shared_quick_run()
    if result.returncode != 0:
        pytest.fail("the shared quick run failed (see tests/workflow/test_end_to_end.py):\n"
                    + result.stderr[-2000:], pytrace=False)
    return repo / "results"


@pytest.mark.parametrize("case", CASES)
def test_the_quick_run_trained_each_case_in_seconds(case: str, quick_results: Path) -> None:
    paths = artifact_paths(case, "train", quick_results)
    outputs = paths["outputs"]
    header, values = paths["benchmark"].read_text().splitlines()[:2]
    row = dict(zip(header.split("\t"), values.split("\t"), strict=True))
    # Snakemake's sampled cpu_time of the train_pinn job (a lower bound of its CPU time)
    assert float(row["cpu_time"]) < CPU_SECONDS_LIMIT, row
    assert not (outputs["model"].parent / "checkpoint.pt").exists()
    check_trained(case, read_json(outputs["metrics"]), outputs["log_h5"], outputs["model"])
