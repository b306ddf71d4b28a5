"""Runs: the paper run and the ablations beside it, each under its own results root.

A run is named by the top-level key ``run`` (default ``paper``, :data:`PAPER_RUN`):

* the paper run keeps the historical layout, root ``results/`` (``make reproduce``, every
  document and every test path stays valid);
* any other run ``<name>`` writes under ``results/runs/<name>/`` (:func:`run_root`), with
  the same layout below it (``<root>/<case>/<folder>/...``, ``<root>/tables/``, logs,
  benchmarks).

Sharing (:func:`stage_roots`): a per-case stage of a run whose params
(:func:`pinnpce.config.stage_params`, compared as canonical JSON) equal those of the base
run, and whose upstream stages (inputs and applicable conditional inputs, transitively)
are all shared, is not recomputed: its path is the base run's artifact. The decision is
taken once, when the DAG is built, from the two configs alone. A figure is shared when its
params are equal and every artifact it draws is shared; ``tables`` and ``provenance``
always belong to the run.

The base run's config (:func:`split_run_files`) is the merge of the config files that do
not name a run of their own (no ``run:`` key, or ``run: paper``); the files that do are
the run's overlays (``config/ablations/*.yaml``). An overlay under ``config/ablations/``
without ``run:`` is a config error (:func:`overlay_problems`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pinnpce.config.params import params_json, stage_params
from pinnpce.config.registry import CASE_STAGES, STAGE_SPECS

__all__ = [
    "ABLATIONS_DIR",
    "PAPER_RUN",
    "RUNS_DIR",
    "RUN_KEY",
    "figure_shared",
    "overlay_problems",
    "run_name_problems",
    "run_of",
    "run_root",
    "split_run_files",
    "stage_roots",
]

#: The top-level config key naming the run.
RUN_KEY = "run"
#: The run name of the paper's configuration (results root ``results/``).
PAPER_RUN = "paper"
#: Other runs live in ``<results>/runs/<name>/``.
RUNS_DIR = "runs"
#: Config files under this folder are run overlays and must name their run.
ABLATIONS_DIR = "ablations"
#: A safe run name: a letter or digit, then letters, digits, ``_``, ``-`` (at most 64).
_RUN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")


def run_name_problems(config: Mapping[str, Any]) -> list[tuple[str, str]]:
    """``run`` that is not a safe folder name (a path separator, ``..``, spaces, ...)."""
    if RUN_KEY not in config:
        return []
    name = config[RUN_KEY]
    if isinstance(name, str) and _RUN_NAME.match(name):
        return []
    return [(RUN_KEY, (
        f"{RUN_KEY}: {name!r} is not a valid run name (it becomes the folder "
        f"results/{RUNS_DIR}/<run>/); use letters, digits, '_' and '-' only, starting with "
        "a letter or digit, at most 64 characters (no '/', '..' or spaces), e.g. "
        "run: bc_penalty"))]


def run_of(config: Mapping[str, Any]) -> str:
    """The run name of a config (``paper`` when it names none)."""
    return str(config.get(RUN_KEY, PAPER_RUN))


def run_root(run: str, results: str | Path = "results") -> Path:
    """The results root of a run: ``results`` for the paper, else ``results/runs/<run>``."""
    return Path(results) if run == PAPER_RUN else Path(results) / RUNS_DIR / run


def overlay_problems(files: Iterable[tuple[str | Path, Mapping[str, Any]]]) -> list[str]:
    """A config file under ``config/ablations/`` that names no run (one line each)."""
    problems = []
    for path, data in files:
        if Path(path).parent.name == ABLATIONS_DIR and RUN_KEY not in (data or {}):
            problems.append(
                f"{path}: an ablation file must name its run (results/{RUNS_DIR}/<run>/); "
                f"add the line 'run: {Path(path).stem}'")
    return problems


def split_run_files(files: Sequence[tuple[str | Path, Mapping[str, Any]]]
                    ) -> tuple[list[Mapping[str, Any]], list[Mapping[str, Any]]]:
    """``(base, overlays)``: the loaded config files that name no run other than the paper's
    (the base run's config, merged in order) and those that do (the run's overlays)."""
    base, overlays = [], []
    for _, data in files:
        data = data or {}
        (overlays if run_of(data) != PAPER_RUN else base).append(data)
    return base, overlays


def _upstream(config: Mapping[str, Any], case: str, stage: str) -> list[str]:
    """The per-case stages whose outputs a stage reads under ``config`` (conditional too)."""
    spec = STAGE_SPECS[stage]
    params = stage_params(config, case, stage)
    return [up.stage for up in spec.inputs.values()] + [
        extra.source.stage for extra in spec.conditional if extra.applies(params)]


def stage_roots(config: Mapping[str, Any], base: Mapping[str, Any] | None,
                results: str | Path = "results") -> dict[tuple[str, str], Path]:
    """``(case, stage) -> results root`` of every per-case job of the run of ``config``.

    ``base`` is the base run's validated config (``None``: nothing is shared). A stage is
    shared (the base run's root) when the case is one of the base run's cases, the
    stage's canonical params JSON is the same under both configs, the conditional inputs
    that apply are the same, and every upstream stage is shared; otherwise it is the
    run's own root (:func:`run_root`). For the paper run every root is ``results``.
    """
    own = run_root(run_of(config), results)
    base_root = run_root(run_of(base), results) if base is not None else own
    roots: dict[tuple[str, str], Path] = {}
    base_cases = set(base.get("cases", [])) if base is not None else set()
    for case in config.get("cases", []):
        for stage in CASE_STAGES:  # pipeline order: upstream decided first
            shared = (
                base is not None and case in base_cases and case in base
                and params_json(stage_params(config, case, stage))
                == params_json(stage_params(base, case, stage))
                and _upstream(config, case, stage) == _upstream(base, case, stage)
                and all(roots[(case, up)] == base_root
                        for up in _upstream(config, case, stage)))
            roots[(case, stage)] = base_root if shared else own
    return roots


def figure_shared(config: Mapping[str, Any], base: Mapping[str, Any] | None,
                  roots: Mapping[tuple[str, str], Path], figure: str,
                  needs: Sequence[tuple[str, str]], results: str | Path = "results") -> bool:
    """A figure of the run is the base run's (same params, every drawn artifact shared)."""
    if base is None or run_of(config) == run_of(base):
        return base is not None
    base_root = run_root(run_of(base), results)
    if any(case not in base.get("cases", []) or Path(roots[(case, stage)]) != base_root
           for case, stage in needs):
        return False
    mine = stage_params(config, None, "figures", figure=figure, figure_needs=needs)
    theirs = stage_params(base, None, "figures", figure=figure, figure_needs=needs)
    return params_json(mine) == params_json(theirs)
