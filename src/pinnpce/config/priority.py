"""Scheduler priorities: the longest chain of expected job costs first.

Snakemake starts, among the jobs whose inputs exist, those of highest ``priority:``. A
job's priority here is the expected wall time of the longest chain of per-case jobs that
starts with it (its "bottom level" in list scheduling): with c(s, k) the expected seconds
of stage s for case k (:attr:`~pinnpce.config.registry.StageSpec.expected_seconds`),

    priority(s, k) = c(s, k) + max over the stages d reading an output of s of priority(d, k)

(0 for a stage nothing reads). Conditional inputs count as edges (``smpc`` reads
``validate`` under ``epsilon_p: budget``), so a chain is never under-estimated. On two
cores this starts Burgers' training and projection first, so that its closed loops (the
longest job of the paper run) overlap the other cases' work instead of running alone at
the end.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache

from pinnpce.config.errors import ConfigError
from pinnpce.config.registry import CASE_STAGES, STAGE_SPECS, StageSpec

__all__ = ["downstream_stages", "expected_seconds", "stage_priority"]


def expected_seconds(stage: str, case: str,
                     specs: Mapping[str, StageSpec] = STAGE_SPECS) -> float:
    """c(stage, case): the spec's ``expected_seconds[case]``, else ``["*"]``, else 0."""
    costs = specs[stage].expected_seconds
    return float(costs.get(case, costs.get("*", 0.0)))


def downstream_stages(stage: str, specs: Mapping[str, StageSpec] = STAGE_SPECS
                      ) -> tuple[str, ...]:
    """The per-case stages with an input (always-read or conditional) from ``stage``."""
    return tuple(name for name, spec in specs.items() if spec.per_case and any(
        source.stage == stage
        for source in (*spec.inputs.values(), *(c.source for c in spec.conditional))))


@cache
def _priority(stage: str, case: str) -> float:
    later = [_priority(d, case) for d in downstream_stages(stage)]
    return expected_seconds(stage, case) + max(later, default=0.0)


def stage_priority(stage: str, case: str) -> int:
    """Snakemake ``priority:`` of the job of ``stage`` for ``case`` (module docstring), s."""
    if stage not in CASE_STAGES:
        raise ConfigError([f"stage_priority: {stage!r} is not a per-case stage; per-case "
                           f"stages: {', '.join(CASE_STAGES)}"])
    return int(round(_priority(stage, case)))
