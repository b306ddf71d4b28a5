"""Every path of every job, from the stage registry, and the check of a job's named paths.

* :func:`artifact_paths`: the one helper that names files (docs/ARCHITECTURE.md artifact
  contract); the Snakemake rules and the standalone CLI both call it.
* :func:`conditional_inputs`: the inputs a stage reads only under some settings.
* :func:`check_stage_paths`: unknown or missing ``--input``/``--output`` names of a job,
  one line each (``pinnpce run`` and every per-case stage call it).

``<results>`` is the run's root (:func:`pinnpce.config.runs.run_root`: ``results`` for the
paper run, ``results/runs/<run>`` for another); a run's shared inputs come from the base
run's root (``roots``). Layout: ``<results>/<case>/<folder>/<file>`` for per-case
stages (the spec's ``folder`` and ``outputs`` plus ``metrics.json``),
``<results>/figures/<name>.{pdf,png}``, ``<results>/tables/<file>``; logs in
``<results>/logs/<rule>/<case|figure|all>.log``, Snakemake benchmarks in
``<results>/benchmarks/<rule>/<case|figure|all>.tsv`` (what pinnpce.reporting reads).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pinnpce.config.errors import ConfigError, StagePathError
from pinnpce.config.params import stage_params
from pinnpce.config.registry import CASE_STAGES, STAGE_SPECS, StageSpec, stage_spec

__all__ = ["artifact_paths", "check_stage_paths", "conditional_inputs", "stage_files"]


def stage_files(case: str, stage: str, root: str | Path) -> dict[str, Path]:
    """Output name -> path of one per-case stage's job (``metrics`` included)."""
    spec = stage_spec(stage)
    base = Path(root) / case / spec.folder
    return {name: base / file for name, file in spec.output_files.items()}


def _job_log_paths(spec: StageSpec, root: Path, job: str) -> dict[str, Path]:
    return {"log": root / "logs" / spec.rule / f"{job}.log",
            "benchmark": root / "benchmarks" / spec.rule / f"{job}.tsv"}


Roots = Mapping[tuple[str, str], "str | Path"]


def _root_of(roots: Roots | None, default: Path, case: str, stage: str) -> Path:
    """The results root of ``(case, stage)``'s artifacts: ``roots`` (a run's shared
    stages, :func:`pinnpce.config.runs.stage_roots`) or ``default``."""
    return Path(roots[(case, stage)]) if roots and (case, stage) in roots else default


def _stages_of(case_stages: Mapping[str, Sequence[str]] | None, case: str) -> Sequence[str]:
    """The per-case stages ``case`` runs: its ``case_stages`` entry, else every one."""
    if case_stages is None or case not in case_stages:
        return CASE_STAGES
    return [stage for stage in CASE_STAGES if stage in case_stages[case]]


def conditional_inputs(config: Mapping[str, Any], case: str | None, stage: str,
                       results: str | Path = "results", *,
                       roots: Roots | None = None) -> dict[str, Path]:
    """Inputs a per-case stage reads only under some settings (its spec's ``conditional``).

    * ``smpc``: ``budget`` = ``<results>/<case>/validation/validation.h5`` when the case's
      ``smpc.chance.epsilon_p`` is ``budget`` (ε_P is then read from the error budget), so
      that Snakemake runs ``validate`` first and reruns ``smpc`` when it changes.

    The Snakemake rules and the standalone CLI both add these to :func:`artifact_paths`.
    """
    spec = STAGE_SPECS.get(stage)
    if spec is None or not spec.conditional or case is None:
        return {}
    params = stage_params(config, case, stage)
    return {extra.name: stage_files(case, extra.source.stage,
                                    _root_of(roots, Path(results), case, extra.source.stage)
                                    )[extra.source.output]
            for extra in spec.conditional if extra.applies(params)}


def _tables_paths(spec: StageSpec, root: Path, cases: Sequence[str],
                  paper_values: str | Path | None, roots: Roots | None,
                  case_stages: Mapping[str, Sequence[str]] | None) -> dict[str, Any]:
    """:func:`artifact_paths` of the ``tables`` job: every case's metrics and benchmarks."""
    inputs: dict[str, Path] = {}
    for name in cases:
        for src in _stages_of(case_stages, name):
            src_root = _root_of(roots, root, name, src)
            inputs[f"{name}_{src}_metrics"] = stage_files(name, src, src_root)["metrics"]
            inputs[f"{name}_{src}_benchmark"] = (
                src_root / "benchmarks" / STAGE_SPECS[src].rule / f"{name}.tsv")
    if paper_values is not None:
        inputs["paper_values"] = Path(paper_values)
    return {"inputs": inputs,
            "outputs": {key: root / spec.folder / file for key, file in spec.outputs.items()},
            **_job_log_paths(spec, root, "all")}


