"""The whole-config check: the schema (defaults filled) and the semantic rules, every problem
in one line (``config error: burgers.pinn.epochs: expected integer >= 1, got 'many'; ...``)."""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from pinnpce.config.errors import ConfigError
from pinnpce.config.keys import GLOBAL_KEYS
from pinnpce.config.messages import schema_problem
from pinnpce.config.runs import run_name_problems
from pinnpce.config.schema import cached_validator
from pinnpce.config.semantics import (
    case_families,
    chance_problems,
    family_problems,
    pde_key_problems,
    pde_keys,
    semantic_problems,
    smpc_problems,
)
from pinnpce.config.xi_space import RuleSize, xi_space_problems
from pinnpce.config.yaml_files import default_schema_path

__all__ = ["validate_config"]


def _schema_problems(validator: Any, filled: dict[str, Any],
                     unknown_top: set[str]) -> list[tuple[str, str]]:
    """(path, message) of every schema error of ``filled`` (the validator fills defaults
    into it), skipping those under the unknown top-level keys ``unknown_top``."""
    schema_problems = []
    try:
        errors = sorted(validator.iter_errors(filled), key=lambda e: [str(p) for p in e.path])
    except Exception as err:  # a broken or missing section schema, wrapped by `referencing`
        cause: BaseException | None = err
        while cause is not None and not isinstance(cause, ConfigError):
            cause = cause.__cause__ or cause.__context__
        if isinstance(cause, ConfigError):
            raise ConfigError(cause.problems) from None
        raise ConfigError([f"schema {validator.schema.get('$id')}: {err}"]) from None
    for error in errors:
        path = list(error.absolute_path)
        if path and str(path[0]) in unknown_top:
            continue
        schema_problems.append(schema_problem(error))
    return schema_problems


def validate_config(
    config: Mapping[str, Any],
    *,
    known_cases: Iterable[str] | Mapping[str, Any] | None = None,
    schema_path: str | Path | None = None,
    rule_size: RuleSize | None = None,
) -> dict[str, Any]:
    """Validate ``config`` against the schema and the semantic rules; fill defaults.

    Args:
        config: the merged config mapping (not modified).
        known_cases: case names that have a PDE module; pass ``pinnpce.pdes.CASES``
            (name -> case dataclass) to also check ``<case>.pde`` keys against the
            case's fields; ``None`` skips both checks.
        schema_path: the top-level schema (default: :func:`default_schema_path`).
        rule_size: ``(case, pde, quadrature) -> nodes`` of a configured rule, for the point
            budget of a Smolyak rule (:func:`pinnpce.pinn.xi_rules.rule_size`; None: the
            budget of tensor rules only, :mod:`pinnpce.config.xi_space`).

    Returns:
        A deep copy of ``config`` with the schema defaults filled in.

    Raises:
        ConfigError: every problem at once, one ``key.path: expectation`` each.
    """
    filled = copy.deepcopy(dict(config))
    known = list(known_cases) if known_cases is not None else None
    case_keys = pde_keys(known_cases)
    validator = cached_validator(Path(schema_path) if schema_path else default_schema_path())
    semantic = (semantic_problems(filled, known_cases if isinstance(known_cases, Mapping)
                                  else known)
                + pde_key_problems(filled, case_keys) + run_name_problems(filled))
    unknown_top = {path for path, _ in semantic if path in filled and path not in GLOBAL_KEYS}
    schema_problems = _schema_problems(validator, filled, unknown_top)
    # after the schema filled the defaults:
    semantic += chance_problems(filled) + family_problems(
        filled, config, case_families(known_cases)) + smpc_problems(filled, known_cases)
    semantic += xi_space_problems(filled, known_cases, rule_size)
    schema_paths = {path for path, _ in schema_problems}
    problems = [message for _, message in schema_problems]
    problems += [message for path, message in semantic
                 if path not in schema_paths or path in unknown_top]
    if problems:
        raise ConfigError(list(dict.fromkeys(problems)))
    return filled
