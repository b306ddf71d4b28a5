"""Exhaustive single-byte corruption of a pinnpce artifact: is every flip caught or harmless?

Writes a small ``pce_fields`` artifact with :func:`pinnpce.io.write_artifact`,
then for every byte position (or every ``--stride``-th) flips all its bits and
reads the file back with :func:`pinnpce.io.read_artifact` in a child process,
so that a crash (segfault) or a hang inside libhdf5 is counted instead of
stopping the run (``--timeout`` seconds without progress counts as a hang).

Each flip ends in one of: ``error`` (ArtifactError), ``identical`` (the flip hit
unused bytes: same datasets, attrs and provenance), ``silent`` (read back as
different content: the failure this guards against), ``other`` (another
exception type), ``crash`` or ``hang``.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/artifact_flip_fuzz.py [--stride 1]
"""

from __future__ import annotations

import argparse
import collections
import selectors
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from pinnpce import io

CHILD = """
import sys
import numpy as np
from pinnpce import io

source, target, start, stop, stride = sys.argv[1], sys.argv[2], *map(int, sys.argv[3:6])
data = open(source, "rb").read()
ref = io.read_artifact(source, "pce_fields")
for pos in range(start, stop, stride):
    flipped = bytearray(data)
    flipped[pos] ^= 0xFF
    open(target, "wb").write(bytes(flipped))
    try:
        art = io.read_artifact(target, "pce_fields")
    except io.ArtifactError:
        outcome = "error"
    except Exception:
        outcome = "other"
    else:
        same = (sorted(art.datasets) == sorted(ref.datasets) and art.attrs == ref.attrs
                and art.provenance == ref.provenance
                and all(np.array_equal(art.datasets[k], ref.datasets[k]) for k in ref.datasets))
        outcome = "identical" if same else "silent"
    print(pos, outcome, flush=True)
"""


def write_source(path: Path) -> Path:
    """The artifact under test: two float arrays, an int scalar, list/str attributes."""
    return io.write_artifact(
        path, "pce_fields",
        {"x": np.arange(1000.0), "mean": np.ones((3, 4)), "n": np.int64(7)},
        attrs={"order": 3, "families": ["legendre"], "components": ["u"]},
        provenance={"config": {"order": 3}, "seed": 1},
    )


def fuzz(source: Path, stride: int, timeout: float) -> tuple[collections.Counter, dict]:
    """Flip bytes 0, stride, 2 stride, ...; return outcome counts and the positions per outcome."""
    size = source.stat().st_size
    target = source.with_name("flipped.h5")
    counts: collections.Counter = collections.Counter()
    where: dict[str, list[int]] = collections.defaultdict(list)
    pos = 0
    while pos < size:
        proc = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(source), str(target), str(pos), str(size),
             str(stride)], stdout=subprocess.PIPE, text=True)
        selector = selectors.DefaultSelector()
        selector.register(proc.stdout, selectors.EVENT_READ)
        last = pos - stride
        while True:
            if not selector.select(timeout=timeout):
                proc.kill()
                proc.wait()
                outcome = "hang"
                break
            line = proc.stdout.readline()
            if not line:
                outcome = "crash" if proc.wait() != 0 else "done"
                break
            position, result = line.split()
            last = int(position)
            counts[result] += 1
            if result in ("silent", "other"):
                where[result].append(last)
        if outcome == "done":
            break
        counts[outcome] += 1
        where[outcome].append(last + stride)
        pos = last + 2 * stride
    return counts, dict(where)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stride", type=int, default=1, help="flip every N-th byte")
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds before a hang")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="pinnpce_flip_") as folder:
        source = write_source(Path(folder) / "fields.h5")
        counts, where = fuzz(source, args.stride, args.timeout)
        size = source.stat().st_size
    total = sum(counts.values())
    print(f"artifact of {size} bytes, {total} flips (stride {args.stride}):")
    for outcome in ("error", "identical", "silent", "other", "crash", "hang"):
        positions = where.get(outcome, [])
        shown = f"  at {positions[:12]}" if positions else ""
        print(f"  {outcome:>9}: {counts.get(outcome, 0)}{shown}")
    return 0 if not any(counts.get(k) for k in ("silent", "other", "crash", "hang")) else 1


if __name__ == "__main__":
    raise SystemExit(main())
