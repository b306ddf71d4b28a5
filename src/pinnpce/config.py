"""The validated configuration: load, check, and cut into the exact params of each stage.

``config/config.yaml`` has global keys (``seed``, ``device``, ``cases``) and one
section per case (``burgers``, ``kdv``, ``ns`` or a case you add), each with the
sub-sections ``pde, quadrature, pce, grid, pinn, reference, decay, validate,
smpc, baseline``. Its JSON Schema is ``workflow/schemas/config.schema.yaml``,
which ``$ref``-s one file per sub-section in ``workflow/schemas/sections/``.

* :func:`load_config` reads one or more YAML files (later ones deep-merged over
  earlier ones, as ``snakemake --configfile a.yaml b.yaml`` does), fills the
  schema defaults and validates.
* :func:`validate_config` reports EVERY problem in one line, each with its key
  path and what was expected, e.g.
  ``config error: burgers.pinn.epochs: expected integer >= 1, got 'many'``;
  beyond the schema it checks the projection order against the quadrature
  (2P <= 2N_s - 1), inverted/negative ranges, bounds with lower > upper, a
  zero horizon, risk levels δ outside (0, 1), an enabled chance constraint without a
  bound, NaN/Inf values and case names without a PDE
  module (``known_cases``: the CLI and Snakefile pass ``pinnpce.pdes.CASES``).
* :func:`fill_section` validates one case sub-section and fills its schema defaults:
  what a stage does before it builds its frozen settings object;
* :func:`stage_params` is the one dict a stage receives (docs/INTERFACES.md);
  :func:`artifact_paths` names every path of every rule, used by both the
  Snakemake rules and the CLI.

This module is a leaf: it imports nothing else of the package.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

__all__ = [
    "ConfigError",
    "GLOBAL_KEYS",
    "SECTIONS",
    "STAGES",
    "CASE_STAGES",
    "STAGE_DIRS",
    "RULE_NAMES",
    "default_schema_path",
    "missing_section_schemas",
    "load_config",
    "load_yaml",
    "merge_configs",
    "validate_config",
    "fill_section",
    "global_defaults",
    "global_param",
    "stage_params",
    "artifact_paths",
    "params_json",
    "config_reference_markdown",
    "update_config_readme",
]


class ConfigError(ValueError):
    """An invalid configuration. ``problems`` lists each one (key path: what is wrong)."""

    def __init__(self, problems: Sequence[str], source: str | None = None) -> None:
        self.problems = list(problems)
        where = f" in {source}" if source else ""
        super().__init__(f"config error{where}: " + "; ".join(self.problems))


#: Top-level keys that are not case sections.
GLOBAL_KEYS: tuple[str, ...] = ("seed", "device", "cases", "paper_values")

#: The sub-sections of every case section (each has a schema in workflow/schemas/sections/).
SECTIONS: tuple[str, ...] = (
    "pde", "quadrature", "pce", "grid", "pinn", "reference", "decay", "validate", "smpc",
    "baseline",
)

#: Per-case stages, in pipeline order, then the whole-config stages.
CASE_STAGES: tuple[str, ...] = (
    "train", "reference", "project", "decay", "validate", "smpc", "baseline", "actuator_sweep",
)
STAGES: tuple[str, ...] = (*CASE_STAGES, "figures", "tables")

#: results/<case>/<dir>/ of each per-case stage.
STAGE_DIRS: dict[str, str] = {
    "train": "pinn", "reference": "reference", "project": "pce", "decay": "decay",
    "validate": "validation", "smpc": "smpc", "baseline": "baseline",
    "actuator_sweep": "actuators",
}

#: Snakemake rule name of each stage (DESIGN.md's pipeline arrows).
RULE_NAMES: dict[str, str] = {
    "train": "train_pinn", "reference": "reference", "project": "project_pce",
    "decay": "decay_check", "validate": "validate", "smpc": "smpc",
    "baseline": "mc_smpc_baseline", "actuator_sweep": "actuator_sweep", "figures": "figures",
    "tables": "tables",
}

#: Which config pieces each per-case stage reads (docs/INTERFACES.md, "Stage functions").
#: Case sub-sections by name; ``seed``/``device`` are the global keys.
_STAGE_KEYS: dict[str, tuple[str, ...]] = {
    "train": ("pde", "pinn", "quadrature", "seed", "device"),
    "reference": ("pde", "quadrature", "grid", "reference"),
    "project": ("pde", "pce", "grid"),
    "decay": ("pde", "decay", "grid", "reference"),
    "validate": ("pde", "pce", "grid", "validate", "seed"),
    "smpc": ("pde", "pce", "smpc", "seed"),
    "baseline": ("pde", "pce", "smpc", "baseline", "seed"),
    "actuator_sweep": ("pde", "pce", "smpc", "seed"),
}

#: Keys of a section a stage does not read (left out of its params, so an edit there does
#: not rerun it): ``smpc.actuators`` is the actuator sweep's alone; the sweep runs no chance
#: constraint and no verification loop.
_STAGE_EXCLUDES: dict[str, dict[str, tuple[str, ...]]] = {
    "smpc": {"smpc": ("actuators",)},
    "baseline": {"smpc": ("actuators",)},
    "actuator_sweep": {"smpc": ("chance", "verification")},
}


def _stage_section(stage: str, key: str, value: Any) -> Any:
    """``value`` of section ``key`` as ``stage`` reads it (:data:`_STAGE_EXCLUDES` removed)."""
    drop = _STAGE_EXCLUDES.get(stage, {}).get(key, ())
    if not drop or not isinstance(value, Mapping):
        return value
    return {k: v for k, v in value.items() if k not in drop}

#: The ``<case>.pde`` shape keys of each parameter family (pinnpce.pdes.PARAMETER_FAMILIES).
_FAMILY_SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "jacobi": ("jacobi_alpha", "jacobi_beta"), "laguerre": ("laguerre_shape",),
}
#: Range keys whose values must be positive (physical parameters).
_POSITIVE_RANGES = ("nu_range",)
#: Pairs of keys that bound one quantity from below and above.
_BOUND_SUFFIXES = (("_min", "_max"), ("_lower", "_upper"), ("_lo", "_hi"))


# --------------------------------------------------------------------------- loading

def default_schema_path() -> Path:
    """``workflow/schemas/config.schema.yaml`` of the source tree this module lives in."""
    return Path(__file__).resolve().parents[2] / "workflow" / "schemas" / "config.schema.yaml"


def load_yaml(path: str | Path) -> dict[str, Any]:
    """One YAML mapping from ``path`` (a clear :class:`ConfigError` if unreadable)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError([f"cannot read {path}: {err.strerror}"]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError([f"{path}:{where}: YAML syntax error: {problem}"]) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError([f"{path}: expected a mapping at the top level, got {_kind(data)}"])
    return data


def merge_configs(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge: mappings merge key by key, anything else in ``override`` replaces ``base``.

    The same rule as ``snakemake --configfile base.yaml override.yaml`` (ablations).
    """
    merged = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge_configs(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def load_config(
    paths: str | Path | Iterable[str | Path],
    *,
    known_cases: Iterable[str] | Mapping[str, Any] | None = None,
    schema_path: str | Path | None = None,
) -> dict[str, Any]:
    """Read, merge (left to right), fill defaults and validate config file(s).

    Returns the validated config with the schema's defaults filled in.
    Raises :class:`ConfigError` listing every problem, with the file names.
    """
    if isinstance(paths, str | Path):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise ConfigError(["no config file given"])
    merged: dict[str, Any] = {}
    for path in paths:
        merged = merge_configs(merged, load_yaml(path))
    try:
        return validate_config(merged, known_cases=known_cases, schema_path=schema_path)
    except ConfigError as err:
        raise ConfigError(err.problems, source=" + ".join(str(p) for p in paths)) from None


# --------------------------------------------------------------------------- schema

def _filling_validator_class() -> Any:
    """Draft 2020-12 validator class that fills each property's ``default`` as it validates."""
    from jsonschema import Draft202012Validator, validators

    validate_properties = Draft202012Validator.VALIDATORS["properties"]

    def properties_with_defaults(validator: Any, properties: Any, instance: Any,
                                 schema: Any) -> Any:
        if isinstance(instance, dict):
            for name, subschema in properties.items():
                if isinstance(subschema, dict) and "default" in subschema:
                    instance.setdefault(name, copy.deepcopy(subschema["default"]))
        yield from validate_properties(validator, properties, instance, schema)

    return validators.extend(Draft202012Validator, {"properties": properties_with_defaults})


def _schema_validator(schema_path: Path) -> Any:
    """A Draft 2020-12 validator that fills ``default`` values and resolves relative ``$ref``."""
    from referencing import Registry, Resource
    from referencing.jsonschema import DRAFT202012

    if not schema_path.is_file():
        raise ConfigError([f"schema file {schema_path} not found (pass schema_path=)"])
    schema = load_yaml(schema_path)
    schema["$id"] = schema_path.resolve().as_uri()

    def retrieve(uri: str) -> Resource:
        from urllib.parse import urlparse
        from urllib.request import url2pathname

        file = Path(url2pathname(urlparse(uri).path))
        if not file.is_file():
            if file.parent.name == "sections" and file.name.endswith(".schema.yaml"):
                # A stage whose section schema is not written yet: accept any mapping
                # (see missing_section_schemas) rather than refuse every config.
                return Resource.from_contents(
                    {"type": "object", "description": f"{file.name} not written yet"},
                    default_specification=DRAFT202012)
            raise ConfigError([
                f"schema {schema_path.name} refers to {file.name}, which does not exist "
                f"in {file.parent}"
            ])
        contents = load_yaml(file)
        # Without its own "$schema", the section is validated by this (default-filling)
        # validator class; with it, jsonschema would switch to the plain Draft 2020-12 one.
        contents.pop("$schema", None)
        return Resource.from_contents(contents, default_specification=DRAFT202012)

    filling = _filling_validator_class()
    registry: Any = Registry(retrieve=retrieve)
    # Resolve every section once, now: `referencing` would otherwise re-read the
    # file on each $ref lookup (one per case and section).
    sections = schema_path.parent / "sections"
    for name in SECTIONS:
        uri = (sections / f"{name}.schema.yaml").resolve().as_uri()
        registry = registry.with_resource(uri, retrieve(uri))
    return filling(schema, registry=registry)


_VALIDATORS: dict[tuple[Any, ...], Any] = {}


def _cached_validator(schema_path: Path) -> Any:
    """:func:`_schema_validator`, rebuilt only when a schema file changes (mtime, size)."""
    files = [schema_path, *sorted((schema_path.parent / "sections").glob("*.yaml"))]
    key = tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files if f.is_file())
    if key not in _VALIDATORS:
        _VALIDATORS.clear()
        _VALIDATORS[key] = _schema_validator(schema_path)
    return _VALIDATORS[key]


_SECTION_VALIDATORS: dict[tuple[Any, ...], Any] = {}


def fill_section(name: str, section: Mapping[str, Any] | None, *, where: str | None = None,
                 schema_path: str | Path | None = None) -> dict[str, Any]:
    """One case sub-section validated against its schema, with the schema's defaults filled.

    What a stage does before building its settings object (``<Settings>.from_section``):
    the schema ``workflow/schemas/sections/<name>.schema.yaml`` is the one place the
    section's defaults are written. Idempotent (a filled section comes back equal).

    Args:
        name: one of :data:`SECTIONS` (``"smpc"``, ``"reference"``, ...).
        section: the section as given (``None`` = empty).
        where: key path prefix of messages (default ``name``), e.g. ``"burgers.smpc"``.
        schema_path: the top-level schema (default: :func:`default_schema_path`).

    Raises:
        ConfigError: every problem at once, each with its key path.
    """
    if name not in SECTIONS:
        raise ConfigError([f"unknown config section {name!r}; sections: {', '.join(SECTIONS)}"])
    file = Path(schema_path or default_schema_path()).parent / "sections" / f"{name}.schema.yaml"
    if not file.is_file():
        raise ConfigError([f"section {name!r} has no schema {file}"])
    key = (str(file), file.stat().st_mtime_ns, file.stat().st_size)
    if key not in _SECTION_VALIDATORS:
        schema = load_yaml(file)
        schema.pop("$schema", None)
        _SECTION_VALIDATORS[key] = _filling_validator_class()(schema)
    filled = copy.deepcopy(dict(section or {}))
    prefix = tuple((where or name).split("."))
    errors = sorted(_SECTION_VALIDATORS[key].iter_errors(filled),
                    key=lambda e: [str(p) for p in e.path])
    problems = [_schema_problem(error, prefix)[1] for error in errors]
    if problems:
        raise ConfigError(list(dict.fromkeys(problems)))
    return filled


def missing_section_schemas(schema_path: str | Path | None = None) -> list[str]:
    """Section names whose ``workflow/schemas/sections/<name>.schema.yaml`` does not exist.

    Such a section is accepted unvalidated (any mapping, no defaults filled); the
    Snakefile warns about each one. Empty once every stage owner wrote its schema.
    """
    folder = Path(schema_path or default_schema_path()).parent / "sections"
    return [name for name in SECTIONS if not (folder / f"{name}.schema.yaml").is_file()]


def _path_text(path: Iterable[Any]) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "(top level)"


def _kind(value: Any) -> str:
    return {
        bool: "boolean", int: "integer", float: "number", str: "string", list: "array",
        dict: "object", type(None): "null",
    }.get(type(value), type(value).__name__)


def _describe(schema: Mapping[str, Any]) -> str:
    """What a (sub)schema expects, in words: ``integer >= 1``, ``one of ['cpu', 'cuda']``."""
    parts: list[str] = []
    kind = schema.get("type")
    if isinstance(kind, list):
        parts.append(" or ".join(kind))
    elif kind == "array":
        items = schema.get("items", {})
        n_min, n_max = schema.get("minItems"), schema.get("maxItems")
        count = (f"{n_min} " if n_min is not None and n_min == n_max
                 else f"at least {n_min} " if n_min else "")
        item = _describe(items) if isinstance(items, dict) and items else "item"
        parts.append(f"array of {count}{item}{'s' if item.isalpha() else ''}".replace(
            "array of 1 ", "array of one "))
    elif kind and "enum" not in schema:
        parts.append(kind)
    if "enum" in schema:
        parts.append(f"one of {schema['enum']}")
    if "const" in schema:
        parts.append(f"equal to {schema['const']!r}")
    for keyword, sign in (("minimum", ">="), ("exclusiveMinimum", ">"),
                          ("maximum", "<="), ("exclusiveMaximum", "<")):
        if keyword in schema:
            parts.append(f"{sign} {schema[keyword]}")
    if "pattern" in schema:
        parts.append(f"matching {schema['pattern']}")
    if "minLength" in schema:
        parts.append(f"of length >= {schema['minLength']}")
    return " ".join(parts) or "a valid value"


def _schema_problem(error: Any, prefix: Sequence[str] = ()) -> tuple[str, str]:
    """(key path, one-line message) of a jsonschema ValidationError (paths after ``prefix``)."""
    path = [*prefix, *error.absolute_path]
    where = _path_text(path)
    instance = error.instance
    if error.validator == "additionalProperties" and isinstance(instance, dict):
        allowed = list(error.schema.get("properties", {}))
        extra = [k for k in instance if k not in allowed]
        hints = []
        for key in extra:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hints.append(f"{_path_text([*path, key])}: unknown key"
                         + (f" (did you mean {close[0]!r}?)" if close else "")
                         + f"; allowed: {', '.join(allowed) or 'none'}")
        return where, "; ".join(hints)
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        return where, f"{_path_text([*path, missing])}: missing required key"
    if error.validator == "uniqueItems":
        return where, f"{where}: items must be unique, got {instance!r}"
    if error.validator in ("type", "enum", "const", "minimum", "maximum", "exclusiveMinimum",
                           "exclusiveMaximum", "pattern", "minItems", "maxItems", "minLength"):
        return where, f"{where}: expected {_describe(error.schema)}, got {instance!r}"
    return where, f"{where}: {error.message}"


# --------------------------------------------------------------------------- semantics

def _walk(section: Any, path: tuple[str, ...]) -> Iterable[tuple[tuple[str, ...], str, Any]]:
    """Every (parent path, key, value) in nested mappings."""
    if isinstance(section, dict):
        for key, value in section.items():
            yield path, str(key), value
            yield from _walk(value, (*path, str(key)))


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _semantic_problems(config: Mapping[str, Any],
                       known_cases: Sequence[str] | None) -> list[tuple[str, str]]:
    problems: list[tuple[str, str]] = []
    cases = config.get("cases") if isinstance(config.get("cases"), list) else []
    case_keys = [k for k in config if k not in GLOBAL_KEYS]
    for index, name in enumerate(cases):
        if not isinstance(name, str):
            continue
        if known_cases is not None and name not in known_cases:
            close = difflib.get_close_matches(name, list(known_cases), n=1)
            problems.append((f"cases[{index}]", (
                f"cases[{index}]: {name!r} has no PDE module"
                + (f" (did you mean {close[0]!r}?)" if close else "")
                + f"; known cases: {', '.join(known_cases)} (add a module to pinnpce/pdes "
                "and register it in CASES)")))
        elif name not in config:
            problems.append((f"cases[{index}]", (
                f"cases[{index}]: {name!r} is listed but the config has no {name!r} section "
                "(copy another case's section as a template)")))
    if known_cases is not None:
        for key in case_keys:
            if key not in known_cases:
                close = difflib.get_close_matches(key, [*GLOBAL_KEYS, *known_cases], n=1)
                problems.append((key, (
                    f"{key}: unknown top-level key"
                    + (f" (did you mean {close[0]!r}?)" if close else "")
                    + f"; top-level keys are {', '.join(GLOBAL_KEYS)} and case sections "
                    f"({', '.join(known_cases)})")))
    for case in case_keys:
        section = config.get(case)
        if not isinstance(section, dict):
            continue
        problems += _order_vs_nodes(case, section)
        problems += _value_problems(case, section)
    return problems


def _order_vs_nodes(case: str, section: Mapping[str, Any]) -> list[tuple[str, str]]:
    """N_s Gauss nodes are exact to degree 2N_s - 1: projecting order P needs 2P <= 2N_s - 1."""
    checks = [(("pce", "order"), ("quadrature", "n_nodes")),
              (("decay", "max_degree"), ("decay", "n_nodes"))]
    problems = []
    for (order_sec, order_key), (nodes_sec, nodes_key) in checks:
        order = (section.get(order_sec) or {}).get(order_key) if isinstance(
            section.get(order_sec), dict) else None
        nodes = (section.get(nodes_sec) or {}).get(nodes_key) if isinstance(
            section.get(nodes_sec), dict) else None
        if isinstance(order, int) and isinstance(nodes, int) and not isinstance(order, bool) \
                and nodes >= 1 and 2 * order > 2 * nodes - 1:
            order_path = f"{case}.{order_sec}.{order_key}"
            nodes_path = f"{case}.{nodes_sec}.{nodes_key}"
            problems.append((order_path, (
                f"{order_path} = {order} is too large for {nodes_path} = {nodes}: "
                f"N_s Gauss nodes integrate exactly to degree 2N_s - 1 = {2 * nodes - 1} and "
                f"projecting order P needs 2P = {2 * order} <= 2N_s - 1; set {nodes_path} >= "
                f"{order + 1} or {order_path} <= {nodes - 1}")))
    return problems


def _family_problems(case: str, section: Mapping[str, Any]) -> list[tuple[str, str]]:
    """pde.family against quadrature.family, and the shape keys each family needs.

    A missing ``quadrature.family`` is the schema default ``legendre``; the shape-key
    ranges (alpha, beta > -1, shape > 0) are the schema's.
    """
    pde, quadrature = section.get("pde"), section.get("quadrature")
    pde = pde if isinstance(pde, dict) else {}
    quadrature = quadrature if isinstance(quadrature, dict) else {}
    problems = []
    if "family" in pde and pde["family"] != quadrature.get("family", "legendre"):
        problems.append((f"{case}.pde.family", (
            f"{case}.pde.family = {pde['family']!r} differs from {case}.quadrature.family = "
            f"{quadrature.get('family', 'legendre')!r}"
            f"{'' if 'family' in quadrature else ' (the default)'}: the quadrature must match "
            f"the distribution of xi; set both")))
    family = pde.get("family", "legendre")
    needed = _FAMILY_SHAPE_KEYS.get(family, ()) if isinstance(family, str) else ()
    for key in sorted({k for keys in _FAMILY_SHAPE_KEYS.values() for k in keys}):
        where = f"{case}.pde.{key}"
        if key in needed and key not in pde:
            problems.append((where, (
                f"{where}: missing; family {family} needs "
                f"{' and '.join(f'{case}.pde.{k}' for k in needed)}")))
        elif key in pde and key not in needed:
            problems.append((where, (
                f"{where}: applies only to family {key.partition('_')[0]}, but {case}.pde.family "
                f"is {family!r}; remove the key or change the family")))
    return problems


def _value_problems(case: str, section: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Families, ranges, bounds, horizons and risk levels anywhere inside one case section."""
    problems = _family_problems(case, section)
    for parent, key, value in _walk(section, (case,)):
        where = ".".join((*parent, key))
        items = value if isinstance(value, list) else [value]
        if any(isinstance(v, float) and not math.isfinite(v) for v in items):
            problems.append((where, f"{where}: must be a finite number, got {value!r}"))
            continue
        pair = isinstance(value, list) and len(value) == 2 and all(map(_is_number, value))
        if pair and (key.endswith("_range") or key.endswith("bounds")):
            low, high = value
            strict = key.endswith("_range")
            if (low >= high) if strict else (low > high):
                relation = "below" if strict else "at most"
                problems.append((where, (
                    f"{where}: lower end {low} must be {relation} the upper end {high} "
                    "(write [low, high])")))
            elif key in _POSITIVE_RANGES and low <= 0:
                problems.append((where, f"{where}: must be positive, got [{low}, {high}]"))
        if key == "horizon" or key.endswith("_horizon"):
            if _is_number(value) and value < 1:
                problems.append((where, (
                    f"{where}: the prediction horizon must be at least 1 step, got {value}")))
        if key == "delta" or key.endswith("_delta") or key == "deltas":
            values = value if isinstance(value, list) else [value]
            bad = [v for v in values if _is_number(v) and not 0 < v < 1]
            if bad:
                problems.append((where, (
                    f"{where}: risk level delta must lie in the open interval (0, 1), "
                    f"got {bad[0] if not isinstance(value, list) else value}")))
        for low_suffix, high_suffix in _BOUND_SUFFIXES:
            if key.endswith(low_suffix) or key == low_suffix.lstrip("_"):
                partner = key[: -len(low_suffix)] + high_suffix if key.endswith(
                    low_suffix) else high_suffix.lstrip("_")
                parent_section = _get(section, parent[1:])
                high = parent_section.get(partner) if isinstance(parent_section, dict) else None
                if _is_number(value) and _is_number(high) and value > high:
                    high_where = ".".join((*parent, partner))
                    problems.append((where, (
                        f"{where} = {value} is above {high_where} = {high}: "
                        "the lower bound must not exceed the upper bound")))
    return problems


def _chance_problems(filled: Mapping[str, Any]) -> list[tuple[str, str]]:
    """An enabled chance constraint without a bound, in a config the schema has filled."""
    problems = []
    for case, section in filled.items():
        if case in GLOBAL_KEYS or not isinstance(section, dict):
            continue
        smpc = section.get("smpc")
        chance = smpc.get("chance") if isinstance(smpc, dict) else None
        if not isinstance(chance, dict) or chance.get("enabled") is not True:
            continue
        if chance.get("upper") is None and chance.get("lower") is None:
            where = f"{case}.smpc.chance"
            problems.append((where, (
                f"{where}: the chance constraint is enabled (the default) but has no bound: "
                f"set {where}.upper and/or .lower (and .sensors, the x positions, for a field "
                f"state), or {where}.enabled: false")))
    return problems


def _case_lengths(case_class: Any, section: Mapping[str, Any]) -> tuple[float, ...] | None:
    """The periodic box lengths of a case (its class built with ``<case>.pde``), if it builds."""
    pde = section.get("pde") if isinstance(section.get("pde"), dict) else {}
    try:
        lengths = case_class(**pde).lengths
        return tuple(float(v) for v in lengths)
    except Exception:  # a bad pde override is reported by _pde_key_problems / the stage
        return None


def _smpc_problems(config: Mapping[str, Any], known_cases: Any) -> list[tuple[str, str]]:
    """``<case>.smpc`` checks that need the case: sensor positions inside the domain [0, L]
    (``measurement.positions``, ``chance.sensors``), point sensors only on a 1D domain,
    actuator sweeps only for cases with actuator shapes, distinct counts, uniform = 1."""
    if not isinstance(known_cases, Mapping):
        return []
    problems = []
    for case, case_class in known_cases.items():
        section = config.get(case)
        smpc = section.get("smpc") if isinstance(section, dict) else None
        if not isinstance(smpc, dict):
            continue
        lengths = _case_lengths(case_class, section)
        measurement = smpc.get("measurement") if isinstance(smpc.get("measurement"), dict) else {}
        chance = smpc.get("chance") if isinstance(smpc.get("chance"), dict) else {}
        if measurement.get("sensors") == "points" and lengths is not None and len(lengths) != 1:
            where = f"{case}.smpc.measurement.sensors"
            problems.append((where, f"{where}: point sensors need a 1D field state; the {case} "
                                    "state is measured as a whole (sensors: full)"))
        for where, values in ((f"{case}.smpc.measurement.positions", measurement.get("positions")),
                              (f"{case}.smpc.chance.sensors", chance.get("sensors"))):
            if not isinstance(values, list) or lengths is None or len(lengths) != 1:
                continue
            outside = [v for v in values if _is_number(v) and not 0.0 <= v <= lengths[0]]
            if outside:
                problems.append((where, (
                    f"{where}: position(s) {outside} lie outside the domain [0, {lengths[0]:g}] "
                    f"of {case}; give x inside it")))
        actuators = smpc.get("actuators") if isinstance(smpc.get("actuators"), dict) else {}
        sweep = actuators.get("sweep")
        if not isinstance(sweep, list) or not sweep:
            continue
        where = f"{case}.smpc.actuators.sweep"
        if not callable(getattr(case_class, "actuator_shapes", None)):
            problems.append((where, f"{where}: case {case} has no actuator shapes (its state is "
                                    "not a field over x): remove the sweep"))
            continue
        counts = []
        for i, item in enumerate(sweep):
            if not isinstance(item, dict):
                continue
            count = item.get("count", 1)
            if item.get("kind") == "uniform" and count != 1:
                problems.append((f"{where}[{i}]", (
                    f"{where}[{i}]: the uniform input is one actuator; drop count or set 1")))
            counts.append(1 if item.get("kind") == "uniform" else count)
        if len(set(map(str, counts))) != len(counts):
            problems.append((where, (
                f"{where}: actuator counts must be distinct (metrics <case>.actuators.m<count>),"
                f" got {counts}")))
    return problems


def _pde_keys(known_cases: Any) -> dict[str, list[str]]:
    """Accepted ``<case>.pde`` keys: the dataclass fields of each case class, when given.

    ``known_cases`` may be ``pinnpce.pdes.CASES`` (name -> case dataclass); a plain
    list of names gives no per-case keys.
    """
    if not isinstance(known_cases, Mapping):
        return {}
    keys = {}
    for name, cls in known_cases.items():
        if dataclasses.is_dataclass(cls):
            keys[name] = [f.name for f in dataclasses.fields(cls) if f.name != "name"]
    return keys


def _pde_key_problems(config: Mapping[str, Any],
                      pde_keys: Mapping[str, Sequence[str]]) -> list[tuple[str, str]]:
    """``<case>.pde`` keys the case's dataclass does not have (``get_case`` would refuse them)."""
    problems = []
    for case, allowed in pde_keys.items():
        section = config.get(case)
        pde = section.get("pde") if isinstance(section, dict) else None
        if not isinstance(pde, dict):
            continue
        for key in pde:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), list(allowed), n=1)
                where = f"{case}.pde.{key}"
                problems.append((where, (
                    f"{where}: the {case} case has no parameter {key!r}"
                    + (f" (did you mean {close[0]!r}?)" if close else "")
                    + f"; accepted: {', '.join(allowed)}")))
    return problems


