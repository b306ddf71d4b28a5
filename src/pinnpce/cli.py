"""The ``pinnpce`` command: what every Snakemake rule calls, and the same stages without Snakemake.

Usage::

    pinnpce run <stage> --case C --params JSON --input name=path ... --output name=path ...
                [--threads N] [--log F] [--debug]          # what the rules call
    pinnpce <stage> --case C [--config config/config.yaml ...] [--results results]
                [--figure NAME] [--threads N] [--log F]     # standalone: params and paths
                                                           # from the config
    pinnpce validate-config FILE [FILE ...]                # every bad key on one line
    pinnpce config-docs [--update config/README.md]        # the key reference, from schemas
    pinnpce docs [--update F ...] [--check F ...]          # every generated doc part
                                                           # (config/README.md, docs/INTERFACES.md)
    pinnpce provenance --md F --csv F FILE [FILE ...]      # where each file came from

A stage error (bad config, missing artifact, PCE input error, training
divergence, ...) is printed as ONE line ``pinnpce <stage> <case>: <Error>: <message>``
and the exit status is 1; the traceback goes to the ``--log`` file, and to the
terminal with ``--debug``. Usage errors exit with status 2, among them ``--input`` /
``--output`` names the stage's registry spec does not declare or lacks
(:func:`pinnpce.config.check_stage_paths`).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pinnpce.config import (
    STAGES,
    ConfigError,
    StagePathError,
    applicable_stages,
    artifact_paths,
    check_stage_paths,
    conditional_inputs,
    load_config,
    load_yaml,
    multi_xi_cases,
    run_layout,
    stage_params,
    stage_spec,
    xi_stage_reason,
)
from pinnpce.config.keys import SECTIONS
from pinnpce.progress import format_seconds

__all__ = ["main", "build_parser", "summary_line"]

LOGGER = logging.getLogger("pinnpce")

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class UsageError(ValueError):
    """A malformed command line value (``--input`` without ``=``, bad ``--params`` JSON)."""


def _named_paths(items: Sequence[str] | None, option: str) -> dict[str, Path]:
    paths: dict[str, Path] = {}
    for item in items or ():
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise UsageError(f"{option} expects name=path, got {item!r}")
        if name in paths:
            raise UsageError(f"{option} {name!r} given twice")
        paths[name] = Path(path)
    return paths


def _parse_params(text: str) -> dict[str, Any]:
    try:
        params = json.loads(text)
    except json.JSONDecodeError as err:
        raise UsageError(f"--params is not valid JSON ({err.msg} at column {err.colno})") from None
    if not isinstance(params, dict):
        raise UsageError(f"--params must be a JSON object, got {type(params).__name__}")
    # a case sub-section (pde, grid, smpc, ...) is an object: the stages read its keys
    for key in SECTIONS:
        if params.get(key) is not None and not isinstance(params[key], dict):
            raise UsageError(f"--params: {key} must be a JSON object (the {key} section), "
                             f"got {type(params[key]).__name__} {json.dumps(params[key])[:40]}")
    return params


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--threads", type=int, default=1, help="CPU threads (default 1)")
    parser.add_argument("--log", type=Path, default=None, help="also log to this file")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")


def _add_tool_commands(commands: Any) -> None:
    """The sub-commands besides the stages: validate-config, config-docs, docs, provenance,
    ablations (``commands`` the parser's sub-parser action)."""
    check = commands.add_parser("validate-config", help="validate config file(s), merged "
                                                        "left to right over config/config.yaml")
    check.add_argument("files", nargs="+", type=Path)
    check.add_argument("--debug", action="store_true")

    docs = commands.add_parser("config-docs", help="print the config key reference "
                                                   "generated from the schemas")
    docs.add_argument("--update", type=Path, default=None, metavar="README",
                      help="rewrite the generated part of this file (config/README.md)")

    generated = commands.add_parser("docs", help="regenerate the generated parts of the docs "
                                                 "(config key reference, stage tables)")
    generated.add_argument("--update", type=Path, nargs="+", default=[], metavar="FILE",
                           help="rewrite the generated parts of these files, e.g. "
                                "config/README.md docs/INTERFACES.md")
    generated.add_argument("--check", type=Path, nargs="+", default=[], metavar="FILE",
                           help="exit 1 when a generated part of these files is stale")

    prov = commands.add_parser("provenance", help="tabulate the provenance record of each "
                                                  "file (results/tables/provenance.*)")
    prov.add_argument("files", nargs="+", type=Path)
    prov.add_argument("--md", type=Path, required=True, help="Markdown table to write")
    prov.add_argument("--csv", type=Path, required=True, help="CSV table to write")

    ablations = commands.add_parser(
        "ablations", help="compare each finished ablation's headline metrics with the paper "
                          "run's (results/tables/ablations.*)")
    ablations.add_argument("--paper", type=Path, required=True,
                           help="the paper run's merged metrics.json")
    ablations.add_argument("--run", action="append", metavar="NAME=PATH", default=[],
                           help="an ablation run and its merged metrics.json (repeatable)")
    ablations.add_argument("--paper-values", type=Path, required=True,
                           help="config/paper_values.yaml (the headline metrics)")
    ablations.add_argument("--md", type=Path, required=True, help="Markdown table to write")
    ablations.add_argument("--csv", type=Path, required=True, help="CSV table to write")


def _add_standalone_stage_commands(commands: Any) -> None:
    """One sub-command per stage that reads its params and paths from the config."""
    for stage in STAGES:
        standalone = commands.add_parser(
            stage, help=f"run the {stage} stage with params and paths from the config")
        standalone.add_argument("--case", default=None, help="case name (per-case stages)")
        standalone.add_argument("--config", type=Path, nargs="+",
                                default=[Path("config/config.yaml")],
                                help="config file(s), merged left to right over "
                                     "config/config.yaml as snakemake --configfile does")
        standalone.add_argument("--results", type=Path, default=Path("results"),
                                help="the results folder: the paper run's root; another "
                                     "run writes under <results>/runs/<run>/")
        if stage == "figures":
            standalone.add_argument("--figure", action="append", default=None,
                                    help="figure name (repeatable; default: all)")
        _add_common(standalone)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (sub-commands ``run``, ``validate-config`` and one per stage)."""
    parser = argparse.ArgumentParser(
        prog="pinnpce",
        description="PINN + polynomial chaos + stochastic MPC: run one pipeline stage.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = commands.add_parser("run", help="run a stage with explicit params and paths "
                                          "(what the Snakemake rules call)")
    run.add_argument("stage", choices=STAGES)
    run.add_argument("--case", default=None, help="case name (per-case stages)")
    run.add_argument("--params", required=True, help="the stage params as a JSON object")
    run.add_argument("--input", action="append", metavar="NAME=PATH", default=[])
    run.add_argument("--output", action="append", metavar="NAME=PATH", default=[])
    _add_common(run)

    _add_tool_commands(commands)
    _add_standalone_stage_commands(commands)
    return parser


def _configure_logging(log: Path | None) -> None:
    LOGGER.setLevel(logging.INFO)
    LOGGER.handlers.clear()
    console = logging.StreamHandler(sys.stderr)
    console.setFormatter(logging.Formatter("%(message)s"))
    console.setLevel(logging.WARNING)
    console.addFilter(lambda record: not getattr(record, "file_only", False))
    LOGGER.addHandler(console)
    if log is not None:
        log.parent.mkdir(parents=True, exist_ok=True)
        handler = logging.FileHandler(log, mode="a")
        handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
        LOGGER.addHandler(handler)


def _known_cases() -> dict[str, Any]:
    """``pinnpce.pdes.CASES``; a case package of PINNPCE_CASE_PACKAGES that does not import,
    or a malformed or duplicate case, is a one-line ConfigError."""
    try:
        from pinnpce.pdes import CASES
    except (ImportError, TypeError, ValueError) as err:
        raise ConfigError([f"case discovery: {' '.join(str(err).split())}"]) from None
    return dict(CASES)


def _rule_size() -> Any:
    """The Smolyak point-budget check of the config (:func:`pinnpce.pinn.xi_rules.rule_size`),
    importing the numerics (torch) only when a config asks for it."""

    def rule_size(case: str, pde: Any, quadrature: Any) -> int:
        from pinnpce.pinn.xi_rules import rule_size as size

        return size(case, pde, quadrature)

    return rule_size


#: Endings of a metric's last name part that mark timings or counts, left out of the
#: summary's headline (beside the wall-clock words of ``pinnpce.reporting.metric_kinds``).
_NOT_HEADLINE = ("_s", "count", "nfev", "steps")
#: metric names (last key segment) a stage's summary line shows first, in this order: the
#: artifact contract's headline numbers (docs/ARCHITECTURE.md)
_HEADLINE_FIRST = ("val_rel_l2", "mean_rel_l2_max", "std_rel_l2_max", "r_fit", "mean_rel",
                   "std_rel", "tracking_error", "rmse_controlled", "violation_rate",
                   "speedup_online", "speedup_end_to_end")


def _is_timing(key: str) -> bool:
    """A timing or count metric (``*_ms_median``, ``train_seconds``, ``n_updates``...):
    a wall-clock one (``pinnpce.reporting.metric_kinds``) or a count."""
    # imported here: ``pinnpce.reporting`` pulls in h5py, which a figure or smpc job's start
    # should not pay for before it needs it
    from pinnpce.reporting.metric_kinds import is_wall_clock

    name = key.rsplit(".", 1)[-1]
    return name.endswith(_NOT_HEADLINE) or is_wall_clock(name) or name.startswith("n_")


def summary_line(stage: str, case: str | None, wall: float, cpu: float,
                 metrics: dict[str, float], headline: int = 3) -> str:
    """The one line a stage ends with: wall and CPU time, and its first headline metrics.

    ``pinnpce train burgers: done in 2 min 38 s wall, 150.2 s CPU; 4 metrics:
    burgers.pinn.val_rel_l2 = 1.65e-02, ...``. Headline metrics: the stage's keys named in
    :data:`_HEADLINE_FIRST` (in its order), then the other keys (sorted) that are not
    timings or counts, ``headline`` of them in all.
    """
    label = f"pinnpce {stage}" + (f" {case}" if case else "")
    rank = {name: i for i, name in enumerate(_HEADLINE_FIRST)}
    first = sorted((k for k in metrics if k.rsplit(".", 1)[-1] in rank),
                   key=lambda k: (rank[k.rsplit(".", 1)[-1]], k))
    rest = [k for k in sorted(metrics) if k not in first and not _is_timing(k)]
    keys = (first + rest)[:headline]
    shown = ", ".join(f"{k} = {float(metrics[k]):.3g}" for k in keys)
    return (f"{label}: done in {format_seconds(wall)} wall, {format_seconds(cpu)} CPU; "
            f"{len(metrics)} metrics" + (f": {shown}" if shown else ""))


def _figure_needs(params: dict[str, Any]) -> list[tuple[str, str]] | None:
    """The (case, stage) pairs the figure of a figures job draws (None: unknown figure, which
    the stage itself refuses with the list of figures)."""
    from pinnpce.stages.figures import FIGURES

    name = params.get("figure")
    if name not in FIGURES:
        return None
    cases = params.get("cases")
    return [(case, src) for case, src in FIGURES[name] if cases is None or case in cases]


def check_job_paths(stage: str, params: dict[str, Any], inputs: dict[str, Path],
                    outputs: dict[str, Path]) -> None:
    """The named inputs/outputs of one job against the stage's registry spec (StagePathError)."""
    tables = stage == "tables"
    check_stage_paths(stage, inputs, outputs, params=params,
                      figure_inputs=_figure_needs(params) if stage == "figures" else None,
                      cases=params.get("cases") if tables else None,
                      case_stages=applicable_stages(params, _known_cases()) if tables else None)


def _cpu_seconds() -> float:
    """CPU seconds of this process and of its ended child processes (the worker processes of
    a stage that splits its plants over ``--threads`` processes), user + system."""
    times = os.times()
    return time.process_time() + times.children_user + times.children_system


def run_stage(stage: str, case: str | None, params: dict[str, Any], inputs: dict[str, Path],
              outputs: dict[str, Path], threads: int, log: Path | None) -> dict[str, float]:
    """Import ``pinnpce.stages.<stage>``, run it, and check that it wrote every output."""
    if threads < 1:
        raise UsageError(f"--threads must be >= 1, got {threads}")
    check_job_paths(stage, params, inputs, outputs)
    # before numpy/torch are imported by the stage; a stage whose threads are worker
    # processes keeps one BLAS thread per process
    blas_threads = 1 if stage_spec(stage).resources.processes else threads
    for variable in _THREAD_VARIABLES:
        os.environ[variable] = str(blas_threads)
    missing_inputs = [f"{name}={path}" for name, path in inputs.items() if not path.exists()]
    if missing_inputs:
        raise FileNotFoundError(
            f"missing input(s) {', '.join(missing_inputs)}: run the rule that makes them "
            f"(snakemake {' '.join(str(inputs[n.split('=')[0]]) for n in missing_inputs)})")
    from pinnpce.io import remove_stale_temporaries, stage_provenance

    for path in outputs.values():
        path.parent.mkdir(parents=True, exist_ok=True)
        # what an earlier attempt of this job, killed mid-write, left beside its outputs
        for stale in remove_stale_temporaries(path):
            LOGGER.warning("%s: removed %s (a temporary a killed earlier run left)",
                           stage, stale)
    from pinnpce.stages import load_stage

    module = load_stage(stage)
    LOGGER.info("start %s case=%s threads=%d params=%s", stage, case, threads,
                json.dumps(params, sort_keys=True))
    started, cpu_started = time.perf_counter(), _cpu_seconds()
    with stage_provenance(params):  # model files and figures record these params' hash
        metrics = module.run(case, params, inputs, outputs, threads=threads, log=log)
    elapsed, cpu = time.perf_counter() - started, _cpu_seconds() - cpu_started
    not_written = [f"{name}={path}" for name, path in outputs.items() if not path.exists()]
    if not_written:
        raise RuntimeError(f"stage {stage!r} finished without writing {', '.join(not_written)}")
    line = summary_line(stage, case, elapsed, cpu, metrics or {})
    LOGGER.info("%s", line, extra={"file_only": True})
    print(line, file=sys.stderr)
    return dict(metrics or {})


#: The Snakefile's ``configfile:``; ``snakemake --configfile X`` merges X over it.
BASE_CONFIG = Path("config/config.yaml")


def _with_base_config(files: Sequence[Path]) -> list[Path]:
    """``files`` merged over config/config.yaml, exactly as Snakemake merges them.

    So ``pinnpce train --config config/quick.yaml`` gets the same params as
    ``snakemake --configfile config/quick.yaml`` (keys quick.yaml omits keep the
    paper's values).
    """
    files = list(files)
    if BASE_CONFIG.is_file() and files and files[0].resolve() != BASE_CONFIG.resolve():
        files.insert(0, BASE_CONFIG)
    return files


def _figure_jobs(args: argparse.Namespace, config: dict[str, Any], layout: Any,
                 runs: dict[str, Any]) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """The (params, paths) of every figure job: ``--figure`` names, or each figure whose
    stages the config runs (single-parameter figures only for single-parameter cases,
    multi-parameter ones only for cases with M > 1)."""
    from pinnpce.stages import load_stage

    figure_stage = load_stage("figures")
    figures = figure_stage.FIGURES
    multi = multi_xi_cases(config, _known_cases())
    names = args.figure or [
        name for name, needs in figures.items()
        if all(case not in runs or src in runs[case] for case, src in needs)
        and not (figure_stage.FIGURE_SPECS[name].single_xi
                 and any(case in multi for case, _ in needs))
        and not (figure_stage.FIGURE_SPECS[name].multi_xi
                 and any(case not in multi for case, _ in needs))]
    unknown = [name for name in names if name not in figures]
    if unknown:
        raise ConfigError([f"--figure {unknown[0]!r} is not a figure; known: "
                           f"{', '.join(figures)}"])
    jobs = []
    for name in names:
        needs = [(case, src) for case, src in figures[name] if case in config["cases"]]
        jobs.append((
            stage_params(config, None, "figures", figure=name, figure_needs=needs),
            artifact_paths(None, "figures", layout.figure_root(config, name, needs),
                           figure=name, figure_inputs=needs, roots=layout.roots),
        ))
    return jobs


def _standalone_jobs(args: argparse.Namespace) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """[(params, artifact_paths), ...] of a standalone stage command, from the config."""
    files = _with_base_config(args.config)
    config = load_config(files, known_cases=_known_cases(), rule_size=_rule_size())
    # The run's root and the stages it shares with its base run, as in the Snakefile.
    layout = run_layout(config, [(path, load_yaml(path)) for path in files],
                        known_cases=_known_cases(), results=args.results)
    stage = args.command
    runs = applicable_stages(config, _known_cases())
    if stage == "tables":
        params = stage_params(config, None, "tables")
        return [(params, artifact_paths(None, "tables", layout.root, cases=config["cases"],
                                        paper_values=config["paper_values"],
                                        roots=layout.roots,
                                        case_stages=applicable_stages(config, _known_cases())))]
    if stage == "figures":
        return _figure_jobs(args, config, layout, runs)
    if args.case is None:
        raise UsageError(f"pinnpce {stage} needs --case (one of {', '.join(config['cases'])})")
    if args.case in runs and stage not in runs[args.case]:
        raise ConfigError([f"{args.case}: the {stage} stage takes "
                           f"{xi_stage_reason(stage)}; this config gives {args.case} more "
                           f"(pde <p>_range keys), so its run has only "
                           f"{', '.join(runs[args.case])}"])
    root = layout.roots.get((args.case, stage), layout.root)
    roots = layout.input_roots(root)
    paths = artifact_paths(args.case, stage, root, roots=roots)
    paths["inputs"].update(conditional_inputs(config, args.case, stage, root, roots=roots))
    return [(stage_params(config, args.case, stage), paths)]


def _one_line(err: BaseException) -> str:
    text = " | ".join(line.strip() for line in str(err).splitlines() if line.strip())
    if isinstance(err, ConfigError | UsageError | StagePathError):
        return text
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _validate_config(args: argparse.Namespace) -> int:
    """``pinnpce validate-config``: every bad key of the merged files on one line."""
    try:
        config = load_config(_with_base_config(args.files), known_cases=_known_cases(),
                             rule_size=_rule_size())
    except ConfigError as err:
        print(str(err), file=sys.stderr)
        return 1
    print(f"config OK: {' + '.join(map(str, _with_base_config(args.files)))} (cases: "
          f"{', '.join(config['cases'])})")
    return 0


def _config_docs(args: argparse.Namespace) -> int:
    """``pinnpce config-docs``: print the key reference or update ``--update``'s file."""
    from pinnpce.config import config_reference_markdown, update_config_readme

    try:
        if args.update is None:
            print(config_reference_markdown())
        else:
            changed = update_config_readme(args.update)
            print(f"{args.update}: {'updated' if changed else 'already up to date'}")
    except ConfigError as err:
        print(str(err), file=sys.stderr)
        return 1
    return 0


def _docs(args: argparse.Namespace) -> int:
    """``pinnpce docs``: print, update (``--update``) or check (``--check``) the generated
    doc parts; a stale checked file exits 1 naming the command that refreshes it."""
    from pinnpce.config import stage_tables_markdown, update_generated_docs

    try:
        if not args.update and not args.check:
            print(stage_tables_markdown())
        for path in args.update:
            changed = update_generated_docs(path)
            print(f"{path}: {'updated' if changed else 'already up to date'}")
        stale = [str(path) for path in args.check if update_generated_docs(path, check=True)]
    except ConfigError as err:
        print(str(err), file=sys.stderr)
        return 1
    if stale:
        print(f"stale generated docs: {', '.join(stale)} (run pinnpce docs --update "
              f"{' '.join(stale)})", file=sys.stderr)
        return 1
    return 0


def _provenance(args: argparse.Namespace) -> int:
    """``pinnpce provenance``: the provenance table of the files, as Markdown and CSV."""
    from pinnpce.reporting.provenance_table import write_provenance_table

    try:
        rows = write_provenance_table(args.files, md=args.md, csv=args.csv)
    except OSError as err:
        print(f"pinnpce provenance: {_one_line(err)}", file=sys.stderr)
        return 1
    print(f"pinnpce provenance: {len(rows)} files -> {args.md}, {args.csv}")
    return 0


def _ablations(args: argparse.Namespace) -> int:
    """``pinnpce ablations``: the ablation table of the ``--run`` metrics against the paper."""
    from pinnpce.io import ArtifactError
    from pinnpce.reporting.ablation_table import write_ablation_table
    from pinnpce.reporting.metrics_merge import MetricsMergeError
    from pinnpce.reporting.paper_values import PaperValuesError

    try:
        runs = _named_paths(args.run, "--run")
        rows = write_ablation_table(args.paper, runs, args.paper_values,
                                    md=args.md, csv=args.csv)
    except (OSError, UsageError, ArtifactError, MetricsMergeError,
            PaperValuesError) as err:
        print(f"pinnpce ablations: {_one_line(err)}", file=sys.stderr)
        return 1
    print(f"pinnpce ablations: {len(runs)} run(s), {len(rows)} rows -> {args.md}, "
          f"{args.csv}")
    return 0


#: the commands that run no stage, each with its handler
_TOOL_COMMANDS = {"validate-config": _validate_config, "config-docs": _config_docs,
                  "docs": _docs, "provenance": _provenance, "ablations": _ablations}


def _run_stages(args: argparse.Namespace) -> int:
    """``pinnpce run <stage>`` (one job from the command line) or ``pinnpce <stage>`` (the
    jobs of the config); a stage error is one line on stderr (the traceback in the log)."""
    _configure_logging(args.log)
    debug = getattr(args, "debug", False)
    stage = args.stage if args.command == "run" else args.command
    label = f"pinnpce {stage}" + (f" {args.case}" if getattr(args, "case", None) else "")
    try:
        if args.command == "run":
            jobs = [(_parse_params(args.params), {
                "inputs": _named_paths(args.input, "--input"),
                "outputs": _named_paths(args.output, "--output"),
            })]
        else:
            jobs = _standalone_jobs(args)
        for params, paths in jobs:
            run_stage(stage, getattr(args, "case", None), params, paths["inputs"],
                      paths["outputs"], args.threads, args.log)
    except KeyboardInterrupt:
        print(f"{label}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # every stage error becomes one line (traceback in the log)
        message = f"{label}: {_one_line(err)}"
        LOGGER.error("%s\n%s", message, traceback.format_exc(), extra={"file_only": True})
        if debug:
            traceback.print_exc()
        print(message + ("" if debug else " (--debug for the traceback)"), file=sys.stderr)
        return 2 if isinstance(err, UsageError | StagePathError) else 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pinnpce`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    tool = _TOOL_COMMANDS.get(args.command)
    return tool(args) if tool is not None else _run_stages(args)


if __name__ == "__main__":
    sys.exit(main())
