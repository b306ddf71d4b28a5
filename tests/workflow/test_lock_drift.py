"""benchmarks/lock_drift.py: the lock parser and the comparison with pip's install report
(the script itself needs the package index and is not run here)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "benchmarks" / "lock_drift.py"


def load():
    spec = importlib.util.spec_from_file_location("lock_drift", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_pin_of_the_lock_is_read() -> None:
    module = load()
    pins = module.locked_versions(REPO / "requirements-lock.txt")
    text = (REPO / "requirements-lock.txt").read_text()
    assert len(pins) == sum(1 for line in text.splitlines()
                            if "==" in line and not line.startswith((" ", "#")))
    assert pins["numpy"].count(".") >= 1 and "pytest-xdist" in pins
    assert all(name == module.canonical(name) for name in pins)


def test_drift_lists_changed_added_and_missing_packages_but_not_ignored_ones() -> None:
    module = load()
    report = {"install": [{"metadata": {"name": n, "version": v}} for n, v in (
        ("NumPy", "2.0.1"), ("SciPy", "1.17.1"), ("typing_extensions", "4.0"),
        ("pinnpce", "0.1.0"))]}
    resolved = module.resolved_versions(report)
    assert resolved == {"numpy": "2.0.1", "scipy": "1.17.1", "typing-extensions": "4.0",
                        "pinnpce": "0.1.0"}
    locked = {"numpy": "2.0.0", "scipy": "1.17.1", "h5py": "3.16.0"}
    assert module.drift(locked, resolved, ignore={"pinnpce"}) == [
        ("h5py", "3.16.0", None), ("numpy", "2.0.0", "2.0.1"),
        ("typing-extensions", None, "4.0")]
    assert module.drift(locked, {**locked}, ignore=set()) == []