def _get(section: Mapping[str, Any], path: Sequence[str]) -> Any:
    for key in path:
        section = section.get(key) if isinstance(section, dict) else None
    return section


def validate_config(
    config: Mapping[str, Any],
    *,
    known_cases: Iterable[str] | Mapping[str, Any] | None = None,
    schema_path: str | Path | None = None,
) -> dict[str, Any]:
    """Validate ``config`` against the schema and the semantic rules; fill defaults.

    Args:
        config: the merged config mapping (not modified).
        known_cases: case names that have a PDE module; pass ``pinnpce.pdes.CASES``
            (name -> case dataclass) to also check ``<case>.pde`` keys against the
            case's fields; ``None`` skips both checks.
        schema_path: the top-level schema (default: :func:`default_schema_path`).

    Returns:
        A deep copy of ``config`` with the schema defaults filled in.

    Raises:
        ConfigError: every problem at once, one ``key.path: expectation`` each.
    """
    filled = copy.deepcopy(dict(config))
    known = list(known_cases) if known_cases is not None else None
    pde_keys = _pde_keys(known_cases)
    validator = _cached_validator(Path(schema_path) if schema_path else default_schema_path())
    semantic = _semantic_problems(filled, known) + _pde_key_problems(filled, pde_keys)
    semantic += _smpc_problems(filled, known_cases)
    unknown_top = {path for path, _ in semantic if path in filled and path not in GLOBAL_KEYS}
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
        schema_problems.append(_schema_problem(error))
    semantic += _chance_problems(filled)  # after the schema filled the defaults
    schema_paths = {path for path, _ in schema_problems}
    problems = [message for _, message in schema_problems]
    problems += [message for path, message in semantic
                 if path not in schema_paths or path in unknown_top]
    if problems:
        raise ConfigError(list(dict.fromkeys(problems)))
    return filled


