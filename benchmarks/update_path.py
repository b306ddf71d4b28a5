"""The source files one SMPC update runs through, from the stage's settings to the QP solve.

Loads the case's sections of a config the way the ``smpc`` stage does
(``stage_params`` -> :func:`pinnpce.stages.smpc.smpc_settings`), builds PINN-PCE-shaped fields
from the exact node solutions (:func:`smpc_bench.exact_fields`), runs the default
measured-state experiment (``run_experiment``, one true plant, no constrained
loops) and records, with
:func:`sys.setprofile`, every ``src/pinnpce`` file in which a Python function is called:

* from the settings to the end of the first controller solve (setup included);
* from the end of the first solve to the end of the second: one steady-state update
  (measure, learn, estimate, predict, solve).

Each list is in the order of first call; ``smpc/`` files are marked. docs/ARCHITECTURE.md
("One update, file by file") is read from it::

    OMP_NUM_THREADS=1 python benchmarks/update_path.py [--case ns] [--config config/config.yaml]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from smpc_bench import exact_fields

import pinnpce
from pinnpce.config import load_config, merge_configs, stage_params
from pinnpce.pdes import CASES, get_case
from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.control.qp_controller import QPController
from pinnpce.smpc.experiments.experiment import run_experiment
from pinnpce.stages.smpc import smpc_settings

SRC = Path(pinnpce.__file__).resolve().parent
ROOT = SRC.parent.parent


class _SecondSolveDone(Exception):
    """Raised after the second solve: the trace is complete."""


class FileTrace:
    """The files of ``src/pinnpce`` in which functions are called, in order, per phase."""

    def __init__(self) -> None:
        self.phases: list[list[str]] = [[]]

    def __call__(self, frame: Any, event: str, arg: Any) -> None:
        if event != "call":
            return
        path = frame.f_code.co_filename
        if path.startswith(str(SRC)):
            rel = os.path.relpath(path, ROOT)
            if rel not in self.phases[-1]:
                self.phases[-1].append(rel)


def trace_update(case_name: str, config_path: Path) -> list[list[str]]:
    """[files to the end of the first solve, files of the second update] for ``case_name``."""
    config = load_config(config_path, known_cases=CASES)
    params = stage_params(config, case_name, "smpc")
    # a number for ε_P and one true plant: no reference.h5 needed, the update path is the same
    params["smpc"] = merge_configs(params["smpc"], {"chance": {"epsilon_p": 0.0}, "n_true": 1})
    datasets = exact_fields(case_name, params)
    trace = FileTrace()
    solves = [0]
    patched = {}
    for cls in (QPController, GradientController):
        original = cls.solve

        def solve(self: Any, *args: Any, _original: Any = original, **kwargs: Any) -> Any:
            out = _original(self, *args, **kwargs)
            solves[0] += 1
            if solves[0] == 2:
                raise _SecondSolveDone
            trace.phases.append([])
            return out

        patched[cls] = original
        cls.solve = solve
    sys.setprofile(trace)
    try:
        settings = smpc_settings(case_name, params)
        run_experiment(get_case(case_name, **params["pde"]), datasets, settings, seed=0,
                       epsilon_p=0.0, model_error_std=0.0, constrained=False,
                       compare_no_learning=False, feedback="measured")
    except _SecondSolveDone:
        pass
    finally:
        sys.setprofile(None)
        for cls, original in patched.items():
            cls.solve = original
    return trace.phases[:2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="ns", choices=sorted(CASES))
    parser.add_argument("--config", type=Path, default=ROOT / "config" / "config.yaml")
    args = parser.parse_args()
    first, update = trace_update(args.case, args.config)
    for title, files in ((f"{args.case}: settings to the end of the first solve", first),
                         (f"{args.case}: one update, solve to solve", update)):
        smpc = [f for f in files if "/smpc/" in f]
        print(f"{title}: {len(files)} files, {len(smpc)} of them in smpc/")
        for f in files:
            print(("  * " if "/smpc/" in f else "    ") + f)


if __name__ == "__main__":
    main()
