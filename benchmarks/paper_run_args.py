"""Command-line arguments shared by the benchmarks that rerun one stage of a finished
paper-config run (``measured_loop_run.py``, ``actuator_sweep_speed.py``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pinnpce.pdes import CASES


def stage_rerun_parser(description: str, out_help: str) -> argparse.ArgumentParser:
    """A parser with ``--case``, ``--config`` (default config/config.yaml), ``--results``
    (the finished run's results folder, default results) and ``--out`` (required, the folder
    the rerun writes; ``out_help`` says what goes there)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--case", required=True, choices=list(CASES))
    parser.add_argument("--config", default="config/config.yaml")
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--out", type=Path, required=True, help=out_help)
    return parser


def smpc_inputs(results: Path, case: str) -> dict[str, Path]:
    """The SMPC stages' named inputs in a results folder: ``fields`` (pce/fields.h5) and
    ``reference`` (reference/reference.h5)."""
    return {"fields": results / case / "pce" / "fields.h5",
            "reference": results / case / "reference" / "reference.h5"}