# --------------------------------------------------------------------------- stages

def _case_section(config: Mapping[str, Any], case: str) -> Mapping[str, Any]:
    cases = config.get("cases", [])
    if case not in config or not isinstance(config[case], Mapping):
        raise ConfigError([
            f"case {case!r} has no section in the config (cases: {', '.join(map(str, cases))})"
        ])
    return config[case]


def _figure_sections(config: Mapping[str, Any],
                     needs: Sequence[tuple[str, str]]) -> dict[str, dict[str, Any]]:
    """Per needed case, the config sections read by the stages whose artifacts a figure draws.

    Plus ``pce`` where the figure draws a decay artifact (the plot marks the order P).
    An edit to any other section leaves the figure's params, hence the figure, alone.
    """
    sections: dict[str, dict[str, Any]] = {}
    for case, stage in needs:
        if stage not in _STAGE_KEYS:
            raise ConfigError([f"figure needs unknown stage {stage!r}; stages: "
                               f"{', '.join(CASE_STAGES)}"])
        wanted = [key for key in _STAGE_KEYS[stage] if key not in GLOBAL_KEYS]
        if stage == "decay":
            wanted.append("pce")
        case_section = _case_section(config, case)
        chosen = sections.setdefault(case, {})
        for key in wanted:
            value = _stage_section(stage, key, case_section.get(key, {}))
            if key in chosen and isinstance(chosen[key], Mapping) and isinstance(value, Mapping):
                value = {**chosen[key], **value}  # two stages of one section: what either reads
            chosen[key] = value
    return {case: dict(sorted(chosen.items())) for case, chosen in sections.items()}