def _figures_paths(spec: StageSpec, root: Path, figure: str | None,
                   figure_inputs: Sequence[tuple[str, str]], roots: Roots | None
                   ) -> dict[str, Any]:
    """:func:`artifact_paths` of one ``figures`` job: the artifacts the figure draws."""
    if not figure:
        raise ConfigError(["stage 'figures' needs a figure name"])
    inputs = {}
    for name, src in figure_inputs:
        for out, path in stage_files(name, src, _root_of(roots, root, name, src)).items():
            if out != "metrics":
                inputs[f"{name}_{src}_{out}"] = path
    return {"inputs": inputs,
            "outputs": {key: root / spec.folder / file.format(figure=figure)
                        for key, file in spec.outputs.items()},
            **_job_log_paths(spec, root, figure)}


def artifact_paths(
    case: str | None,
    stage: str,
    results: str | Path = "results",
    *,
    cases: Sequence[str] = (),
    figure: str | None = None,
    figure_inputs: Sequence[tuple[str, str]] = (),
    paper_values: str | Path | None = None,
    roots: Roots | None = None,
    case_stages: Mapping[str, Sequence[str]] | None = None,
) -> dict[str, Any]:
    """Every path of one job: ``{"inputs": {...}, "outputs": {...}, "log": p, "benchmark": p}``.

    Args:
        case: the case wildcard (``None`` for ``figures``/``tables``).
        stage: a stage of :data:`~pinnpce.config.registry.STAGE_SPECS`.
        results: the results folder.
        cases: for ``tables``: the cases whose metrics and benchmarks are merged.
        figure: for ``figures``: the figure name (``results/figures/<name>.{pdf,png}``).
        figure_inputs: for ``figures``: ``(case, stage)`` pairs whose artifacts the
            figure reads (``pinnpce.stages.figures.FIGURES``); inputs are named
            ``<case>_<stage>_<output name>`` (e.g. ``burgers_project_fields``).
        paper_values: for ``tables``: the paper-values file (an input, so an edit reruns).
        roots: ``(case, stage) -> root`` of the inputs that another run's root holds (a
            run's shared stages, :func:`pinnpce.config.runs.stage_roots`); the outputs,
            log and benchmark are always under ``results`` (the job's own run root).
        case_stages: for ``tables``: ``case -> the stages it runs``
            (:func:`pinnpce.config.applicable_stages`); a case's stage left out there has no
            metrics input (default: every per-case stage).

    Layout: module docstring. The conditional inputs (:func:`conditional_inputs`) are not
    included (they depend on the config).
    """
    root = Path(results)
    spec = stage_spec(stage)
    if spec.per_case:
        if not case:
            raise ConfigError([f"stage {stage!r} needs --case"])
        inputs = {name: stage_files(case, up.stage, _root_of(roots, root, case, up.stage)
                                    )[up.output]
                  for name, up in spec.inputs.items()}
        return {"inputs": inputs, "outputs": stage_files(case, stage, root),
                **_job_log_paths(spec, root, case)}
    if stage == "tables":
        return _tables_paths(spec, root, cases, paper_values, roots, case_stages)
    if stage == "figures":
        return _figures_paths(spec, root, figure, figure_inputs, roots)
    raise ConfigError([f"stage {stage!r}: a whole-run stage without a path layout in "
                       "pinnpce.config.paths.artifact_paths"])


def _unknown(kind: str, names: Iterable[str], allowed: Sequence[str], stage: str) -> list[str]:
    problems = []
    for name in names:
        close = difflib.get_close_matches(name, list(allowed), n=1)
        problems.append(f"unknown {kind} {name!r}"
                        + (f" (did you mean {close[0]!r}?)" if close else "")
                        + f"; {stage} takes {', '.join(allowed) or 'none'}")
    return problems


