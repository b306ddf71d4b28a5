"""Fault campaign on the real workflow: SIGKILL jobs (or Snakemake) at random moments of the
quick run, rerun after each kill, and check that the end is the clean run's end.

What it does, in order:

1. a clean run: ``snakemake -j2 --configfile config/quick.yaml`` in a copy of the repo
   (``workflow_helpers.copy_repo``; the workflow profile ``profiles/default`` is loaded by
   Snakemake itself, so ``rerun-incomplete`` is on), or ``--clean DIR`` reuses a copy that
   already ran it. Its benchmark files give every job's CPU time.
2. a kill plan, from ``--seed``: one *covering* kill per rule kind of the run, bound to a
   random job of that rule and aimed at the job's own process; then *floating* kills up
   to ``--kills``, each due once a uniform number of the run's jobs have finished, on a
   random job running then. Each kill has a moment (a uniform fraction, ``--fraction``,
   of the CPU seconds that job took in the clean run, on the job's own CPU clock, which
   the machine's load hardly moves) and a target: the job's
   process (``pinnpce.cli run <stage>``, SIGKILL to that pid: Snakemake sees the job
   fail, lets the other running job finish and exits 1), Snakemake's main process alone
   (its running jobs are orphaned and finish on their own; the campaign waits for them,
   then ``snakemake --unlock``), or Snakemake's whole process group (a power loss:
   Snakemake and every job at once, then ``--unlock``); floating kills draw it by
   ``--weights``.
3. the faulted run, in another copy of the same files: Snakemake is started, the process
   tree polled (50 ms); when a job with a pending kill is running, it is killed at its
   moment; then Snakemake is rerun, until every planned kill has happened and a last
   rerun completes. A floating kill whose job ended before its moment takes another
   running job; a covering kill, another job of its rule kind still to run, else it is
   lost and its rule kind counts as never killed (a failure). Every attempt's log is
   checked: the only failed rule must be the killed one (no other error, no failure
   without a kill).
4. the comparison (``tests/cluster/run_slurm_cluster.compare_files`` and
   ``compare_metrics``, shared with the SLURM check; in their messages "local" is the
   clean run, "SLURM" the faulted one): the same set
   of files under ``results/`` (a stray temporary, checkpoint or half-written file is a
   difference), no empty file, every dataset and attribute of every HDF5 artifact
   bitwise, the weights of every ``model.pt`` bitwise, every non-wall-clock metric of
   ``tables/metrics.json`` exactly (``pinnpce.reporting.metric_kinds``), the same config
   hash per file; and ``snakemake -n`` has nothing left to do.

Writes ``<workdir>/campaign.json`` (the plan, every kill with the rule and case it hit,
kills per rule kind, wall times, the comparison) and prints a summary. Exit status 0 when
every rerun completed and the artifacts equal the clean run's, 1 otherwise.

Usage (the full campaign, about 20 min on 2 cores)::

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/fault_campaign.py \\
        --kills 30 --seed 0 --workdir /tmp/fault_campaign [--clean DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO / "tests" / "workflow"), str(REPO / "tests" / "cluster")]

from run_slurm_cluster import compare_files, compare_metrics  # noqa: E402
from workflow_helpers import QUICK, copy_repo, job_env, job_files  # noqa: E402

#: What a kill hits: the job's process, Snakemake's main process, or its process group.
MODES = ("job", "snakemake", "group")
#: Poll period of the process tree (s): a figure job lives 2-4 s.
POLL = 0.05
_LOG_ARG = re.compile(r"--log\s+'?(?:\S*/)?logs/([^/\s']+)/([^/\s']+)\.log")
_ERROR_RULE = re.compile(r"^Error in rule (\S+):", re.MULTILINE)


@dataclass(frozen=True)
class Job:
    """One job of the quick run: its rule kind (the folder of its log and benchmark file:
    the rule, or ``figures`` for every ``figure_<name>`` rule) and the file's name."""

    rule: str
    name: str

    @property
    def label(self) -> str:
        return f"{self.rule}/{self.name}"

    @property
    def snakemake_rule(self) -> str:
        """The Snakemake rule of the job: ``figure_<name>`` for a figure, else ``rule``."""
        return f"figure_{self.name}" if self.rule == "figures" else self.rule


