"""``make test``'s runner: the whole pytest suite as two sessions running side by side.

The suite has two halves of about equal length on a 2-core machine:

* the *workflow* half, ``-m "slow or e2e"``: the shared quick run (``snakemake -j2`` on
  ``config/quick.yaml``, both cores) and the tests that read it or run Snakemake again
  (interrupt and resume, determinism, faults), many of them one process at a time;
* the *unit* half, ``-m "not (slow or e2e)"``, the complement: about 1,300 tests, one
  process, one core.

Run one after the other, one core idles through the unit half and through every serial
stretch of the workflow half. Here both start at once, the unit half at the lowest CPU
priority (``nice 19``): while the quick run keeps both cores busy the kernel gives the unit
half almost nothing (so the quick run's own wall-time target, under ten minutes in
``tests/workflow/test_end_to_end.py``, is measured as if it ran alone), and the unit half
fills every core the workflow half leaves idle. Nothing else changes: the same tests, the
same options (``--timeout=900``), each session with its own ``--basetemp``.

The workflow half prints as it runs; the unit half's output goes to a log file that is
printed whole when both are done. Exit status: 0 when both sessions pass, otherwise the
workflow half's status if it failed, else the unit half's (pytest's codes; 5, no test
collected, is a failure too). Extra arguments are passed to both sessions
(``python tests/run_suite.py -x``). The unit half's marker expression is the negation of
the workflow half's, so every test runs exactly once; ``tests/core/test_suite_runner.py``
checks that no test of the unit half uses the shared quick run (which would run it a
second time, in the other session).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: The two halves, by marker (markers declared in pyproject.toml).
WORKFLOW_HALF = "slow or e2e"
UNIT_HALF = f"not ({WORKFLOW_HALF})"  # the complement: every test is in exactly one half
#: Options of both sessions.
COMMON = ("-q", "--timeout=900", "--durations=15")
#: CPU priority of the unit half (the lowest: it gets only what the workflow half leaves).
UNIT_NICENESS = 19


def session(marker: str, basetemp: Path, extra: list[str]) -> list[str]:
    """The pytest command of one half."""
    return [sys.executable, "-m", "pytest", *COMMON, "-m", marker, f"--basetemp={basetemp}",
            *extra]


def _lowest_priority() -> None:
    os.nice(UNIT_NICENESS)


def main(extra: list[str]) -> int:
    root = Path(tempfile.mkdtemp(prefix="pinnpce-tests-"))
    unit_log = root / "unit.log"
    started = time.monotonic()
    processes: list[subprocess.Popen] = []
    try:
        with open(unit_log, "w") as log:
            unit = subprocess.Popen(session(UNIT_HALF, root / "unit", extra), cwd=REPO,
                                    stdout=log, stderr=subprocess.STDOUT,
                                    preexec_fn=_lowest_priority)
            processes.append(unit)
            print(f"run_suite: unit half ({UNIT_HALF!r}) started at nice {UNIT_NICENESS}, "
                  f"output in {unit_log}; workflow half ({WORKFLOW_HALF!r}) below",
                  flush=True)
            workflow = subprocess.Popen(session(WORKFLOW_HALF, root / "workflow", extra),
                                        cwd=REPO)
            processes.append(workflow)
            workflow_status = workflow.wait()
            workflow_seconds = time.monotonic() - started
            unit_status = unit.wait()
        total = time.monotonic() - started
        print(f"\nrun_suite: unit half ({UNIT_HALF!r}), exit {unit_status}:", flush=True)
        sys.stdout.write(unit_log.read_text(errors="replace"))
        print(f"\nrun_suite: workflow half exit {workflow_status} after {workflow_seconds:.0f} s,"
              f" unit half exit {unit_status}; {total:.0f} s in all", flush=True)
    except KeyboardInterrupt:
        print("run_suite: interrupted; stopping both sessions", file=sys.stderr)
        return 130
    finally:
        for process in processes:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
    if workflow_status == 0 and unit_status == 0:
        shutil.rmtree(root, ignore_errors=True)
        return 0
    print(f"run_suite: kept {root} (the unit half's log and both sessions' temp folders)")
    return workflow_status or unit_status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
