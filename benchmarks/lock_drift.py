"""Lock drift: would an unlocked install today get the locked versions?

``make venv`` installs from ``requirements-lock.txt`` (hashes checked). Someone who skips
it and types ``pip install torch==<pin> && pip install -e ".[test,slurm]"`` gets whatever
the index offers today. This script asks pip what that would be, without installing: in a
throw-away venv it installs the pinned torch (``requirements-torch.txt``, no
dependencies), then runs ``pip install --dry-run --report`` on the package with its test
and slurm extras, and compares every resolved version with the lock. Torch is not
re-resolved (the pre-installed pin satisfies ``torch>=2.2``; with ``--ignore-installed``
pip would pull a newer CUDA build, which is why the Makefile pins it first).

Identical versions mean an unlocked install today runs the same code as the locked one,
so its numbers equal the locked run's (the determinism tests show same code, same seed,
bitwise equal artifacts). Needs the package index; not part of ``make test``::

    python benchmarks/lock_drift.py            # exit 0: no drift, 1: drift (listed)
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PIN = re.compile(r"^([A-Za-z0-9_.\-]+)==([^\s\\;]+)")


def canonical(name: str) -> str:
    """PEP 503 normalised project name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def locked_versions(lock: Path) -> dict[str, str]:
    """``name -> version`` of every ``name==version`` line of a pip-compile lock file."""
    pins = {}
    for line in lock.read_text().splitlines():
        match = PIN.match(line)
        if match:
            pins[canonical(match.group(1))] = match.group(2)
    return pins


def resolved_versions(report: dict) -> dict[str, str]:
    """``name -> version`` of what ``pip install --dry-run --report`` would install."""
    return {canonical(item["metadata"]["name"]): item["metadata"]["version"]
            for item in report["install"]}


def drift(locked: dict[str, str], resolved: dict[str, str], ignore: set[str]
          ) -> list[tuple[str, str | None, str | None]]:
    """``(name, locked, resolved)`` for every package whose versions differ (or that only
    one side has), names in ``ignore`` left out."""
    return [(name, locked.get(name), resolved.get(name))
            for name in sorted(set(locked) | set(resolved))
            if name not in ignore and locked.get(name) != resolved.get(name)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--extras", default="test,slurm")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="pinnpce-lock-drift-") as tmp:
        env = Path(tmp) / "venv"
        venv.create(env, with_pip=True)
        pip = [str(env / "bin" / "python"), "-m", "pip"]
        subprocess.run([*pip, "install", "--quiet", "--no-deps", "-r",
                        str(REPO / "requirements-torch.txt")], check=True)
        report_path = Path(tmp) / "report.json"
        subprocess.run([*pip, "install", "--quiet", "--dry-run", "--report", str(report_path),
                        "-e", f"{REPO}[{args.extras}]"], check=True, cwd=REPO)
        report = json.loads(report_path.read_text())
    locked = locked_versions(REPO / "requirements-lock.txt")
    resolved = resolved_versions(report)
    differences = drift(locked, resolved, ignore={"pinnpce", "torch"})
    print(f"lock_drift: {len(locked)} locked packages, {len(resolved)} resolved by an "
          f"unlocked install (pip {report.get('pip_version')}), torch kept at its pin")
    for name, old, new in differences:
        print(f"  {name}: locked {old}, unlocked {new}")
    print("lock_drift: no drift" if not differences
          else f"lock_drift: {len(differences)} package(s) drifted: `make lock` re-resolves")
    return 1 if differences else 0


if __name__ == "__main__":
    sys.exit(main())