@dataclass
class Kill:
    """A planned kill and, once done, what it hit.

    A *covering* kill is bound to one job from the start (one per rule kind); a floating
    one becomes due once ``after_jobs`` jobs of the faulted run have finished and then
    takes a random running job (another one if that job ends before the kill's moment).
    """

    job: Job | None
    fraction: float
    mode: str
    covering: bool
    after_jobs: int = 0
    done: bool = False
    hit: list[str] = field(default_factory=list)
    after_s: float = 0.0
    cpu_s: float = 0.0
    attempt: int = -1


def snakemake_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "snakemake", *args]


def run_snakemake(repo: Path, log: Path, *args: str, timeout: float = 3600) -> int:
    with log.open("w") as out:
        return subprocess.run(snakemake_cmd(*args), cwd=repo, env=job_env(repo), stdout=out,
                              stderr=subprocess.STDOUT, timeout=timeout).returncode


def job_durations(repo: Path) -> dict[Job, float]:
    """Every job of a finished run and the CPU seconds it took (``cpu_time`` of its
    ``results/benchmarks`` file; at least :data:`MIN_CPU_SECONDS`).

    A kill's moment is a fraction of this, counted on the job's own CPU clock: on a shared
    machine a job's wall time moves with the load (the same job took 3 s and 13 s), its
    CPU time hardly does.
    """
    durations = {}
    for tsv in sorted((repo / "results" / "benchmarks").glob("*/*.tsv")):
        rows = [row.split("\t") for row in tsv.read_text().splitlines()]
        if len(rows) < 2:
            continue
        record = dict(zip(rows[0], rows[1], strict=False))
        seconds = float(record.get("cpu_time", record.get("s", "1")) or 1)
        durations[Job(tsv.parent.name, tsv.stem)] = max(seconds, MIN_CPU_SECONDS)
    return durations


#: The shortest CPU time a kill's moment is drawn over (s): Snakemake samples a job's
#: CPU time, so a job of a few seconds may be benchmarked with less than it used.
MIN_CPU_SECONDS = 0.5


def cpu_seconds(process: psutil.Process) -> float:
    """CPU seconds ``process`` has used (user + system)."""
    times = process.cpu_times()
    return times.user + times.system


#: A job's CPU seconds until the clean run has measured them (``--clean-running``): about
#: its quick-run time on 2 quiet cores; a kill's moment is a fraction of it.
DEFAULT_SECONDS = {"train_pinn": 40.0, "reference": 1.5, "project_pce": 10.0,
                   "decay_check": 10.0, "validate": 25.0, "smpc": 50.0, "baseline": 15.0,
                   "actuator_sweep": 25.0, "figures": 2.0, "tables": 3.0, "provenance": 1.5}


def planned_jobs(repo: Path, targets: list[str]) -> dict[Job, float]:
    """The jobs ``snakemake -n`` lists in ``repo`` (by their benchmark files), each with
    its :data:`DEFAULT_SECONDS` (5 s for a rule not named there)."""
    result = subprocess.run(snakemake_cmd(*targets, "-n", "--configfile", QUICK), cwd=repo,
                            env=job_env(repo), capture_output=True, text=True, check=True)
    jobs = {}
    for path in job_files(result.stdout + result.stderr):
        parts = Path(path).parts
        if len(parts) >= 3 and parts[-3] == "benchmarks" and path.endswith(".tsv"):
            job = Job(parts[-2], Path(path).stem)
            jobs[job] = DEFAULT_SECONDS.get(job.rule, 5.0)
    return jobs


def plan_kills(durations: dict[Job, float], kills: int, rng: random.Random,
               fraction: tuple[float, float], weights: tuple[float, float, float]
               ) -> list[Kill]:
    """One covering kill per rule kind (a random job of it, SIGKILL to the job itself),
    then floating kills (target drawn by ``weights``) up to ``kills``, due after a uniform
    number of finished jobs."""
    by_rule: dict[str, list[Job]] = {}
    for job in sorted(durations, key=lambda j: j.label):
        by_rule.setdefault(job.rule, []).append(job)
    plan = [Kill(rng.choice(jobs), rng.uniform(*fraction), "job", True)
            for _, jobs in sorted(by_rule.items())]
    plan += [Kill(None, rng.uniform(*fraction), rng.choices(MODES, weights)[0], False,
                  after_jobs=rng.randrange(len(durations)))
             for _ in range(max(0, kills - len(plan)))]
    return plan


