"""Which metrics of ``tables/metrics.json`` are wall-clock measurements.

A metric is *wall-clock* when its value depends on how fast the machine ran the
stage, so that two runs of the same commit, config and seed do not share it: a
time (names with ``seconds``, ``_ms``, ``wall`` or ``time``), a ratio of times
(``speedup``), or a number derived from times (``break_even``: the loops after
which the PINN-PCE SMPC has cost less than a Monte Carlo variant,
``reporting/derived_metrics.py``; it is written only where the variant's loop was
measured slower, so even its *presence* depends on the machine).

Everything else is deterministic given commit, config and seed: the determinism
test (``tests/reliability/test_determinism.py``) and the SLURM-vs-local check
(``tests/cluster/run_slurm_cluster.py``) compare it exactly, and the wall-clock
metrics not at all (neither their values nor which of them exist).
"""

from __future__ import annotations

from collections.abc import Iterable

#: Words whose presence in a metric name (any case) marks a wall-clock measurement.
WALL_CLOCK_WORDS: tuple[str, ...] = ("seconds", "_ms", "speedup", "wall", "time",
                                     "break_even")


def is_wall_clock(key: str) -> bool:
    """Whether the metric ``key`` (e.g. ``"ns.smpc.solve_ms_median"``) is a wall-clock one."""
    lowered = key.lower()
    return any(word in lowered for word in WALL_CLOCK_WORDS)


def deterministic_keys(keys: Iterable[str]) -> set[str]:
    """The keys of ``keys`` that are not wall-clock measurements (see :func:`is_wall_clock`)."""
    return {key for key in keys if not is_wall_clock(key)}