def stage_params(config: Mapping[str, Any], case: str | None, stage: str, *,
                 figure: str | None = None,
                 figure_cases: Sequence[str] | None = None,
                 figure_needs: Sequence[tuple[str, str]] | None = None) -> dict[str, Any]:
    """The exact params dict a stage receives (docs/INTERFACES.md, "Stage functions").

    Per-case stages get the case sub-sections they read plus ``seed``/``device``
    where listed; ``pce`` params are ``{"order": P, "family": ..., "n_nodes": N_s}``
    (the quadrature rides along because the projection needs it).
    ``figures`` (one job per figure) gets ``{"figure": name, "cases": [...],
    <case>: {<section>: ...}}``: with ``figure_needs`` (the ``(case, stage)``
    pairs it draws, ``pinnpce.stages.figures.FIGURES``) only the sections those
    stages read (see :func:`_figure_sections`), so an SMPC edit redraws only the
    figures of SMPC artifacts; without it, the whole sections of ``figure_cases``
    (default all). ``tables`` gets ``{"cases", "seed", "paper_values", <case>: <section>}``
    for every case (the scaling table is regenerated from the config).
    Nothing else: an edit elsewhere does not change these params, so Snakemake
    reruns exactly the rules whose params changed.
    """
    if stage == "figures":
        if not figure:
            raise ConfigError(["stage 'figures' needs a figure name"])
        if figure_needs is not None:
            sections = _figure_sections(config, figure_needs)
            return copy.deepcopy({"figure": figure, "cases": sorted(sections), **sections})
        cases = list(figure_cases if figure_cases is not None else config.get("cases", []))
        return copy.deepcopy({"figure": figure, "cases": cases,
                              **{name: _case_section(config, name) for name in cases}})
    if stage == "tables":
        cases = list(config.get("cases", []))
        return copy.deepcopy({
            "cases": cases, "seed": _global(config, "seed"),
            "paper_values": _global(config, "paper_values"),
            **{name: _case_section(config, name) for name in cases},
        })
    if stage not in _STAGE_KEYS:
        raise ConfigError([f"unknown stage {stage!r}; stages: {', '.join(STAGES)}"])
    if case is None:
        raise ConfigError([f"stage {stage!r} needs a case"])
    section = _case_section(config, case)
    params: dict[str, Any] = {}
    for key in _STAGE_KEYS[stage]:
        if key in GLOBAL_KEYS:
            params[key] = _global(config, key)
        elif key == "pce":
            quadrature = fill_section("quadrature", section.get("quadrature"),
                                      where=f"{case}.quadrature")
            params["pce"] = {
                **section.get("pce", {}),
                "family": quadrature["family"],
                "n_nodes": quadrature["n_nodes"],
            }
        else:
            params[key] = _stage_section(stage, key, section.get(key, {}))
    return copy.deepcopy(params)


