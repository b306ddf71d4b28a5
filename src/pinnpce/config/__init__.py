"""The validated configuration and the stage registry: load, check, cut into each stage's params.

``config/config.yaml`` has global keys (``seed``, ``device``, ``cases``) and one
section per case (``burgers``, ``kdv``, ``ns`` or a case you add), each with the
sub-sections ``pde, quadrature, pce, grid, pinn, reference, decay, validate,
smpc, baseline``. Its JSON Schema is ``config.schema.yaml``, which ``$ref``-s one file
per sub-section in ``sections/``: package data of this package (``schemas/``, read with
importlib.resources: :func:`schema_folder`), which ``workflow/schemas`` links to for
Snakemake users.

One module per job (every public name is re-exported here):

* :mod:`~pinnpce.config.loading`: :func:`load_config` reads one or more YAML files
  (later ones deep-merged over earlier ones, as ``snakemake --configfile a.yaml b.yaml``
  does), fills the schema defaults and validates; :func:`merge_configs`;
* :mod:`~pinnpce.config.schema`: the default-filling schema validators;
  :func:`fill_section` validates one case sub-section and fills its defaults (what a
  stage does before it builds its frozen settings object);
* :mod:`~pinnpce.config.messages`: one-line messages of schema violations;
* :mod:`~pinnpce.config.semantics`: the checks beyond the schema (projection order
  against the quadrature, 2P <= 2N_s - 1; inverted/negative ranges; bounds with
  lower > upper; a zero horizon; risk levels δ outside (0, 1); an enabled chance
  constraint without a bound; NaN/Inf; case names without a PDE module);
* :mod:`~pinnpce.config.validation`: :func:`validate_config`, EVERY problem in one line,
  e.g. ``config error: burgers.pinn.epochs: expected integer >= 1, got 'many'``;
* :mod:`~pinnpce.config.registry`: the stage registry, one :class:`StageSpec` per stage
  (rule, config pieces read, inputs, outputs, conditional inputs, resources);
  :mod:`~pinnpce.config.priority`: :func:`stage_priority`, each job's Snakemake
  ``priority:`` (the longest chain of expected costs first);
* :mod:`~pinnpce.config.params`: :func:`stage_params`, the one dict a stage receives;
* :mod:`~pinnpce.config.paths`: :func:`artifact_paths` names every path of every job
  (Snakemake rules and CLI), :func:`check_stage_paths` refuses unknown/missing names;
* :mod:`~pinnpce.config.runs`: the run name (``run``), its results root
  (:func:`run_root`) and the stages it shares with the base run (:func:`stage_roots`);
  :mod:`~pinnpce.config.run_layout`: :func:`run_layout`, all of that for one run;
* :mod:`~pinnpce.config.settings`: :class:`SectionSettings`, the base of every library
  package's frozen settings dataclass (:func:`settings_from_section` refuses a missing or
  unknown key by name);
* :mod:`~pinnpce.config.docs`: the generated parts of config/README.md and
  docs/INTERFACES.md.

This package is a leaf: it imports nothing else of pinnpce.
"""

from __future__ import annotations

from pinnpce.config.docs import (
    INTERFACES_BEGIN,
    INTERFACES_END,
    README_BEGIN,
    README_END,
    config_reference_markdown,
    generated_blocks,
    stage_tables_markdown,
    update_config_readme,
    update_generated_docs,
)
from pinnpce.config.errors import ConfigError, StagePathError
from pinnpce.config.keys import GLOBAL_KEYS, SECTIONS
from pinnpce.config.loading import load_config, merge_configs
from pinnpce.config.params import global_defaults, global_param, params_json, stage_params
from pinnpce.config.paths import (
    artifact_paths,
    check_stage_paths,
    conditional_inputs,
    stage_files,
)
from pinnpce.config.priority import stage_priority
from pinnpce.config.registry import (
    CASE_STAGES,
    METRICS_FILE,
    RULE_NAMES,
    STAGE_DIRS,
    STAGE_INPUTS,
    STAGE_SPECS,
    STAGES,
    TABLE_FILES,
    Applicability,
    ConditionalInput,
    Resources,
    StageSpec,
    Upstream,
    applicable_stages,
    stage_applies,
    stage_spec,
)
from pinnpce.config.run_layout import RunLayout, run_layout
from pinnpce.config.runs import (
    PAPER_RUN,
    RUN_KEY,
    RUNS_DIR,
    figure_shared,
    overlay_problems,
    run_name_problems,
    run_of,
    run_root,
    split_run_files,
    stage_roots,
)
from pinnpce.config.schema import fill_section, missing_section_schemas
from pinnpce.config.settings import (
    SectionSettings,
    SettingsError,
    settings_dict,
    settings_from_section,
)
from pinnpce.config.validation import validate_config
from pinnpce.config.xi_space import (
    SINGLE_XI_STAGES,
    XI_DIMENSION_LIMITS,
    multi_xi_cases,
    stage_takes,
    xi_stage_reason,
)
from pinnpce.config.yaml_files import default_schema_path, load_yaml, schema_folder

__all__ = [
    "Applicability",
    "CASE_STAGES",
    "ConditionalInput",
    "ConfigError",
    "GLOBAL_KEYS",
    "INTERFACES_BEGIN",
    "INTERFACES_END",
    "METRICS_FILE",
    "PAPER_RUN",
    "README_BEGIN",
    "README_END",
    "RULE_NAMES",
    "RUN_KEY",
    "RUNS_DIR",
    "RunLayout",
    "SINGLE_XI_STAGES",
    "XI_DIMENSION_LIMITS",
    "Resources",
    "SECTIONS",
    "SectionSettings",
    "SettingsError",
    "STAGES",
    "STAGE_DIRS",
    "STAGE_INPUTS",
    "STAGE_SPECS",
    "StagePathError",
    "StageSpec",
    "TABLE_FILES",
    "Upstream",
    "applicable_stages",
    "artifact_paths",
    "multi_xi_cases",
    "stage_takes",
    "xi_stage_reason",
    "check_stage_paths",
    "conditional_inputs",
    "config_reference_markdown",
    "default_schema_path",
    "figure_shared",
    "fill_section",
    "generated_blocks",
    "global_defaults",
    "global_param",
    "load_config",
    "load_yaml",
    "merge_configs",
    "missing_section_schemas",
    "overlay_problems",
    "params_json",
    "run_name_problems",
    "run_layout",
    "run_of",
    "run_root",
    "schema_folder",
    "settings_dict",
    "settings_from_section",
    "split_run_files",
    "stage_files",
    "stage_params",
    "stage_applies",
    "stage_priority",
    "stage_roots",
    "stage_spec",
    "stage_tables_markdown",
    "update_config_readme",
    "update_generated_docs",
    "validate_config",
]
