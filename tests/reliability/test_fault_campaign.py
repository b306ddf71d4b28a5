"""The short fault campaign (``benchmarks/fault_campaign.py`` on two jobs): the quick
workflow's ``reference`` jobs of two cases, one SIGKILLed mid-run (Snakemake sees it fail)
and then the whole Snakemake process group (a power loss, then ``snakemake --unlock``), each
followed by a rerun; the end must equal a clean run's (the same files, every HDF5 dataset
and attribute bitwise, every non-wall-clock metric, nothing left for Snakemake to do).

The full campaign (every rule kind of the quick run, >= 30 kills) is the benchmark itself.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from workflow_helpers import REPO, job_env

pytestmark = pytest.mark.slow

SCRIPT = REPO / "benchmarks" / "fault_campaign.py"
TARGETS = ("results/burgers/reference/reference.h5", "results/allen_cahn/reference/reference.h5")


def test_killed_jobs_and_snakemake_rerun_to_the_clean_end(tmp_path: Path) -> None:
    work = tmp_path / "campaign"
    result = subprocess.run(
        [sys.executable, str(SCRIPT), "--kills", "2", "--seed", "3", "--workdir", str(work),
         "--weights", "0", "0", "1", "--fraction", "0.1", "0.6", "--targets", *TARGETS],
        cwd=REPO, env=job_env(REPO), capture_output=True, text=True, timeout=900)
    assert (work / "campaign.json").is_file(), result.stdout[-4000:] + result.stderr[-4000:]
    report = json.loads((work / "campaign.json").read_text())
    summary = result.stdout[-4000:]
    assert report["kills_done"] == 2, summary
    assert report["kills_per_mode"] == {"job": 1, "group": 1}, summary
    assert report["kills_per_rule"].get("reference", 0) >= 2, summary
    assert report["unexpected_errors"] == [], summary
    assert report["differences"] == [], summary
    # two reference.h5, their two metrics.json by compare_files's artifacts and the metrics
    assert report["files_compared"] >= 4, summary
    assert report["nothing_left_to_do"], summary
    assert not list((work / "faulted" / "results").rglob(".*.tmp.*")), "stray temporaries"
    assert report["ok"] and result.returncode == 0, summary
