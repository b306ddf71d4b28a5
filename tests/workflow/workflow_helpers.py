"""Shared by tests/workflow and tests/reliability: run Snakemake in a throw-away copy of the repo.

Every workflow test works in a copy (``copy_repo``) so it never touches the
developer's ``results/`` or ``.snakemake/``; Snakemake is the one installed
beside the running interpreter, with one thread per job.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import yaml

from pinnpce.stages.figures import FIGURES, figure_applies

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
QUICK = "config/quick.yaml"
#: What an ablation run may write outside its results/runs/<run>/ folder: the cross-run
#: comparison table (rule ``ablations``) with its log and benchmark.
CROSS_RUN_FILES = ("results/tables/ablations.", "results/logs/ablations/",
                   "results/benchmarks/ablations/")
CASES: list[str] = yaml.safe_load((REPO / QUICK).read_text())["cases"]
SECTIONS_DIR = REPO / "workflow" / "schemas" / "sections"

#: Folders never copied (build products, caches, previous results).
_SKIP_PARTS = {".git", ".venv", ".snakemake", "results", "__pycache__", ".pytest_cache",
               ".ruff_cache", ".hypothesis", "benchmarks"}


def repo_files() -> list[Path]:
    """Tracked and untracked-but-not-ignored files of the repo (relative paths)."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "-co", "--exclude-standard"], cwd=REPO, check=True,
            capture_output=True, text=True).stdout.splitlines()
        files = [Path(line) for line in listed if line]
    except (OSError, subprocess.CalledProcessError):
        files = [p.relative_to(REPO) for p in REPO.rglob("*") if p.is_file()]
    return [f for f in files
            if not (set(f.parts) & _SKIP_PARTS) and (REPO / f).is_file()]


def copy_repo(dest: Path, source: Path | None = None) -> Path:
    """Copy the workflow, sources and configs into ``dest`` (created); returns ``dest``.

    ``source``: another copy to clone instead of the repo (its results and Snakemake
    state left out), so two runs see the very same files.
    """
    if source is not None:
        shutil.copytree(source, dest, ignore=shutil.ignore_patterns(*_SKIP_PARTS))
        return dest
    dest.mkdir(parents=True, exist_ok=True)
    for rel in repo_files():
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, target)
    return dest


def job_env(repo: Path | None = None) -> dict[str, str]:
    """The environment jobs run in: this venv first on PATH, one BLAS/torch thread.

    With ``repo``, its ``src/`` comes first on PYTHONPATH, so Snakemake and every job
    import the copy's package, not the editable install of the working tree (which
    may change while a long test runs).
    """
    env = dict(os.environ)
    if repo is not None:
        env["PYTHONPATH"] = os.pathsep.join(
            [str(Path(repo).resolve() / "src"), *filter(None, [env.get("PYTHONPATH")])])
    env["PATH"] = str(BIN) + os.pathsep + env.get("PATH", "")
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env[name] = "1"
    env.pop("SNAKEMAKE_PROFILE", None)
    env["PYTHONHASHSEED"] = "0"
    return env


def snakemake(workdir: Path, *args: str, timeout: float = 600,
              check: bool = False) -> subprocess.CompletedProcess[str]:
    """``snakemake <args>`` in ``workdir``; stdout and stderr captured as text."""
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", *args], cwd=workdir, env=job_env(workdir),
        capture_output=True, text=True, timeout=timeout)
    if check and result.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(args)} failed ({result.returncode}):\n"
            f"{result.stdout[-6000:]}\n{result.stderr[-6000:]}")
    return result


def snakemake_background(workdir: Path, *args: str, log: Path) -> subprocess.Popen:
    """``snakemake <args>`` in ``workdir``, started and not waited for (output to ``log``);
    :func:`wait_for_snakemake` collects it."""
    with open(log, "w") as out:
        return subprocess.Popen([sys.executable, "-m", "snakemake", *args], cwd=workdir,
                                env=job_env(workdir), stdout=out, stderr=subprocess.STDOUT)


def wait_for_snakemake(process: subprocess.Popen, log: Path, what: str,
                       timeout: float = 1200) -> None:
    """Wait for a :func:`snakemake_background` run; an AssertionError with the log's tail
    if it fails or runs past ``timeout`` seconds (then it is killed)."""
    try:
        code = process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
        raise AssertionError(f"{what}: snakemake ran past {timeout:.0f} s") from None
    assert code == 0, f"{what}: snakemake failed ({code}):\n{log.read_text()[-6000:]}"


_JOB_START = re.compile(r"^(?:local)?rule (\S+):$")
_CASE = re.compile(r"^\s+wildcards: .*\bcase=([A-Za-z0-9_]+)")
_FILES = re.compile(r"^\s+(output|benchmark|log): (.*)$")


def dry_run(workdir: Path, *args: str) -> list[tuple[str, str | None]]:
    """The jobs ``snakemake -n`` would run, as (rule, case or None) pairs."""
    result = snakemake(workdir, "-n", *args, check=True, timeout=300)
    return parse_jobs(result.stdout + result.stderr)


def parse_jobs(text: str) -> list[tuple[str, str | None]]:
    """(rule, case) of every job block in Snakemake's dry-run listing."""
    jobs: list[tuple[str, str | None]] = []
    for line in text.splitlines():
        start = _JOB_START.match(line)
        if start:
            jobs.append((start.group(1), None))
            continue
        case = _CASE.match(line)
        if case and jobs and jobs[-1][1] is None:
            jobs[-1] = (jobs[-1][0], case.group(1))
    return jobs