def global_defaults(schema_path: str | Path | None = None) -> dict[str, Any]:
    """The defaults of the top-level keys (``seed``, ``device``, ``paper_values``), read from
    the top-level schema (the one place they are written)."""
    top = load_yaml(Path(schema_path or default_schema_path()))
    return {key: copy.deepcopy(spec["default"])
            for key, spec in (top.get("properties") or {}).items()
            if isinstance(spec, dict) and "default" in spec}


def _global(config: Mapping[str, Any], key: str) -> Any:
    """``config[key]``, or the schema's default of that top-level key."""
    return config[key] if key in config else global_defaults()[key]


def global_param(params: Mapping[str, Any], key: str) -> Any:
    """A top-level key of a stage's params (``seed``, ``device``): the given value, or the
    schema's default where a caller of the stage left it out."""
    return params[key] if key in params else global_defaults()[key]


def params_json(params: Mapping[str, Any]) -> str:
    """Canonical JSON of a params dict (sorted keys): what rules pass on the command line."""
    return json.dumps(params, sort_keys=True, separators=(",", ":"))


def _stage_files(case: str, stage: str, root: Path) -> dict[str, Path]:
    base = root / case / STAGE_DIRS[stage]
    return {
        "train": {"model": base / "model.pt", "log_h5": base / "train_log.h5"},
        "reference": {"fields": base / "reference.h5"},
        "project": {"fields": base / "fields.h5"},
        "decay": {"decay": base / "decay.h5"},
        "validate": {"validation": base / "validation.h5"},
        "smpc": {"closed_loop": base / "closed_loop.h5"},
        "baseline": {"baseline": base / "mc_smpc.h5"},
        "actuator_sweep": {"sweep": base / "actuator_sweep.h5"},
    }[stage] | {"metrics": base / "metrics.json"}


