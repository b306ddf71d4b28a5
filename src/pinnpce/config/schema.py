"""The JSON Schema of the config: default-filling validators, one section at a time or whole.

The top-level schema ``config.schema.yaml`` ``$ref``-s one file per sub-section in
``sections/`` (the one place every default is written): package data of
``pinnpce.config`` (:func:`~pinnpce.config.yaml_files.schema_folder`; ``workflow/schemas``
in a checkout links to it).

* :func:`fill_section` validates one case sub-section and fills its schema defaults:
  what a stage does before it builds its frozen settings object;
* :func:`cached_validator` is the Draft 2020-12 validator of the whole config (it fills
  ``default`` values as it validates), rebuilt only when a schema file changes;
* :func:`missing_section_schemas` names the sections without a schema file.
"""

from __future__ import annotations

import copy
import numbers
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from pinnpce.config.errors import ConfigError
from pinnpce.config.keys import SECTIONS
from pinnpce.config.messages import schema_problem
from pinnpce.config.yaml_files import default_schema_path, load_yaml

__all__ = ["cached_validator", "fill_section", "missing_section_schemas"]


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


def cached_validator(schema_path: Path) -> Any:
    """The whole-config validator of ``schema_path``, rebuilt only when a schema file changes
    (mtime, size)."""
    files = [schema_path, *sorted((schema_path.parent / "sections").glob("*.yaml"))]
    key = tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in files if f.is_file())
    if key not in _VALIDATORS:
        _VALIDATORS.clear()
        _VALIDATORS[key] = _schema_validator(schema_path)
    return _VALIDATORS[key]


_SECTION_VALIDATORS: dict[tuple[Any, ...], Any] = {}


#: Python types of the values a config section holds (what YAML and JSON produce; numpy
#: reals pass too, for the schema's type check to name them).
_JSON_SCALARS = (str, int, float, bool, type(None))


def _non_json_values(value: Any, where: str) -> Iterator[str]:
    """A message per value inside ``value`` that no config file can hold (a complex number,
    an arbitrary object): the schema cannot check those, so they are refused first."""
    if isinstance(value, Mapping):
        for key, item in value.items():
            yield from _non_json_values(item, f"{where}.{key}")
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            yield from _non_json_values(item, f"{where}[{i}]")
    elif not isinstance(value, _JSON_SCALARS) and not isinstance(value, numbers.Real):
        text = " ".join(repr(value).split())[:40]
        yield (f"{where}: must be a number, string, boolean, null, list or mapping, got "
               f"{type(value).__name__} {text}")


def fill_section(name: str, section: Mapping[str, Any] | None, *, where: str | None = None,
                 schema_path: str | Path | None = None) -> dict[str, Any]:
    """One case sub-section validated against its schema, with the schema's defaults filled.

    What a stage does before building its settings object (``<Settings>.from_section``):
    the schema ``workflow/schemas/sections/<name>.schema.yaml`` is the one place the
    section's defaults are written. Idempotent (a filled section comes back equal).

    Args:
        name: one of :data:`~pinnpce.config.keys.SECTIONS` (``"smpc"``, ``"reference"``, ...).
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
    foreign = list(_non_json_values(filled, ".".join(prefix)))
    if foreign:  # jsonschema's range keywords raise a TypeError on e.g. a complex number
        raise ConfigError(foreign)
    errors = sorted(_SECTION_VALIDATORS[key].iter_errors(filled),
                    key=lambda e: [str(p) for p in e.path])
    problems = [schema_problem(error, prefix)[1] for error in errors]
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
