"""``tests/run_suite.py`` (``make test``) runs the suite as two sessions split by marker
(``quick_run`` and its complement): the shared quick run must stay in one of them, or
each session would run it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests"))
from run_suite import ONE_THREAD, OTHER_HALF, QUICK_RUN_HALF, other_half_env  # noqa: E402


def test_the_other_half_is_the_complement_of_the_quick_run_half() -> None:
    assert OTHER_HALF == f"not ({QUICK_RUN_HALF})"


def test_the_other_half_runs_one_thread_per_pool_unless_told(
        monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ONE_THREAD:
        monkeypatch.delenv(name, raising=False)
    assert all(other_half_env()[name] == "1" for name in ONE_THREAD)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    env = other_half_env()
    assert env["OMP_NUM_THREADS"] == "3" and env["OPENBLAS_NUM_THREADS"] == "1"


def test_no_test_of_the_other_half_uses_the_shared_quick_run() -> None:
    users = sorted(str(path.relative_to(REPO)) for path in (REPO / "tests").rglob("test_*.py")
                   if "shared_quick_run()" in path.read_text()
                   and path != Path(__file__).resolve())
    assert "tests/workflow/test_end_to_end.py" in users, users
    result = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                             "-p", "no:cacheprovider", "-m", OTHER_HALF, *users], cwd=REPO,
                            capture_output=True, text=True, timeout=600)
    # pytest exits 5 when the selection is empty: what this test wants
    assert result.returncode in (0, 5), result.stdout[-3000:] + result.stderr[-3000:]
    other_nodes = [line for line in result.stdout.splitlines() if "::" in line]
    assert not other_nodes, f"unmarked tests in files that use the shared quick run (mark " \
                            f"them quick_run): {other_nodes[:10]}"