def _per_case_input_problems(spec: StageSpec, stage: str, inputs: Mapping[str, Any],
                             params: Mapping[str, Any] | None) -> list[str]:
    """Unknown and missing ``--input`` names of a per-case stage (:func:`check_stage_paths`)."""
    given_in = list(inputs)
    allowed = list(spec.input_names)
    problems = _unknown("--input", [n for n in given_in if n not in allowed], allowed, stage)
    required = dict(spec.inputs)
    if params is not None:
        required |= {c.name: c.source for c in spec.conditional if c.applies(params)}
    for name, up in required.items():
        if name not in inputs:
            file = STAGE_SPECS[up.stage]
            problems.append(
                f"missing --input {name} (results/<case>/{file.folder}/"
                f"{file.output_files[up.output]}, from stage {up.stage})")
    return problems


def _figures_input_problems(inputs: Mapping[str, Any],
                            figure_inputs: Sequence[tuple[str, str]] | None) -> list[str]:
    """Unknown and missing ``--input`` names of a ``figures`` job (:func:`check_stage_paths`)."""
    given_in = list(inputs)
    if figure_inputs is not None:
        expected = list(artifact_paths(None, "figures", figure="f",
                                       figure_inputs=figure_inputs)["inputs"])
        problems = _unknown("--input", [n for n in given_in if n not in expected],
                            expected, "figures")
        return problems + [f"missing --input {n} (the figure draws it)"
                           for n in expected if n not in inputs]
    endings = [f"_{s}_{o}" for s in CASE_STAGES for o in STAGE_SPECS[s].outputs]
    return [f"unknown --input {n!r}; figures take <case>_<stage>_<output> "
            f"(<stage>_<output> one of {', '.join(e[1:] for e in endings)})"
            for n in given_in if not any(n.endswith(e) for e in endings)]


def _tables_input_problems(inputs: Mapping[str, Any], cases: Sequence[str] | None,
                           case_stages: Mapping[str, Sequence[str]] | None) -> list[str]:
    """Unknown and missing ``--input`` names of the ``tables`` job (:func:`check_stage_paths`)."""
    endings = [f"_{s}_{kind}" for s in CASE_STAGES for kind in ("metrics", "benchmark")]
    problems = [f"unknown --input {n!r}; tables take paper_values and "
                f"<case>_<stage>_metrics / <case>_<stage>_benchmark"
                for n in inputs
                if n != "paper_values" and not any(n.endswith(e) for e in endings)]
    for name in cases or ():
        problems += [f"missing --input {name}_{s}_metrics (results/{name}/"
                     f"{STAGE_SPECS[s].folder}/metrics.json)"
                     for s in _stages_of(case_stages, name)
                     if f"{name}_{s}_metrics" not in inputs]
    return problems


def check_stage_paths(stage: str, inputs: Mapping[str, Any], outputs: Mapping[str, Any], *,
                      params: Mapping[str, Any] | None = None,
                      figure_inputs: Sequence[tuple[str, str]] | None = None,
                      cases: Sequence[str] | None = None,
                      case_stages: Mapping[str, Sequence[str]] | None = None) -> None:
    """Refuse input/output names the stage's spec does not declare, and missing ones.

    Per-case stages: the inputs are the spec's ``inputs`` (all required) and its
    conditional inputs (required when ``params`` are given and the condition holds);
    the outputs are exactly ``output_files``. ``figures``: outputs ``pdf``, ``png``;
    inputs ``<case>_<stage>_<output>`` (with ``figure_inputs``, exactly those of
    :func:`artifact_paths`). ``tables``: the spec's outputs; inputs
    ``<case>_<stage>_metrics`` (with ``cases``, required for each stage of the case's
    ``case_stages`` entry, default every per-case stage), ``<case>_<stage>_benchmark``
    (optional) and ``paper_values``.

    Raises:
        StagePathError: every problem, one line (``unknown --input 'modle' (did you mean
            'model'?) ...; missing --input reference (results/<case>/reference/reference.h5,
            from stage reference)``).
    """
    spec = stage_spec(stage)
    problems: list[str] = []
    given_out = list(outputs)
    if spec.per_case:
        problems += _per_case_input_problems(spec, stage, inputs, params)
    elif stage == "figures":
        problems += _figures_input_problems(inputs, figure_inputs)
    else:  # tables
        problems += _tables_input_problems(inputs, cases, case_stages)
    expected_out = list(spec.output_files)
    problems += _unknown("--output", [n for n in given_out if n not in expected_out],
                         expected_out, stage)
    problems += [f"missing --output {n}" for n in expected_out if n not in outputs]
    if problems:
        raise StagePathError(stage, problems)
