# Shared by every rule: config validation at load, the path helper, the CLI call.
# Every path comes from pinnpce.config.artifact_paths (the one helper that names files),
# every rule's threads and resources from the stage registry (pinnpce.config.STAGE_SPECS).
import re
import shlex
import sys
from pathlib import Path

from snakemake.utils import min_version
from snakemake_interface_executor_plugins.settings import DeploymentMethod

from pinnpce import config as pinnpce_config

# A case package of PINNPCE_CASE_PACKAGES that does not import stops here, in one line.
try:
    from pinnpce.pdes import CASES as PDE_CASES
except (ImportError, TypeError, ValueError) as case_error:
    sys.exit(f"config error: case discovery: {case_error}")

min_version("9.0")

SCHEMA = pinnpce_config.default_schema_path()  # workflow/schemas/ links to these files


def XI_RULE_SIZE(case, pde, quadrature):
    """Nodes of a configured Smolyak rule (the point budget check); imports the numerics
    (and torch) only when a config sets quadrature.rule: smolyak with max_points."""
    from pinnpce.pinn.xi_rules import rule_size

    return rule_size(case, pde, quadrature)


# A typo or a wrong type stops here, before any job, with every bad key on one line.
try:
    VALIDATED = pinnpce_config.validate_config(
        config, known_cases=dict(PDE_CASES), schema_path=SCHEMA, rule_size=XI_RULE_SIZE
    )
except pinnpce_config.ConfigError as config_error:
    sys.exit(str(config_error))
config.update(VALIDATED)  # the schema defaults, filled in
MISSING_SCHEMAS = pinnpce_config.missing_section_schemas(SCHEMA)
if MISSING_SCHEMAS:
    print(
        "pinnpce: warning: no schema yet for section(s) "
        + ", ".join(MISSING_SCHEMAS)
        + " (workflow/schemas/sections/): those sections are not validated",
        file=sys.stderr,
    )
# validate_config is the one check of the schema (Draft 2020-12, defaults filled in, as
# snakemake.utils.validate does): a second pass through Snakemake's validate re-read every
# section schema per $ref and cost about 1.5 s of each Snakemake start (every dry run, every
# cluster job), for no other finding.

CASE_NAMES = list(config["cases"])
# The per-case stages each case runs (the stage registry's applies_to: e.g. actuator_sweep
# only for a case with actuator shapes and a non-empty smpc.actuators.sweep; for a case with
# several uncertain parameters, M > 1, none of pinnpce.config.SINGLE_XI_STAGES); a stage a
# case cannot run gets no job, no figure and no metrics input of the tables.
CASE_STAGE_NAMES = pinnpce_config.applicable_stages(config, dict(PDE_CASES))
# The cases with M > 1 uncertain parameters (their one-parameter figures are left out).
MULTI_XI_CASES = pinnpce_config.multi_xi_cases(config, dict(PDE_CASES))

# The run (pinnpce.config.runs): `run: paper` writes under results/, any other run under
# results/runs/<run>/. Its base run is the merge of the config files that name no other
# run (the Snakefile's configfile, then each --configfile without `run:`); a stage whose
# params (and all its upstream stages' params) equal the base run's reads the base run's
# artifact instead of computing its own (ROOTS, decided here, before any job).
RUN = pinnpce_config.run_of(config)
CONFIG_FILES = [
    (path, pinnpce_config.load_yaml(Path(path)))
    for path in [
        *(f for f in workflow.configfiles if f not in workflow.overwrite_configfiles),
        *workflow.overwrite_configfiles,
    ]
]
try:
    LAYOUT = pinnpce_config.run_layout(
        config, CONFIG_FILES, known_cases=dict(PDE_CASES), schema_path=SCHEMA
    )
except pinnpce_config.ConfigError as config_error:
    sys.exit(str(config_error))
RESULTS = str(LAYOUT.root)
BASE_RESULTS = str(LAYOUT.base_root)
BASE_CONFIG = LAYOUT.base
ROOTS = {key: str(root) for key, root in LAYOUT.roots.items()}


wildcard_constraints:
    case="|".join(CASE_NAMES),
    root="|".join(re.escape(root) for root in sorted({RESULTS, BASE_RESULTS})),


# The software environment of every job (each `conda:` directive): the lock's packages
# at the lock's versions (workflow/envs/pinnpce.yaml, written by `make lock`). Used only
# with --software-deployment-method conda; `make venv` installs the same set.
CONDA_ENV = "../envs/pinnpce.yaml"

