"""``make test``'s runner: the whole pytest suite as two sessions running side by side.

The split is by what a test needs, not by how long it takes:

* the *quick-run* half, ``-m quick_run``: the one shared quick run (``snakemake -j2`` on
  ``config/quick.yaml``, both cores much of the time) and the tests that read it
  (end-to-end checks, determinism, artifact mismatch, SMPC faults, quick-training checks);
* the *rest*, ``-m "not quick_run"``, its complement: about 1,300 unit tests and the
  interrupted-training runs, in two pytest-xdist workers (``-n 2 --dist loadfile``).

Run one after the other, a core idles through every serial stretch of the quick run (the
DAG narrows to one job at its start, between training and the SMPC, and at the tables)
and through every single-process stretch of the rest. Here both start at once, the rest
at the lowest CPU priority (``nice 19``): while the quick run keeps both cores busy the
kernel gives the rest almost nothing, so the quick run (the critical path) is hardly
slowed; the rest fills every core the quick-run half leaves idle, and both cores once it
is done. Nothing else changes: the same tests, the same options (``--timeout=900``), each
session with its own ``--basetemp``; the other half's workers run one BLAS/OpenMP thread
each (``ONE_THREAD``), as the quick run's jobs do. Measured on the 2-core machine (quiet;
its speed drifts by a third within a day): 767 s with the rest as one process, 711 s with
two workers, 805 s on a fresh clone in a slower phase (the quick run alone 407 s there,
305 s at best), against 1,015-1,161 s for one serial session.

The quick-run half prints as it runs; the other half's output goes to a log file that is
printed whole when both are done. Exit status: 0 when both sessions pass, otherwise the
quick-run half's status if it failed, else the other half's (pytest's codes; 5, no test
collected, is a failure too). Extra arguments are passed to both sessions
(``python tests/run_suite.py -x``). The second half's marker expression is the negation of
the first's, so every test runs exactly once; ``tests/core/test_suite_runner.py`` checks
that every test in a file that uses the shared quick run is marked ``quick_run`` (an
unmarked one would run the quick run a second time, in the other session).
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
#: The two halves, by marker (declared in pyproject.toml).
QUICK_RUN_HALF = "quick_run"
OTHER_HALF = f"not ({QUICK_RUN_HALF})"  # the complement: every test is in exactly one half
#: Options of both sessions.
COMMON = ("-q", "--timeout=900", "--durations=15")
#: CPU priority of the other half (the lowest: it gets only what the quick-run half leaves).
OTHER_NICENESS = 19
#: The other half's pytest-xdist workers, one per core of the 2-core target machine, each
#: taking whole files (module fixtures are built once): while the quick run holds both cores
#: they share what it leaves, after it they use both cores.
OTHER_WORKERS = ("-n", "2", "--dist", "loadfile")
#: Thread pools of the other half's workers: one thread each (two workers, two cores; the
#: quick run's jobs get one each from workflow_helpers.job_env). Left at their defaults,
#: each worker's BLAS, OpenMP and torch pools took both cores and oversubscribed them.
#: A value the caller set is kept.
ONE_THREAD = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def other_half_env() -> dict[str, str]:
    """The environment of the other half: this one, with one thread per pool unless set."""
    return {**os.environ, **{name: os.environ.get(name, "1") for name in ONE_THREAD}}


def session(marker: str, basetemp: Path, extra: list[str], *options: str) -> list[str]:
    """The pytest command of one half."""
    return [sys.executable, "-m", "pytest", *COMMON, *options, "-m", marker,
            f"--basetemp={basetemp}", *extra]


def _lowest_priority() -> None:
    os.nice(OTHER_NICENESS)


def main(extra: list[str]) -> int:
    root = Path(tempfile.mkdtemp(prefix="pinnpce-tests-"))
    other_log = root / "other.log"
    started = time.monotonic()
    processes: list[subprocess.Popen] = []
    try:
        with open(other_log, "w") as log:
            other = subprocess.Popen(session(OTHER_HALF, root / "other", extra, *OTHER_WORKERS),
                                    cwd=REPO, env=other_half_env(), stdout=log,
                                    stderr=subprocess.STDOUT, preexec_fn=_lowest_priority)
            processes.append(other)
            print(f"run_suite: other half ({OTHER_HALF!r}) started at nice {OTHER_NICENESS}, "
                  f"output in {other_log}; quick-run half ({QUICK_RUN_HALF!r}) below",
                  flush=True)
            quick_run = subprocess.Popen(session(QUICK_RUN_HALF, root / "quick_run", extra),
                                        cwd=REPO)
            processes.append(quick_run)
            quick_run_status = quick_run.wait()
            quick_run_seconds = time.monotonic() - started
            other_status = other.wait()
        total = time.monotonic() - started
        print(f"\nrun_suite: other half ({OTHER_HALF!r}), exit {other_status}:", flush=True)
        sys.stdout.write(other_log.read_text(errors="replace"))
        print(f"\nrun_suite: quick-run half exit {quick_run_status} after "
              f"{quick_run_seconds:.0f} s, other half exit {other_status}; {total:.0f} s in all",
              flush=True)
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
    if quick_run_status == 0 and other_status == 0:
        shutil.rmtree(root, ignore_errors=True)
        return 0
    print(f"run_suite: kept {root} (the other half's log and both sessions' temp folders)")
    return quick_run_status or other_status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
