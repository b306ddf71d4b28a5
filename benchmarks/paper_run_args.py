"""Command-line arguments shared by the benchmarks that rerun one stage of a finished
paper-config run (``measured_loop_run.py``, ``actuator_sweep_speed.py``); their input paths come
from the stage registry (``pinnpce.config.artifact_paths``)."""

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