def running_jobs(snakemake: psutil.Process) -> dict[Job, psutil.Process]:
    """The ``pinnpce.cli`` processes under Snakemake, by job."""
    jobs = {}
    try:
        children = snakemake.children(recursive=True)
    except psutil.Error:
        return jobs
    for child in children:
        try:
            line = " ".join(child.cmdline())
        except psutil.Error:
            continue
        if "pinnpce.cli" not in line or child.name().startswith(("bash", "sh")):
            continue
        match = _LOG_ARG.search(line)
        if match:
            jobs[Job(match.group(1), match.group(2))] = child
        elif " provenance " in line:
            jobs[Job("provenance", "all")] = child
    return jobs


class Campaign:
    """The faulted run: start Snakemake, kill by plan, rerun until done."""

    def __init__(self, repo: Path, logs: Path, plan: list[Kill], durations: dict[Job, float],
                 rng: random.Random, targets: list[str] | None = None,
                 clean: Path | None = None) -> None:
        self.repo, self.logs, self.plan, self.targets = repo, logs, plan, list(targets or [])
        self.durations, self.rng, self.clean = durations, rng, clean
        self.attempts: list[dict] = []

    def pending(self) -> list[Kill]:
        return [kill for kill in self.plan if not kill.done]

    def finished(self, job: Job) -> bool:
        """Whether ``job`` has finished in the faulted run (its benchmark file exists)."""
        return (self.repo / "results" / "benchmarks" / job.rule / f"{job.name}.tsv").exists()

    def finished_count(self) -> int:
        return sum(1 for job in self.durations if self.finished(job))

    def release(self) -> None:
        """Kills whose job has finished: a covering one is missed (its rule kind is then
        reported never killed), a floating one takes another job."""
        for kill in self.pending():
            if kill.job is not None and self.finished(kill.job):
                if kill.covering:  # another job of the same kind, if one is still to run
                    left = sorted((j for j in self.durations if j.rule == kill.job.rule
                                   and not self.finished(j)), key=lambda j: j.label)
                    if left:
                        kill.job = self.rng.choice(left)
                    else:
                        kill.done, kill.hit = True, []
                else:
                    kill.job = None

    def attempt(self) -> dict:
        """One Snakemake run; fires one planned kill (after a job kill, also the covering
        kill of the job still running, if its moment comes). Returns its record."""
        index = len(self.attempts)
        log = self.logs / f"attempt_{index:02d}.log"
        started = time.monotonic()
        if self.clean is not None:  # a clean run going on beside: what it has measured
            self.durations.update({job: seconds for job, seconds
                                   in job_durations(self.clean).items()
                                   if job in self.durations})
        with log.open("w") as out:
            process = subprocess.Popen(snakemake_cmd(*self.targets, "-j2", "--configfile", QUICK),
                                       cwd=self.repo, env=job_env(self.repo), stdout=out,
                                       stderr=subprocess.STDOUT, start_new_session=True)
        snake = psutil.Process(process.pid)
        seen: dict[Job, float] = {}
        fired: Kill | None = None
        more: list[Kill] = []  # covering kills on the job still running after a job kill
        orphans: list[psutil.Process] = []
        done_jobs, counted = self.finished_count(), started
        # after a job kill Snakemake lets the other running job finish: a covering kill
        # bound to that job may still fire (else its rule kind could go unkilled)
        while process.poll() is None and self.pending() and (fired is None
                                                             or fired.mode == "job"):
            now = time.monotonic()
            jobs = running_jobs(snake)
            for job in jobs:
                seen.setdefault(job, now)
            for job in [j for j in seen if j not in jobs]:
                del seen[job]
            if now - counted > 0.5:
                self.release()
                done_jobs, counted = self.finished_count(), now
            for kill in self.pending():  # a due floating kill takes a running job
                if kill.job is None and done_jobs >= kill.after_jobs and jobs:
                    kill.job = self.rng.choice(sorted(jobs, key=lambda j: j.label))
            for job, proc in sorted(jobs.items(), key=lambda item: item[0].label):
                kill = next((k for k in self.pending() if k.job == job
                             and (fired is None or k.covering)), None)
                if kill is None:
                    continue
                try:
                    used = cpu_seconds(proc)
                except psutil.Error:
                    continue
                if used < kill.fraction * self.durations.get(job, 5.0):
                    continue
                kill.hit = sorted(j.label for j in jobs) if kill.mode != "job" else [job.label]
                kill.after_s, kill.cpu_s, kill.attempt = round(now - seen[job], 2), \
                    round(used, 2), index
                try:
                    if kill.mode == "job":
                        proc.send_signal(signal.SIGKILL)
                    elif kill.mode == "snakemake":
                        orphans = list(jobs.values())
                        snake.send_signal(signal.SIGKILL)
                    else:
                        os.killpg(process.pid, signal.SIGKILL)
                except (psutil.Error, ProcessLookupError):
                    continue  # it ended on its own just now
                kill.done = True
                if fired is None:
                    fired = kill
                else:
                    more.append(kill)
                break
            time.sleep(POLL)
        code = process.wait()
        if fired is not None and fired.mode == "snakemake":
            psutil.wait_procs(orphans, timeout=3600)  # the orphaned jobs finish on their own
        if fired is not None and fired.mode != "job":
            subprocess.run(snakemake_cmd(*self.targets, "--unlock", "--configfile", QUICK),
                           cwd=self.repo, env=job_env(self.repo), capture_output=True,
                           check=True)
        self.release()
        text = log.read_text(errors="replace")
        failed = sorted(set(_ERROR_RULE.findall(text)))
        expected = {kill.job.snakemake_rule for kill in [fired, *more]
                    if kill is not None and kill.mode == "job"}
        unexpected = sorted(set(failed) - expected)
        if fired is None and code != 0:
            unexpected.append(f"exit {code} without a kill")
        record = {"attempt": index, "exit": code, "wall_s": round(time.monotonic() - started, 1),
                  "kill": None if fired is None else asdict(fired),
                  "more_kills": [asdict(kill) for kill in more], "failed_rules": failed,
                  "unexpected_errors": unexpected, "log": str(log)}
        self.attempts.append(record)
        return record

    def run(self, max_attempts: int) -> bool:
        """Attempts until every kill happened and one ends with exit 0 (False: gave up)."""
        while len(self.attempts) < max_attempts:
            record = self.attempt()
            kill = record["kill"]
            say(f"attempt {record['attempt']}: exit {record['exit']} after "
                f"{record['wall_s']:.0f} s" + (f"; killed {kill['mode']} "
                f"{','.join(kill['hit'])} {kill['after_s']:.1f} s in" if kill else "")
                + "".join(f"; then job {','.join(more['hit'])} {more['after_s']:.1f} s in"
                          for more in record["more_kills"])
                + (f"; UNEXPECTED errors in {record['unexpected_errors']}"
                   if record["unexpected_errors"] else ""))
            if record["exit"] == 0 and kill is None:
                for left in self.pending():  # the run ended before these: not hit
                    left.done, left.hit = True, []
                return True
        return False