#: Inputs of each per-case stage: input name -> (producing stage, its output name).
STAGE_INPUTS: dict[str, dict[str, tuple[str, str]]] = {
    "train": {},
    "reference": {},
    "project": {"model": ("train", "model")},
    "decay": {"model": ("train", "model")},
    "validate": {"model": ("train", "model"), "fields": ("project", "fields"),
                 "reference": ("reference", "fields")},
    "smpc": {"fields": ("project", "fields"), "reference": ("reference", "fields")},
    "baseline": {"fields": ("project", "fields")},
    "actuator_sweep": {"fields": ("project", "fields"), "reference": ("reference", "fields")},
}

def conditional_inputs(config: Mapping[str, Any], case: str | None, stage: str,
                       results: str | Path = "results") -> dict[str, Path]:
    """Inputs a per-case stage reads only under some settings (beyond :data:`STAGE_INPUTS`).

    * ``smpc``: ``budget`` = ``<results>/<case>/validation/validation.h5`` when the case's
      ``smpc.chance.epsilon_p`` is ``budget`` (ε_P is then read from the error budget), so
      that Snakemake runs ``validate`` first and reruns ``smpc`` when it changes.

    The Snakemake rules and the standalone CLI both add these to :func:`artifact_paths`.
    """
    if stage != "smpc" or case is None:
        return {}
    chance = (stage_params(config, case, "smpc").get("smpc") or {}).get("chance") or {}
    if chance.get("epsilon_p") == "budget":
        return {"budget": _stage_files(case, "validate", Path(results))["validation"]}
    return {}


