"""The stage registry: one declarative :class:`StageSpec` per pipeline stage.

A spec names the stage, its Snakemake rule, the config pieces it reads, its inputs
(each the output of an earlier stage), the inputs it reads only under some settings,
its output files and its resources. Everything else is derived from :data:`STAGE_SPECS`:

* the rules of ``workflow/rules/stages.smk`` (one per per-case stage: paths, threads,
  mem_mb, runtime) and the paths of ``figures.smk``/``tables.smk``
  (:func:`pinnpce.config.artifact_paths`);
* each stage's params (:func:`pinnpce.config.stage_params`: exactly the pieces in
  ``reads``);
* the check of ``pinnpce run <stage> --input/--output`` names
  (:func:`pinnpce.config.check_stage_paths`);
* the stage tables of ``docs/INTERFACES.md`` (``pinnpce docs --update docs/INTERFACES.md``);
* which cases get a job of the stage (:func:`applicable_stages`, from the spec's ``applies_to``):
  a case that cannot run a stage (no actuator shapes, an empty sweep) gets no job, no
  figure of that stage and no metrics input in the tables.

Adding a per-case stage is one spec here (in pipeline order, after the stages it reads
from) plus its module ``pinnpce/stages/<name>.py`` with ``run(case, params, inputs,
outputs, threads, log)``; a config section it reads needs its schema
(``workflow/schemas/sections/<section>.schema.yaml``) and an entry in
:data:`~pinnpce.config.keys.SECTIONS`. Every per-case stage also writes
``metrics`` (``metrics.json``), which the ``tables`` stage merges.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from pinnpce.config.errors import ConfigError
from pinnpce.config.keys import GLOBAL_KEYS, SECTIONS

__all__ = [
    "Applicability",
    "CASE_STAGES",
    "ConditionalInput",
    "METRICS_FILE",
    "RULE_NAMES",
    "Resources",
    "STAGES",
    "STAGE_DIRS",
    "STAGE_INPUTS",
    "STAGE_SPECS",
    "StageSpec",
    "TABLE_FILES",
    "Upstream",
    "applicable_stages",
    "check_registry",
    "stage_applies",
    "stage_spec",
]

#: The file every per-case stage writes beside its artifacts (output name ``metrics``).
METRICS_FILE = "metrics.json"


@dataclass(frozen=True)
class Resources:
    """What one job of the stage asks the scheduler for (Snakemake ``threads``/``resources``).

    Attributes:
        threads: CPU threads (``--threads`` of the job; the stage sets torch/BLAS to it, or
            with ``processes`` runs that many worker processes).
        mem_mb: memory in MB.
        runtime: wall-time limit in minutes.
        processes: the stage spends its threads as worker processes of one torch/BLAS thread
            each (the plant batches of ``smpc`` and ``actuator_sweep``,
            :func:`pinnpce.smpc.experiments.plant_batch.map_plants`), so ``pinnpce run`` sets
            the BLAS thread variables to 1, not to ``threads`` (no oversubscription).
    """

    threads: int
    mem_mb: int
    runtime: int
    processes: bool = False


@dataclass(frozen=True)
class Upstream:
    """An input: output ``output`` of the per-case stage ``stage`` (same case)."""

    stage: str
    output: str


@dataclass(frozen=True)
class ConditionalInput:
    """An input the stage reads only under some settings of its own params.

    Attributes:
        name: the input name (``--input <name>=<path>``).
        source: the output it is.
        when: the setting in words, e.g. ``"smpc.chance.epsilon_p: budget"`` (docs).
        applies: ``params -> bool`` on the stage's params (:func:`pinnpce.config.stage_params`).
    """

    name: str
    source: Upstream
    when: str
    applies: Callable[[Mapping[str, Any]], bool]


@dataclass(frozen=True)
class Applicability:
    """Which cases a per-case stage runs for (a case outside it gets no job of the stage).

    Attributes:
        when: the condition in words, e.g. ``"the case has ActuatorShapes and
            smpc.actuators.sweep is not empty"`` (docs).
        applies: ``(case class, the case's config section) -> bool``; the class is the
            case dataclass (``pinnpce.pdes.CASES[case]``), the section the schema-filled
            ``<case>`` mapping.
    """

    when: str
    applies: Callable[[Any, Mapping[str, Any]], bool]


@dataclass(frozen=True)
class StageSpec:
    """One pipeline stage (module docstring).

    Attributes:
        name: the stage (``pinnpce run <name>``, module ``pinnpce.stages.<name>``).
        rule: the Snakemake rule name; also the folder of its logs and benchmark files.
        summary: what it does, one line (docs).
        reads: config pieces in its params: case sub-sections by name (``pde``, ``pce``, ...)
            and global keys (``seed``, ``device``).
        outputs: output name -> file name in ``results/<case>/<folder>/`` (per-case) or
            ``results/<folder>/``; per-case stages also write ``metrics``.
        resources: threads, mem_mb, runtime of one job.
        expected_seconds: case -> the seconds one job of the case took in a measured paper
            run (wall; CPU where only the stage's CPU total was recorded; ``"*"``: any other
            case; absent: 0), the cost from which
            :func:`pinnpce.config.stage_priority` orders the scheduler (longest chain
            first); a scheduling hint only, never an output.
        folder: the results sub-folder of its outputs.
        inputs: input name -> the upstream output it is (same case).
        conditional: inputs read only under some settings.
        per_case: one job per case (else one job for the whole run: figures, tables).
        drawn_with: extra case sections a figure drawing this stage's artifacts reads
            (``decay``: ``pce``, the order P marked on the plot).
        excludes: section -> keys of it the stage does not read (left out of its params, so
            an edit there does not rerun it: ``smpc.actuators`` is the actuator sweep's alone).
        params_note, inputs_note: for whole-run stages, their params and inputs in words.
        applies_to: the cases the stage runs for (``None``: every case).
    """

    name: str
    rule: str
    summary: str
    reads: tuple[str, ...]
    outputs: Mapping[str, str]
    resources: Resources
    folder: str
    inputs: Mapping[str, Upstream] = field(default_factory=dict)
    conditional: tuple[ConditionalInput, ...] = ()
    per_case: bool = True
    drawn_with: tuple[str, ...] = ()
    excludes: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    params_note: str = ""
    inputs_note: str = ""
    applies_to: Applicability | None = None
    expected_seconds: Mapping[str, float] = field(default_factory=dict)

    @property
    def output_files(self) -> dict[str, str]:
        """``outputs`` plus ``metrics`` for a per-case stage: every file a job writes."""
        return {**self.outputs, **({"metrics": METRICS_FILE} if self.per_case else {})}

    @property
    def input_names(self) -> tuple[str, ...]:
        """Every input name the stage accepts (always-read first, then conditional)."""
        return (*self.inputs, *(c.name for c in self.conditional))


def _epsilon_from_budget(params: Mapping[str, Any]) -> bool:
    """``smpc.chance.epsilon_p: budget`` in the smpc stage's params."""
    chance = (params.get("smpc") or {}).get("chance") or {}
    return chance.get("epsilon_p") == "budget"


def _has_actuator_sweep(case_class: Any, section: Mapping[str, Any]) -> bool:
    """The case has actuator shapes (ActuatorShapes) and ``smpc.actuators.sweep`` lists sets."""
    smpc = section.get("smpc") if isinstance(section, Mapping) else None
    actuators = smpc.get("actuators") if isinstance(smpc, Mapping) else None
    sweep = actuators.get("sweep") if isinstance(actuators, Mapping) else None
    return callable(getattr(case_class, "actuator_shapes", None)) and bool(sweep)


#: Every stage, per-case stages in pipeline order (each after the stages it reads), then
#: the whole-run stages.
STAGE_SPECS: dict[str, StageSpec] = {spec.name: spec for spec in (
    StageSpec(
        name="train", rule="train_pinn", folder="pinn",
        summary="fit the parametric PINN w_θ(x, t, ξ) of the case",
        reads=("pde", "pinn", "quadrature", "seed", "device"),
        outputs={"model": "model.pt", "log_h5": "train_log.h5"},
        # paper run on 2 cores (8115486): 433 CPU s over the four training jobs
        expected_seconds={"*": 108},
        resources=Resources(threads=1, mem_mb=4000, runtime=120)),
    StageSpec(
        name="reference", rule="reference", folder="reference",
        summary="high-fidelity solutions at the Gauss nodes on the output grid",
        reads=("pde", "quadrature", "grid", "reference"),
        outputs={"fields": "reference.h5"},
        resources=Resources(threads=1, mem_mb=4000, runtime=30)),
    StageSpec(
        name="project", rule="project_pce", folder="pce",
        summary="the PINN at the Gauss nodes, projected onto the PCE basis (eq. projection)",
        reads=("pde", "pce", "grid"),
        inputs={"model": Upstream("train", "model")},
        outputs={"fields": "fields.h5"},
        resources=Resources(threads=1, mem_mb=4000, runtime=15)),
    StageSpec(
        name="decay", rule="decay_check", folder="decay",
        summary="PCE coefficient norms by degree at a refined rule, PINN beside reference "
                "(fig:pce_decay)",
        reads=("pde", "decay", "grid", "reference"),
        inputs={"model": Upstream("train", "model")},
        outputs={"decay": "decay.h5"},
        drawn_with=("pce",),
        resources=Resources(threads=1, mem_mb=4000, runtime=30)),
    StageSpec(
        name="validate", rule="validate", folder="validation",
        summary="PINN vs reference, PCE vs Monte Carlo, the error budget (lem:pce_truncation)",
        reads=("pde", "pce", "grid", "validate", "seed"),
        inputs={"model": Upstream("train", "model"), "fields": Upstream("project", "fields"),
                "reference": Upstream("reference", "fields")},
        outputs={"validation": "validation.h5"},
        # paper run on 2 cores (8115486): 37 CPU s over the four validate jobs
        expected_seconds={"*": 9},
        resources=Resources(threads=1, mem_mb=8000, runtime=60)),
    StageSpec(
        name="smpc", rule="smpc", folder="smpc",
        summary="the PINN-PCE chance-constrained SMPC in closed loop with the high-fidelity "
                "plant",
        reads=("pde", "pce", "smpc", "seed"),
        inputs={"fields": Upstream("project", "fields"),
                "reference": Upstream("reference", "fields")},
        conditional=(ConditionalInput(
            name="budget", source=Upstream("validate", "validation"),
            when="smpc.chance.epsilon_p: budget", applies=_epsilon_from_budget),),
        outputs={"closed_loop": "closed_loop.h5"},
        excludes={"smpc": ("actuators",)},
        # paper run on 2 cores, quiet (8115486): wall s per job
        expected_seconds={"burgers": 676, "allen_cahn": 409, "ns": 172, "kdv": 111},
        # two worker processes over the plant batches: the longest jobs of the run take both
        # cores of a 2-core machine instead of running alone on one at the end
        resources=Resources(threads=2, mem_mb=4000, runtime=60, processes=True)),
    StageSpec(
        name="baseline", rule="mc_smpc_baseline", folder="baseline",
        summary="Monte Carlo SMPC on the same problem (same cost, horizon, optimiser, plant)",
        reads=("pde", "pce", "smpc", "baseline", "seed"),
        inputs={"fields": Upstream("project", "fields")},
        outputs={"baseline": "mc_smpc.h5"},
        excludes={"smpc": ("actuators",)},
        resources=Resources(threads=1, mem_mb=8000, runtime=120)),
    StageSpec(
        name="actuator_sweep", rule="actuator_sweep", folder="actuators",
        summary="the measured-state SMPC with each actuator set of smpc.actuators.sweep "
                "(Burgers, KdV) beside its best open-loop bound",
        reads=("pde", "pce", "smpc", "seed"),
        inputs={"fields": Upstream("project", "fields"),
                "reference": Upstream("reference", "fields")},
        outputs={"sweep": "actuator_sweep.h5"},
        # the sweep runs field states with actuator shapes: never the QP controller
        excludes={"smpc": ("chance", "verification", "loop_actuators", "qp_solver")},
        applies_to=Applicability(
            when="the case has actuator shapes (ActuatorShapes) and smpc.actuators.sweep "
                 "is not empty",
            applies=_has_actuator_sweep),
        # paper run on 2 cores, quiet (8115486): burgers 237 s wall (175 CPU s), the
        # other sweeps 18 CPU s together
        expected_seconds={"burgers": 237, "*": 18},
        resources=Resources(threads=2, mem_mb=4000, runtime=240, processes=True)),
    StageSpec(
        name="figures", rule="figures", folder="figures", per_case=False,
        summary="one job per figure of pinnpce.stages.figures.FIGURES (rule figure_<name>)",
        reads=(),
        params_note="{figure, cases, <case>: the sections read by the stages drawn}",
        inputs_note="the artifacts of FIGURES[name], named <case>_<stage>_<output>",
        outputs={"pdf": "{figure}.pdf", "png": "{figure}.png"},
        resources=Resources(threads=1, mem_mb=2000, runtime=10)),
    StageSpec(
        name="tables", rule="tables", folder="tables", per_case=False,
        summary="merged metrics.json (and metrics_sources.json beside it: the file or formula "
                "of each key), paper comparison, tab:scaling_parameters, timing",
        reads=(),
        params_note="{cases, seed, paper_values, <case>: its whole section}",
        inputs_note="every <case>_<stage>_metrics, the benchmark files <case>_<stage>_benchmark"
                    " (optional), paper_values",
        outputs={
            "metrics": "metrics.json",
            "paper_comparison_md": "paper_comparison.md",
            "paper_comparison_csv": "paper_comparison.csv",
            "paper_comparison_tex": "paper_comparison.tex",
            "scaling_parameters_md": "scaling_parameters.md",
            "scaling_parameters_tex": "scaling_parameters.tex",
            "timing_md": "timing.md",
        },
        resources=Resources(threads=1, mem_mb=2000, runtime=10)),
)}


def stage_spec(stage: str) -> StageSpec:
    """The spec of ``stage``; a :class:`ConfigError` listing the stages for an unknown name."""
    if stage not in STAGE_SPECS:
        raise ConfigError([f"unknown stage {stage!r}; stages: {', '.join(STAGE_SPECS)}"])
    return STAGE_SPECS[stage]


def stage_applies(stage: str, case_class: Any, section: Mapping[str, Any] | None) -> bool:
    """Whether the per-case ``stage`` runs for a case: its spec's ``applies_to`` on the case
    class and its config section (True without ``applies_to``, or without a class)."""
    spec = stage_spec(stage)
    if spec.applies_to is None or case_class is None:
        return True
    return bool(spec.applies_to.applies(case_class, section or {}))


def applicable_stages(config: Mapping[str, Any], known_cases: Mapping[str, Any] | None,
                cases: Sequence[str] | None = None) -> dict[str, tuple[str, ...]]:
    """``{case: the per-case stages it runs, in pipeline order}`` for ``cases`` (default
    ``config["cases"]``); ``known_cases``: ``pinnpce.pdes.CASES`` (name -> class), without
    which every stage applies. ``config``: the validated config (or the tables params,
    which hold each case's whole section). A stage runs where its spec's ``applies_to``
    allows it and, for a case with several uncertain parameters (M > 1,
    :func:`pinnpce.config.xi_space.xi_dimension`), where it is not one of
    :data:`~pinnpce.config.xi_space.SINGLE_XI_STAGES` and M is within its
    :data:`~pinnpce.config.xi_space.XI_DIMENSION_LIMITS` (smpc: M <= 2)."""
    from pinnpce.config.xi_space import stage_takes, xi_dimension

    names = list(config.get("cases") or ()) if cases is None else list(cases)
    classes = known_cases or {}
    out = {}
    for case in names:
        section = config.get(case) if isinstance(config.get(case), Mapping) else {}
        m = xi_dimension(classes.get(case), section.get("pde"))
        out[case] = tuple(stage for stage in CASE_STAGES
                          if stage_applies(stage, classes.get(case), section)
                          and stage_takes(stage, m))
    return out


def check_registry(specs: Mapping[str, StageSpec]) -> None:
    """Refuse an inconsistent registry (a programming error, named exactly).

    Checks: names match keys; unique rules and folders; every ``reads`` entry is a
    section or a global key; every input is an output of an earlier per-case stage;
    no output is named ``metrics`` by hand; ``drawn_with`` names sections;
    ``expected_seconds`` are finite numbers >= 0.
    """
    problems: list[str] = []
    earlier: dict[str, StageSpec] = {}
    for key, spec in specs.items():
        where = f"stage spec {key!r}"
        if spec.name != key:
            problems.append(f"{where}: name is {spec.name!r}")
        for piece in spec.reads:
            if piece not in SECTIONS and piece not in GLOBAL_KEYS:
                problems.append(f"{where}: reads {piece!r}, which is neither a section "
                                f"({', '.join(SECTIONS)}) nor a global key")
        for piece in spec.drawn_with:
            if piece not in SECTIONS:
                problems.append(f"{where}: drawn_with {piece!r} is not a section")
        for piece in spec.excludes:
            if piece not in spec.reads:
                problems.append(f"{where}: excludes keys of {piece!r}, which it does not read")
        for case, seconds in spec.expected_seconds.items():
            if not (isinstance(seconds, (int, float)) and 0 <= seconds < float("inf")):
                problems.append(f"{where}: expected_seconds[{case!r}] = {seconds!r}; give "
                                "the measured seconds, a finite number >= 0")
        if spec.per_case and "metrics" in spec.outputs:
            problems.append(f"{where}: 'metrics' is added to every per-case stage; remove it")
        sources = [*spec.inputs.items(), *((c.name, c.source) for c in spec.conditional)]
        for name, source in sources:
            producer = earlier.get(source.stage)
            if producer is None:
                problems.append(f"{where}: input {name!r} comes from {source.stage!r}, which "
                                "is not an earlier per-case stage")
            elif source.output not in producer.output_files:
                problems.append(f"{where}: input {name!r}: stage {source.stage!r} has no "
                                f"output {source.output!r} ({', '.join(producer.output_files)})")
        if spec.per_case:
            earlier[key] = spec
    for attribute in ("rule", "folder"):
        values = [getattr(spec, attribute) for spec in specs.values()]
        twice = sorted({v for v in values if values.count(v) > 1})
        if twice:
            problems.append(f"stage specs share the {attribute} {', '.join(twice)}")
    if problems:
        raise ConfigError(problems)


check_registry(STAGE_SPECS)

#: Per-case stages, in pipeline order, then the whole-run stages.
CASE_STAGES: tuple[str, ...] = tuple(n for n, s in STAGE_SPECS.items() if s.per_case)
STAGES: tuple[str, ...] = tuple(STAGE_SPECS)

#: results/<case>/<dir>/ of each per-case stage.
STAGE_DIRS: dict[str, str] = {n: STAGE_SPECS[n].folder for n in CASE_STAGES}

#: Snakemake rule name of each stage (the pipeline arrows of docs/ARCHITECTURE.md).
RULE_NAMES: dict[str, str] = {n: s.rule for n, s in STAGE_SPECS.items()}

#: Inputs of each per-case stage: input name -> (producing stage, its output name).
STAGE_INPUTS: dict[str, dict[str, tuple[str, str]]] = {
    n: {name: (up.stage, up.output) for name, up in STAGE_SPECS[n].inputs.items()}
    for n in CASE_STAGES
}

#: Files of the tables stage under results/tables/.
TABLE_FILES: dict[str, str] = dict(STAGE_SPECS["tables"].outputs)