# Jobs run the `pinnpce` command of the interpreter running Snakemake (the same
# environment, activated or not): `python -m pinnpce.cli` is that command. In a conda
# deployment each job runs in CONDA_ENV instead, which holds the dependencies; pinnpce
# itself is this workflow's src/.
if DeploymentMethod.CONDA in workflow.deployment_settings.deployment_method:
    PINNPCE = f"PYTHONPATH={shlex.quote(str(Path(workflow.basedir) / 'src'))} python -m pinnpce.cli"
else:
    PINNPCE = f"{shlex.quote(sys.executable)} -m pinnpce.cli"


def stage_paths(stage, case="{case}", root=None, **kwargs):
    """artifact_paths with the case wildcard left in, as strings (rule input/output patterns).

    ``root``: the results root of the outputs (default: the run's, or for a per-case stage
    of a named case its ROOTS entry); inputs follow ROOTS (shared stages in the base run)."""
    if root is None:
        root = ROOTS.get((case, stage), RESULTS)
    paths = pinnpce_config.artifact_paths(case, stage, root, roots=ROOTS, **kwargs)
    return {
        "inputs": {name: str(path) for name, path in paths["inputs"].items()},
        "outputs": {name: str(path) for name, path in paths["outputs"].items()},
        "log": str(paths["log"]),
        "benchmark": str(paths["benchmark"]),
    }


def stage_params_json(stage, **kwargs):
    """A params function: the stage's own config subsection as canonical JSON."""

    def params(wildcards):
        case = getattr(wildcards, "case", None)
        return pinnpce_config.params_json(
            pinnpce_config.stage_params(config, case, stage, **kwargs)
        )

    return params


def named_path_args(paths):
    """``--input name=path ... --output name=path ...`` of wildcard-free paths, shell-quoted."""
    args = [f"--input {shlex.quote(f'{name}={path}')}" for name, path in paths["inputs"].items()]
    args += [f"--output {shlex.quote(f'{name}={path}')}" for name, path in paths["outputs"].items()]
    return " ".join(args)


def cli_command(stage, paths, case="{wildcards.case}"):
    """The shell command of a rule: `pinnpce run <stage>` with named inputs and outputs."""
    inputs = " ".join(f"--input {name}={{input.{name}:q}}" for name in paths["inputs"])
    outputs = " ".join(f"--output {name}={{output.{name}:q}}" for name in paths["outputs"])
    case_arg = f"--case {case} " if case else ""
    return (
        f"{PINNPCE} run {stage} {case_arg}--params {{params.section:q}} {inputs} {outputs} "
        "--threads {threads} --log {log:q}"
    )


def job_path_args(wildcards, input, output):
    """A params function: ``--input name=path ... --output name=path ...`` of the job's
    named inputs (conditional ones included) and outputs, shell-quoted. It reads only the
    job's own input/output, so rules defined in a loop can use it (no late binding)."""
    args = [f"--input {shlex.quote(f'{name}={path}')}" for name, path in input.items()]
    args += [f"--output {shlex.quote(f'{name}={path}')}" for name, path in output.items()]
    return " ".join(args)


def stage_inputs(stage):
    """An input function of the per-case rules, whose outputs are under {root}: for a job
    of the run, its inputs where ROOTS puts them; for a shared job (in the base run's
    root), in the base run's root (a shared stage's upstream is shared too)."""

    def inputs(wildcards):
        roots = LAYOUT.input_roots(wildcards.root)
        paths = pinnpce_config.artifact_paths(wildcards.case, stage, wildcards.root, roots=roots)
        return {name: str(path) for name, path in paths["inputs"].items()}

    return inputs


def stage_resources(stage):
    """The registry's Resources of a stage (threads, mem_mb, runtime in minutes)."""
    return pinnpce_config.STAGE_SPECS[stage].resources


def conditional_stage_inputs(stage):
    """An input function: the inputs a stage needs only under some settings
    (pinnpce.config.conditional_inputs, e.g. smpc's validation.h5 for epsilon_p: budget)."""

    def inputs(wildcards):
        roots = LAYOUT.input_roots(wildcards.root)
        paths = pinnpce_config.conditional_inputs(
            config, wildcards.case, stage, wildcards.root, roots=roots
        )
        return {name: str(path) for name, path in paths.items()}

    return inputs


def stage_priority(stage):
    """A priority function of the per-case rules: the expected seconds of the longest chain
    of jobs starting with this one (pinnpce.config.stage_priority), so the scheduler starts
    the longest chain (Burgers' closed loops in the paper run) first."""

    def priority(wildcards):
        return pinnpce_config.stage_priority(stage, wildcards.case)

    return priority
