"""``timing.md``: wall and CPU time per stage from Snakemake's ``benchmark:`` files, the speedups.

Snakemake writes ``results/benchmarks/<rule>/<case>.tsv`` when the job ends (tab-separated,
a header ``s  h:m:s  max_rss  max_vms  max_uss  max_pss  io_in  io_out  mean_load  cpu_time``
and one row per repeat; ``snakemake/benchmark.py``). The wall time of a (rule, case) is
the mean of column ``s`` over repeats, its CPU time the mean of ``cpu_time`` (user + system
seconds of the job's processes; ``NA`` when the job ended before Snakemake's first sample);
``max_rss`` is in MB. Rule names are mapped to stage names (``train_pinn`` → ``train``) so
that timing metrics are named ``<case>.timing.<stage>_seconds`` and
``<case>.timing.<stage>_cpu_seconds`` whatever the Snakefile calls its rules;
``<case>.timing.pipeline_seconds`` is the sum over the PINN-PCE-SMPC chain (train,
project, smpc: every closed loop of the smpc rule), present only when every stage of the
chain has a benchmark; the paper's "total execution time" (one MPC simulation) is compared
with ``timing.pipeline_one_loop_seconds`` (:mod:`pinnpce.reporting.derived_metrics`).

``timing.md`` opens with what a user waits for (:func:`run_totals`): the five longest jobs,
the wall and CPU sums over the benchmarked jobs, and the elapsed wall from the first
job's start to the last job's end (each file's modification time, when Snakemake wrote it
at the job's end, minus the job's wall seconds).

Below the wall times, the speed story per case and Monte Carlo baseline variant (the
metrics of :func:`pinnpce.reporting.derived_metrics.speed_story_metrics`): the online
speedup (ratio of median update times), the controller time of one closed loop of each,
the offline time of each, the end-to-end speedup of one closed loop from scratch, the
break-even number of closed loops K* = (T_off − T_v)/(L_v − L) and the speedup amortised
over the K closed loops the reproduction runs.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from pinnpce.reporting.formatting import format_number, markdown_table, write_text

__all__ = [
    "LONGEST_SHOWN", "PIPELINE_STAGES", "RULE_ALIASES", "RunTotals", "StageTiming",
    "TimingError", "VARIANT_ROWS", "read_benchmarks", "run_totals", "speed_story_lines",
    "timing_metrics", "totals_lines", "write_timing_table",
]

#: Rule names of the pipeline diagram (docs/ARCHITECTURE.md) -> stage names.
RULE_ALIASES = {
    "train_pinn": "train", "project_pce": "project", "decay_check": "decay",
    "mc_smpc_baseline": "baseline", "mc_smpc": "baseline", "validation": "validate",
}

#: The stages whose wall times add up to the PINN-PCE-SMPC end-to-end time.
PIPELINE_STAGES = ("train", "project", "smpc")

#: How many of the longest jobs ``timing.md`` opens with.
LONGEST_SHOWN = 5

#: Monte Carlo baseline variants (pinnpce.smpc.experiments.baseline), their online-speedup
#: metric and what they are.
VARIANT_ROWS = (
    ("a", "smpc.speedup_online", "the paper's solvers per sample"),
    ("b", "smpc.speedup_same_predictor", "the PINN-PCE's own predictor over the samples"),
    ("c", "smpc.speedup_precomputed", "MC moments precomputed offline"),
)

#: Speedup and solve-time metrics shown below the wall times (docs/ARCHITECTURE.md,
#: "Artifact contract").
SPEEDUP_METRICS = (
    "smpc.end_to_end_seconds", "mc_smpc.end_to_end_seconds", "mc_smpc.pce_solve_ms_median",
    "mc_smpc.solve_ms_median", "smpc.speedup_online", "smpc.speedup_end_to_end",
)


class TimingError(ValueError):
    """A benchmark file Snakemake did not write in its format (the message names the file)."""


@dataclass(frozen=True)
class StageTiming:
    """Wall and CPU time of one rule for one case (or one target for rules without a case).

    Attributes:
        rule: the rule name (folder under ``benchmarks/``).
        stage: the stage name (:data:`RULE_ALIASES` applied).
        target: the benchmark file stem, the case for per-case rules.
        seconds: mean wall time over repeats, s.
        max_rss_mb: largest resident set size over repeats, MB (NaN if not recorded).
        repeats: rows in the file.
        path: the benchmark file.
        cpu_seconds: mean CPU time (user + system) over repeats, s (NaN if not recorded).
        finished: when the file was written (the job's end), s since the epoch (NaN if
            unknown).
    """

    rule: str
    stage: str
    target: str
    seconds: float
    max_rss_mb: float
    repeats: int
    path: Path
    cpu_seconds: float = math.nan
    finished: float = math.nan

    @property
    def started(self) -> float:
        """The job's start, s since the epoch: ``finished`` minus every repeat's wall time."""
        return self.finished - self.seconds * self.repeats


@dataclass(frozen=True)
class RunTotals:
    """What the benchmarked jobs of a run cost, all together (:func:`run_totals`).

    Attributes:
        jobs: number of benchmark files.
        wall_seconds: sum of their wall times, s.
        cpu_seconds: sum of their CPU times, s (jobs without a CPU record left out).
        cpu_jobs: how many jobs have a CPU record.
        elapsed_seconds: last job's end − first job's start, s (NaN without timestamps).
        longest: the :data:`LONGEST_SHOWN` longest jobs by wall time, longest first.
    """

    jobs: int
    wall_seconds: float
    cpu_seconds: float
    cpu_jobs: int
    elapsed_seconds: float
    longest: tuple[StageTiming, ...]


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def read_benchmark_file(path: str | os.PathLike[str]) -> StageTiming:
    """One Snakemake benchmark TSV (``<rule>/<target>.tsv``)."""
    p = Path(path)
    with p.open(newline="") as handle:
        rows = list(csv.DictReader(handle, delimiter="\t"))
    if not rows or "s" not in rows[0]:
        raise TimingError(
            f"{p}: not a Snakemake benchmark file (needs a header with column 's' and a row); "
            "delete it and rerun its rule"
        )
    seconds = [_float(r["s"]) for r in rows]
    if not all(math.isfinite(s) for s in seconds):
        raise TimingError(f"{p}: column 's' has a non-numeric entry {[r['s'] for r in rows]}")
    rss = [_float(r.get("max_rss", "nan")) for r in rows]
    cpu = [_float(r.get("cpu_time", "nan")) for r in rows]
    rule = p.parent.name
    return StageTiming(
        rule=rule, stage=RULE_ALIASES.get(rule, rule), target=p.stem,
        seconds=sum(seconds) / len(seconds),
        max_rss_mb=max(rss) if any(math.isfinite(v) for v in rss) else math.nan,
        repeats=len(rows), path=p,
        cpu_seconds=sum(cpu) / len(cpu) if all(math.isfinite(v) for v in cpu) else math.nan,
        finished=p.stat().st_mtime,
    )


def read_benchmarks(folder: str | os.PathLike[str]) -> list[StageTiming]:
    """Every ``<rule>/<target>.tsv`` under ``folder`` (none if it does not exist), sorted."""
    root = Path(folder)
    if not root.is_dir():
        return []
    return [read_benchmark_file(p) for p in sorted(root.glob("*/*.tsv"))]


def run_totals(timings: Sequence[StageTiming]) -> RunTotals:
    """Sums over ``timings`` (module docstring): wall, CPU, elapsed and the longest jobs.

    Elapsed = max over jobs of ``finished`` − min over jobs of ``started``: the run's
    elapsed wall when every job ran in one invocation (without Snakemake's start-up and the
    jobs that wrote no benchmark file given here); over several invocations it spans them
    all, pauses included. Wall and CPU of a job count every repeat.
    """
    cpu = [t.cpu_seconds for t in timings if math.isfinite(t.cpu_seconds)]
    ends = [t.finished for t in timings if math.isfinite(t.finished)]
    starts = [t.started for t in timings if math.isfinite(t.finished)]
    elapsed = max(ends) - min(starts) if ends else math.nan
    longest = sorted(timings, key=lambda t: (-t.seconds * t.repeats, t.rule, t.target))
    return RunTotals(jobs=len(timings), wall_seconds=float(sum(t.seconds * t.repeats
                                                              for t in timings)),
                     cpu_seconds=float(sum(cpu)), cpu_jobs=len(cpu),
                     elapsed_seconds=float(elapsed), longest=tuple(longest[:LONGEST_SHOWN]))


def timing_metrics(timings: Iterable[StageTiming], cases: Sequence[str]) -> dict[str, float]:
    """``<case>.timing.<stage>_seconds``, ``<case>.timing.<stage>_cpu_seconds`` (where
    recorded) and ``<case>.timing.pipeline_seconds`` for ``cases``."""
    out: dict[str, float] = {}
    for timing in timings:
        if timing.target in cases:
            out[f"{timing.target}.timing.{timing.stage}_seconds"] = timing.seconds
            if math.isfinite(timing.cpu_seconds):
                out[f"{timing.target}.timing.{timing.stage}_cpu_seconds"] = timing.cpu_seconds
    for case in cases:
        chain = [out.get(f"{case}.timing.{stage}_seconds") for stage in PIPELINE_STAGES]
        if all(v is not None for v in chain):
            out[f"{case}.timing.pipeline_seconds"] = float(sum(v for v in chain if v is not None))
    return out


def write_timing_table(
    path: str | os.PathLike[str],
    timings: Sequence[StageTiming],
    metrics: Mapping[str, float | None],
    cases: Sequence[str],
    relative_to: str | os.PathLike[str] | None = None,
    worker_rules: Sequence[str] = (),
) -> Path:
    """Write ``timing.md``: the longest jobs and the totals, wall and CPU time per (stage,
    target), then per-case speedups; ``worker_rules``: the rules whose jobs run worker
    processes (their sampled CPU reads low, said under the totals)."""
    lines = ["# Timing", ""]
    if timings:
        lines += totals_lines(run_totals(timings), worker_rules)
        lines += _rule_lines(timings, relative_to)
    else:
        lines += ["No benchmark files were found (run the workflow with Snakemake to record them).",
                  ""]
    lines += _speedup_lines(metrics, cases)
    lines += speed_story_lines(metrics, cases)
    return write_text(path, "\n".join(lines))


def _rule_lines(timings: Sequence[StageTiming],
                relative_to: str | os.PathLike[str] | None) -> list[str]:
    """The ``## Every rule`` section: wall, CPU, memory and repeats of each benchmark file
    (its path relative to ``relative_to`` when given)."""
    body = []
    for t in timings:
        shown = os.path.relpath(t.path, relative_to) if relative_to is not None else str(t.path)
        body.append([t.stage, t.rule, t.target, format_number(t.seconds),
                     format_number(t.cpu_seconds), format_number(t.max_rss_mb),
                     str(t.repeats), shown])
    return [
        "## Every rule", "",
        "Wall and CPU time (user + system, the job's processes) of each rule from "
        "Snakemake's `benchmark:` files (means over repeats; CPU — where the job ended "
        "before Snakemake's first sample).",
        "",
        markdown_table(["stage", "rule", "case / target", "wall s", "CPU s", "max RSS MB",
                        "repeats", "benchmark file"], body),
    ]


def _speedup_lines(metrics: Mapping[str, float | None], cases: Sequence[str]) -> list[str]:
    """The ``## Speedups`` section: per case the workflow wall time and the
    :data:`SPEEDUP_METRICS` of ``metrics`` (``not computed`` where absent)."""
    chain = " + ".join(PIPELINE_STAGES)
    header = ["case", f"workflow wall s ({chain} rules)", "PINN-PCE end to end s",
              "MC SMPC end to end s", "PINN-PCE update ms (median)", "MC (a) update ms (median)",
              "speedup online", "speedup end to end"]
    body = []
    for case in cases:
        def cell(key: str, case: str = case) -> str:
            value = metrics.get(f"{case}.{key}")
            return "not computed" if value is None else format_number(value)

        body.append([case, cell("timing.pipeline_seconds"),
                     *(cell(k) for k in SPEEDUP_METRICS)])
    return [
        "## Speedups", "",
        "Solve times and speedups from `results/tables/metrics.json` (Monte Carlo SMPC baseline "
        "against PINN-PCE SMPC, same problem, same machine, timed in the baseline stage's run). "
        "End to end: PINN-PCE = training + projection + every update at the median update time; "
        "MC = every update of variant (a) at its median update time (extrapolated from the timed "
        "updates) plus its offline work; definitions in `pinnpce.reporting.derived_metrics`.",
        "",
        markdown_table(header, body),
    ]


def _ratio(cpu: float, wall: float) -> str:
    return format_number(cpu / wall) if math.isfinite(cpu) and wall > 0 else "—"


def totals_lines(totals: RunTotals, worker_rules: Sequence[str] = ()) -> list[str]:
    """The opening of ``timing.md``: the longest jobs and the totals of the run."""
    body = [[str(rank), t.rule, t.target, format_number(t.seconds * t.repeats),
             format_number(t.cpu_seconds * t.repeats), _ratio(t.cpu_seconds, t.seconds)]
            for rank, t in enumerate(totals.longest, start=1)]
    cpu_note = ("" if totals.cpu_jobs == totals.jobs
                else f" ({totals.cpu_jobs} of the {totals.jobs} jobs have a CPU record)")
    elapsed = ("not derivable (no file times)" if not math.isfinite(totals.elapsed_seconds)
               else f"{format_number(totals.elapsed_seconds)} s "
                    f"({totals.elapsed_seconds / 60:.1f} min)")
    return [
        "## The wait", "",
        f"{totals.jobs} benchmarked jobs: wall {format_number(totals.wall_seconds)} s in all "
        f"({totals.wall_seconds / 60:.1f} min), CPU {format_number(totals.cpu_seconds)} s "
        f"({totals.cpu_seconds / 60:.1f} min){cpu_note}; elapsed wall {elapsed}, from the "
        "first job's start to the last job's end (each benchmark file's modification time, "
        "written at the job's end, minus its wall seconds): this run's elapsed time when "
        "every job ran in one invocation and the files kept their times (a copy without "
        "them reads short), without Snakemake's start-up and the jobs not "
        "counted here (in the workflow: this tables job, and the figure jobs); across "
        "invocations it spans them all, pauses included. CPU/wall well below 1 on a "
        "one-thread job: it waited (for a core, or for I/O)." + _worker_cpu_note(worker_rules),
        "",
        f"The {len(totals.longest)} longest jobs:", "",
        markdown_table(["#", "rule", "case / target", "wall s", "CPU s", "CPU / wall"], body),
        "",
    ]


def _worker_cpu_note(worker_rules: Sequence[str]) -> str:
    """What the CPU column misses for the rules whose jobs spend their threads as worker
    processes (the stage registry's ``Resources.processes``)."""
    if not worker_rules:
        return ""
    rules = ", ".join(f"`{rule}`" for rule in worker_rules)
    return (f" The rules {rules} run their plants in worker processes: Snakemake samples a "
            "job's process tree at intervals and misses the CPU of workers that end between "
            "two samples, so their CPU reads low (the stage log's summary line, `done in ... "
            "CPU`, counts the workers), and their CPU / wall can exceed 1.")


def speed_story_lines(metrics: Mapping[str, float | None], cases: Sequence[str]) -> list[str]:
    """The speed-story section of ``timing.md``: one row per case and MC variant."""
    header = ["case", "MC variant", "online speedup", "PINN-PCE loop s (L)",
              "MC loop s (L_v)", "PINN-PCE offline s (T_off)", "MC offline s (T_v)",
              "end to end, 1 loop", "break-even loops K*", "loops counted K",
              "amortised over K loops"]
    body = []
    for case in cases:
        def cell(key: str, case: str = case) -> str:
            value = metrics.get(f"{case}.{key}")
            return "—" if value is None else format_number(value)

        for v, online, what in VARIANT_ROWS:
            if metrics.get(f"{case}.mc_smpc.loop_seconds_{v}") is None:
                continue
            extrapolated = metrics.get(f"{case}.mc_smpc.extrapolated_{v}")
            mc_loop = cell(f"mc_smpc.loop_seconds_{v}") + (
                " (extrapolated)" if extrapolated else " (measured)" if extrapolated == 0 else "")
            break_even = cell(f"smpc.break_even_loops_{v}")
            if break_even == "—":
                break_even = "none (MC loop not slower)"
            body.append([case, f"({v}) {what}", cell(online), cell("smpc.loop_seconds"), mc_loop,
                         cell("smpc.offline_seconds"), cell(f"mc_smpc.offline_total_seconds_{v}"),
                         cell(f"smpc.speedup_end_to_end_{v}"), break_even,
                         cell("smpc.reproduction_loops"), cell(f"smpc.speedup_amortised_{v}")])
    lines = ["", "## The speed story: PINN-PCE SMPC against each Monte Carlo variant", "",
             "Controller time only (the plant simulation is common to both). Online speedup: "
             "median update time of the variant over the PINN-PCE's, timed in the baseline "
             "stage's run. L = updates × the PINN-PCE's median update; L_v = updates × the "
             "variant's median update (extrapolated where the baseline extrapolates it, a lower "
             "bound). T_off = PINN training + projection; T_v = the variant's own offline work, "
             "plus T_off for (b) and (c), which sample the trained PINN-PCE. End to end: "
             "(T_v + L_v)/(T_off + L), one closed loop from scratch. Break-even "
             "K* = max(T_off − T_v, 0)/(L_v − L): after K* closed loops the PINN-PCE SMPC has "
             "cost less, offline work included (K* < 1: on the first loop). Amortised: "
             "(T_v + K L_v)/(T_off + K L) over the K closed loops this reproduction runs in "
             "the smpc stage on the trained surrogate with recorded update times (the "
             "controlled loop and the tightened, untightened and ε_P = 0 constrained loops "
             "where present), each at the unconstrained update times of both; not counted: "
             "the δ-sweep loops, the verification loops on the exact node states, the "
             "open-loop solve, the baseline's own timed updates. The paper's speedup claims "
             "are compared with each reading in `paper_comparison.md`. Definitions: "
             "`pinnpce.reporting.derived_metrics`.", ""]
    if not body:
        return [*lines, "Not computed (needs the train, project, smpc and baseline metrics).", ""]
    return [*lines, markdown_table(header, body)]
