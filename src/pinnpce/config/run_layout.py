"""The layout of one run: its root, its base run and where each job's artifacts are.

:func:`run_layout` is what the Snakefile (``workflow/rules/common.smk``) and the standalone
CLI (``pinnpce <stage> --config ...``) both call, so a job writes to the same path however
it is started (rules: :mod:`pinnpce.config.runs`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pinnpce.config.errors import ConfigError
from pinnpce.config.loading import merge_configs
from pinnpce.config.runs import (
    PAPER_RUN,
    figure_shared,
    overlay_problems,
    run_of,
    run_root,
    split_run_files,
    stage_roots,
)
from pinnpce.config.validation import validate_config

__all__ = ["RunLayout", "run_layout"]


@dataclass(frozen=True)
class RunLayout:
    """Where the jobs of one run read and write.

    Attributes:
        run: the run name (``config["run"]``).
        root: the run's results root (``results`` or ``results/runs/<run>``).
        base_root: the base run's root (``root`` itself for the paper run).
        base: the base run's validated config (``None`` for the paper run).
        roots: ``(case, stage) -> root`` of every per-case job (:func:`stage_roots`).
        results: the folder of all runs (``results``).
    """

    run: str
    root: Path
    base_root: Path
    base: Mapping[str, Any] | None
    roots: Mapping[tuple[str, str], Path]
    results: Path

    def input_roots(self, job_root: str | Path) -> Mapping[tuple[str, str], Path] | None:
        """The ``roots`` argument of :func:`pinnpce.config.artifact_paths` for a job whose
        outputs are under ``job_root``: the run's roots for a job of the run, ``None`` (all
        inputs in the job's root) for a shared job, whose upstream is shared too."""
        return self.roots if Path(job_root) == self.root else None

    def figure_root(self, config: Mapping[str, Any], figure: str,
                    needs: Sequence[tuple[str, str]]) -> Path:
        """The base run's root for a shared figure (:func:`figure_shared`), else the run's."""
        shared = figure_shared(config, self.base, self.roots, figure, needs, self.results)
        return self.base_root if shared else self.root


def run_layout(config: Mapping[str, Any], files: Sequence[tuple[str | Path, Mapping[str, Any]]],
               *, known_cases: Iterable[str] | Mapping[str, Any] | None = None,
               schema_path: str | Path | None = None,
               results: str | Path = "results") -> RunLayout:
    """The layout of the run of ``config`` (validated), made from the loaded config files
    ``files`` (``(path, mapping)`` in merge order).

    Raises:
        ConfigError: an ablation file without ``run:``; a base run config that does not
            validate (named as the base run's).
    """
    problems = overlay_problems(files)
    if problems:
        raise ConfigError(problems)
    run = run_of(config)
    base = None
    if run != PAPER_RUN:
        merged: dict[str, Any] = {}
        for data in split_run_files(files)[0]:
            merged = merge_configs(merged, data)
        try:
            base = validate_config(merged, known_cases=known_cases, schema_path=schema_path)
        except ConfigError as err:
            raise ConfigError(err.problems, source=f"the base run of run {run!r}") from None
    root = run_root(run, results)
    base_root = run_root(run_of(base), results) if base is not None else root
    return RunLayout(run=run, root=root, base_root=base_root, base=base,
                     roots=stage_roots(config, base, results), results=Path(results))