#: Files of the tables stage under results/tables/.
TABLE_FILES: dict[str, str] = {
    "metrics": "metrics.json",
    "paper_comparison_md": "paper_comparison.md",
    "paper_comparison_csv": "paper_comparison.csv",
    "paper_comparison_tex": "paper_comparison.tex",
    "scaling_parameters_md": "scaling_parameters.md",
    "scaling_parameters_tex": "scaling_parameters.tex",
    "timing_md": "timing.md",
}


def artifact_paths(
    case: str | None,
    stage: str,
    results: str | Path = "results",
    *,
    cases: Sequence[str] = (),
    figure: str | None = None,
    figure_inputs: Sequence[tuple[str, str]] = (),
    paper_values: str | Path | None = None,
) -> dict[str, Any]:
    """Every path of one job: ``{"inputs": {...}, "outputs": {...}, "log": p, "benchmark": p}``.

    The one place that names files (DESIGN.md artifact contract); the Snakemake
    rules and the standalone CLI both call it.

    Args:
        case: the case wildcard (``None`` for ``figures``/``tables``).
        stage: one of :data:`STAGES`.
        results: the results folder.
        cases: for ``tables``: the cases whose metrics and benchmarks are merged.
        figure: for ``figures``: the figure name (``results/figures/<name>.{pdf,png}``).
        figure_inputs: for ``figures``: ``(case, stage)`` pairs whose artifacts the
            figure reads (``pinnpce.stages.figures.FIGURES``); inputs are named
            ``<case>_<stage>_<output name>`` (e.g. ``burgers_project_fields``).
        paper_values: for ``tables``: the paper-values file (an input, so an edit reruns).

    Layout: ``<results>/<case>/<stage dir>/...`` (:data:`STAGE_DIRS`), logs in
    ``<results>/logs/<rule>/<case>.log``, Snakemake benchmarks in
    ``<results>/benchmarks/<rule>/<case>.tsv`` (what pinnpce.reporting reads).
    """
    root = Path(results)
    if stage in CASE_STAGES:
        if not case:
            raise ConfigError([f"stage {stage!r} needs --case"])
        inputs = {name: _stage_files(case, src, root)[out]
                  for name, (src, out) in STAGE_INPUTS[stage].items()}
        return {
            "inputs": inputs,
            "outputs": _stage_files(case, stage, root),
            "log": root / "logs" / RULE_NAMES[stage] / f"{case}.log",
            "benchmark": root / "benchmarks" / RULE_NAMES[stage] / f"{case}.tsv",
        }
    if stage == "tables":
        inputs: dict[str, Path] = {}
        for name in cases:
            for src in CASE_STAGES:
                inputs[f"{name}_{src}_metrics"] = _stage_files(name, src, root)["metrics"]
                inputs[f"{name}_{src}_benchmark"] = (
                    root / "benchmarks" / RULE_NAMES[src] / f"{name}.tsv")
        if paper_values is not None:
            inputs["paper_values"] = Path(paper_values)
        return {
            "inputs": inputs,
            "outputs": {key: root / "tables" / file for key, file in TABLE_FILES.items()},
            "log": root / "logs" / "tables" / "all.log",
            "benchmark": root / "benchmarks" / "tables" / "all.tsv",
        }
    if stage == "figures":
        if not figure:
            raise ConfigError(["stage 'figures' needs a figure name"])
        inputs = {}
        for name, src in figure_inputs:
            for out, path in _stage_files(name, src, root).items():
                if out != "metrics":
                    inputs[f"{name}_{src}_{out}"] = path
        return {
            "inputs": inputs,
            "outputs": {"pdf": root / "figures" / f"{figure}.pdf",
                        "png": root / "figures" / f"{figure}.png"},
            "log": root / "logs" / "figures" / f"{figure}.log",
            "benchmark": root / "benchmarks" / "figures" / f"{figure}.tsv",
        }
    raise ConfigError([f"unknown stage {stage!r}; stages: {', '.join(STAGES)}"])


