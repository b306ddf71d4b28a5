"""tests/reliability shares the Snakemake helpers of tests/workflow (workflow_helpers.py)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "workflow"))