def compare_results(clean: Path, faulted: Path) -> tuple[list[str], int]:
    """Differences between the two runs' results (``compare_files`` of the SLURM check) and
    between every ``metrics.json`` (per stage and merged: ``compare_metrics``, wall-clock
    keys left out); and how many files were compared."""
    from pinnpce.io import read_json

    problems, compared = compare_files(clean, faulted)
    for path in sorted((clean / "results").rglob("metrics.json")):
        other = faulted / path.relative_to(clean)
        if other.is_file():  # a missing one is already a difference of compare_files
            problems += [f"{path.relative_to(clean)}: {p}"
                         for p in compare_metrics(read_json(path), read_json(other))]
            compared += 1
    return problems, compared


def say(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] fault_campaign: {message}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=30, help="kills in all (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="RNG seed of the plan")
    parser.add_argument("--workdir", type=Path, required=True,
                        help="folder for the two repo copies, logs and campaign.json")
    parser.add_argument("--clean", type=Path, default=None,
                        help="a repo copy whose quick run finished (skips the clean run)")
    parser.add_argument("--fraction", type=float, nargs=2, default=(0.05, 0.8),
                        metavar=("LO", "HI"), help="kill moment, as a fraction of the job's "
                        "clean CPU time, on its CPU clock (default 0.05 0.8)")
    parser.add_argument("--weights", type=float, nargs=3, default=(0.7, 0.1, 0.2),
                        metavar=("JOB", "SNAKEMAKE", "GROUP"),
                        help="odds of each kill target (default 0.7 0.1 0.2)")
    parser.add_argument("--clean-running", type=int, default=None, metavar="PID",
                        help="with --clean: that copy's quick run is still going (Snakemake's "
                        "pid): the faulted run starts now beside it, its jobs from a dry run, "
                        "and the comparison waits for the clean run")
    parser.add_argument("--targets", nargs="+", default=[], metavar="FILE",
                        help="only these Snakemake targets (default: the whole quick run)")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    work = args.workdir.resolve()
    work.mkdir(parents=True, exist_ok=True)
    began = time.monotonic()

    clean = args.clean.resolve() if args.clean else work / "clean"
    clean_wall = None
    if args.clean is None and args.clean_running is not None:
        parser.error("--clean-running needs --clean")
    if args.clean is None:
        copy_repo(clean)
        say(f"clean run in {clean}")
        started = time.monotonic()
        if run_snakemake(clean, work / "clean.log", *args.targets, "-j2", "--configfile",
                         QUICK) != 0:
            say(f"the clean run failed: see {work / 'clean.log'}")
            return 1
        clean_wall = time.monotonic() - started
        say(f"clean run done in {clean_wall:.0f} s")
    faulted = copy_repo(work / "faulted", source=clean)
    if args.clean_running is None:
        durations = job_durations(clean)
    else:  # the clean run is still going: the jobs from a dry run, durations as measured
        durations = planned_jobs(faulted, args.targets)
    plan = plan_kills(durations, args.kills, rng, tuple(args.fraction), tuple(args.weights))
    rules = sorted({job.rule for job in durations})
    say(f"{len(durations)} jobs of {len(rules)} rule kinds; {len(plan)} kills planned")

    logs = work / "logs"
    logs.mkdir(exist_ok=True)
    campaign = Campaign(faulted, logs, plan, durations, rng, args.targets,
                        clean=clean if args.clean_running is not None else None)
    started = time.monotonic()
    completed = campaign.run(max_attempts=len(plan) * 3 + 10)
    faulted_wall = time.monotonic() - started
    if args.clean_running is not None:
        say(f"faulted run done in {faulted_wall:.0f} s; waiting for the clean run "
            f"(pid {args.clean_running})")
        with contextlib.suppress(psutil.NoSuchProcess):
            psutil.Process(args.clean_running).wait()
        check = subprocess.run(snakemake_cmd(*args.targets, "-n", "--configfile", QUICK),
                               cwd=clean, env=job_env(clean), capture_output=True, text=True)
        if "Nothing to be done" not in check.stdout + check.stderr:
            say(f"the clean run in {clean} did not finish")
            return 1

    done = [kill for kill in plan if kill.hit]
    # jobs a kill took down (Snakemake's main process alone kills none: its jobs finish)
    killed = [label for kill in done if kill.mode != "snakemake" for label in kill.hit]
    per_rule = Counter(label.split("/")[0] for label in killed)
    per_job = Counter(killed)
    per_mode = Counter(kill.mode for kill in done)
    unexpected = [a for a in campaign.attempts if a["unexpected_errors"]]
    problems, compared = compare_results(clean, faulted) if completed else (["not completed"], 0)
    dry = subprocess.run(snakemake_cmd(*args.targets, "-n", "--configfile", QUICK), cwd=faulted,
                         env=job_env(faulted), capture_output=True, text=True)
    nothing_left = dry.returncode == 0 and "Nothing to be done" in dry.stdout + dry.stderr
    missed_rules = sorted(set(rules) - set(per_rule))
    ok = (completed and not problems and not unexpected and nothing_left
          and len(done) >= args.kills and not missed_rules)
    report = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "seed": args.seed, "kills_planned": len(plan), "kills_done": len(done),
        "kills_per_rule": dict(sorted(per_rule.items())), "kills_per_mode": dict(per_mode),
        "kills_per_job": dict(sorted(per_job.items())),
        "rule_kinds": rules, "rule_kinds_never_killed": missed_rules,
        "attempts": len(campaign.attempts), "clean_wall_s": clean_wall,
        "faulted_wall_s": round(faulted_wall, 1), "total_wall_s": round(time.monotonic()
                                                                        - began, 1),
        "files_compared": compared, "differences": problems,
        "unexpected_errors": unexpected, "nothing_left_to_do": nothing_left, "ok": ok,
        "kills": [asdict(kill) for kill in plan], "attempt_records": campaign.attempts,
        "load": os.getloadavg(),
    }
    (work / "campaign.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
    say(f"{len(done)} kills over {len(campaign.attempts)} attempts, faulted run "
        f"{faulted_wall:.0f} s; per rule {dict(sorted(per_rule.items()))}; per mode "
        f"{dict(per_mode)}")
    say(f"never killed: {missed_rules or 'none'}; unexpected errors: {len(unexpected)}; "
        f"nothing left to do: {nothing_left}; {compared} files compared, "
        f"{len(problems)} differences" + "".join(f"\n  {p}" for p in problems[:30]))
    say(("PASS" if ok else "FAIL") + f" (report {work / 'campaign.json'})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