# --------------------------------------------------------------------------- documentation

#: Markers around the generated key reference in config/README.md.
README_BEGIN = "<!-- BEGIN KEY REFERENCE (pinnpce config-docs --update config/README.md) -->"
README_END = "<!-- END KEY REFERENCE -->"


def _schema_rows(schema: Mapping[str, Any], prefix: str) -> list[tuple[str, str, str, str]]:
    """(key path, type, default, description) of every property, nested objects flattened."""
    rows = []
    for key, spec in (schema.get("properties") or {}).items():
        if not isinstance(spec, dict) or "$ref" in spec:
            continue
        path = f"{prefix}.{key}" if prefix else key
        kind = spec.get("type")
        if kind is None and "anyOf" in spec:
            kind = " or ".join(_describe(option) for option in spec["anyOf"])
        elif isinstance(kind, list):
            kind = " or ".join(kind)
        default = (json.dumps(spec["default"]) if "default" in spec
                   else "required" if key in (schema.get("required") or ()) else "case default")
        text = " ".join(str(spec.get("description", "")).split()).replace("|", "\\|")
        if "enum" in spec:
            text += f" One of {', '.join(map(str, spec['enum']))}."
        rows.append((path, str(kind or ""), default, text))
        if spec.get("type") == "object" and spec.get("properties"):
            rows += _schema_rows(spec, path)
    return rows


def _cell(default: str) -> str:
    return default if default in ("required", "case default") else f"`{default}`"


def config_reference_markdown(schema_path: str | Path | None = None) -> str:
    """The key reference of config/README.md, generated from the schemas (one table each)."""
    top = Path(schema_path or default_schema_path())
    lines = [README_BEGIN, "", "### Top-level keys", "",
             "| key | type | default | meaning |", "|---|---|---|---|"]
    lines += [f"| `{k}` | {t} | {_cell(d)} | {x} |"
              for k, t, d, x in _schema_rows(load_yaml(top), "")]
    for name in SECTIONS:
        file = top.parent / "sections" / f"{name}.schema.yaml"
        if not file.is_file():
            lines += ["", f"### `<case>.{name}`", "", "(no schema yet)"]
            continue
        schema = load_yaml(file)
        head = [line.lstrip("# ").strip() for line in file.read_text().splitlines()
                if line.startswith("#")]
        lines += ["", f"### `<case>.{name}`", ""]
        if head:
            lines += [" ".join(head), ""]
        lines += ["| key | type | default | meaning |", "|---|---|---|---|"]
        lines += [f"| `{name}.{k}` | {t} | {_cell(d)} | {x} |"
                  for k, t, d, x in _schema_rows(schema, "")]
    return "\n".join([*lines, "", README_END])


def update_config_readme(readme: str | Path, schema_path: str | Path | None = None) -> bool:
    """Rewrite the generated part of ``readme`` in place; True if it changed."""
    path = Path(readme)
    text = path.read_text()
    if README_BEGIN not in text or README_END not in text:
        raise ConfigError([f"{path}: no {README_BEGIN!r} ... {README_END!r} markers"])
    head, rest = text.split(README_BEGIN, 1)
    tail = rest.split(README_END, 1)[1]
    new = head + config_reference_markdown(schema_path) + tail
    if new != text:
        path.write_text(new)
    return new != text