def job_files(text: str) -> list[str]:
    """Every output, benchmark and log path of the jobs in a dry-run listing."""
    files: list[str] = []
    for line in text.splitlines():
        match = _FILES.match(line)
        if match:
            files += [part.strip() for part in match.group(2).split(",") if part.strip()]
    return sorted(set(files))


def rule_counts(jobs: list[tuple[str, str | None]]) -> Counter[str]:
    """How many jobs of each rule."""
    return Counter(rule for rule, _ in jobs)


def edit_config(path: Path, case: str | None, section: str, key: str, value: object) -> None:
    """Set ``config[case][section][key] = value`` (``case=None``: top level ``section``)."""
    data = yaml.safe_load(path.read_text()) or {}
    if case is None:
        data[section] = value
    else:
        data.setdefault(case, {}).setdefault(section, {})
        if data[case][section] is None:
            data[case][section] = {}
        data[case][section][key] = value
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def figure_jobs(touched: set[tuple[str, str]], config: dict | None = None
                ) -> set[tuple[str, None]]:
    """Figure jobs that read an artifact of one of the (case, stage) pairs in ``touched``
    in the run of ``config`` (default: the quick config): figures of a stage a case does
    not run have no job, nor have multi-parameter figures of a case with M = 1 or
    single-parameter ones of a case with M > 1 (``figure_applies``)."""
    from pinnpce.config import applicable_stages, multi_xi_cases
    from pinnpce.pdes import CASES as PDE_CASES

    config = quick_config() if config is None else config
    runs = applicable_stages(config, dict(PDE_CASES))
    multi = multi_xi_cases(config, dict(PDE_CASES))
    return {(f"figure_{name}", None) for name, needs in FIGURES.items()
            if all(case in CASES for case, _ in needs) and figure_applies(name, runs, multi)
            and any(tuple(need) in touched for need in needs)}


def case_runs() -> dict[str, tuple[str, ...]]:
    """The per-case stages each case of the quick config runs (the stage registry's
    ``applies_to``, :func:`pinnpce.config.applicable_stages`)."""
    from pinnpce.config import applicable_stages
    from pinnpce.pdes import CASES as PDE_CASES

    return applicable_stages(quick_config(), dict(PDE_CASES))


def quick_config() -> dict:
    """config/quick.yaml merged over config/config.yaml, defaults filled (as Snakemake sees it)."""
    from pinnpce.config import load_config
    from pinnpce.pdes import CASES as PDE_CASES

    return load_config([REPO / "config" / "config.yaml", REPO / QUICK],
                       known_cases=dict(PDE_CASES))


def bumped_setting(case: str, section: str) -> tuple[str, object]:
    """A numeric key of ``section``'s schema and a valid value different from the quick one."""
    path = SECTIONS_DIR / f"{section}.schema.yaml"
    assert path.is_file(), f"{path} does not exist: the {section} stage owner writes it"
    schema = yaml.safe_load(path.read_text())
    current = quick_config()[case][section]
    for key, spec in (schema.get("properties") or {}).items():
        kind, default = spec.get("type"), current.get(key, spec.get("default"))
        if kind not in ("integer", "number") or isinstance(default, bool) \
                or not isinstance(default, int | float):
            continue
        new = default + 1 if kind == "integer" else default * 1.25 + 0.01
        upper = spec.get("maximum", spec.get("exclusiveMaximum"))
        if upper is not None and new >= upper:
            new = default - 1 if kind == "integer" else default * 0.8
        lower = spec.get("minimum", spec.get("exclusiveMinimum"))
        if lower is not None and new <= lower:
            continue
        if key in ("delta",) or key.endswith("_delta"):
            continue
        return key, new
    raise AssertionError(f"{path}: no numeric key with a default to edit")


_QUICK_RUN: dict[str, object] = {}


def shared_quick_run(timeout: float = 3600
                     ) -> tuple[Path, float | None, subprocess.CompletedProcess[str]]:
    """One full quick run per test session (the end-to-end and determinism tests share it).

    Returns the repo copy, the run's wall time in seconds and Snakemake's result.
    With ``PINNPCE_E2E_REUSE=<dir>`` (a repo copy of an earlier run, for developers),
    that run is completed in place instead and the wall time is ``None``;
    ``PINNPCE_E2E_KEEP=1`` keeps the copy (in the temp folder) after the session.
    """
    if "repo" not in _QUICK_RUN:
        import atexit
        import tempfile
        import time

        reuse = os.environ.get("PINNPCE_E2E_REUSE")
        if reuse:
            repo = Path(reuse)
            result = snakemake(repo, "-j2", "--configfile", QUICK, timeout=timeout)
            _QUICK_RUN.update(repo=repo, elapsed=None, result=result)
            return repo, None, result
        root = Path(tempfile.mkdtemp(prefix="pinnpce_quick_run_"))
        if not os.environ.get("PINNPCE_E2E_KEEP"):  # keep it to reuse (PINNPCE_E2E_REUSE)
            atexit.register(shutil.rmtree, root, True)
        repo = copy_repo(root / "repo")
        started = time.perf_counter()
        result = snakemake(repo, "-j2", "--configfile", QUICK, timeout=timeout)
        _QUICK_RUN.update(repo=repo, elapsed=time.perf_counter() - started, result=result)
    return _QUICK_RUN["repo"], _QUICK_RUN["elapsed"], _QUICK_RUN["result"]  # type: ignore[return-value]
