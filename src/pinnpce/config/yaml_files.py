"""Reading YAML files (config files and schemas) with one-line errors, and the schemas' place.

The schemas are package data of ``pinnpce.config`` (``src/pinnpce/config/schemas/``, in the
wheel as in a checkout, where ``workflow/schemas`` links to them for Snakemake users) and
are found with :mod:`importlib.resources`, never by a path into a source tree.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import Any

import yaml

from pinnpce.config.errors import ConfigError
from pinnpce.config.messages import kind_name

__all__ = ["default_schema_path", "load_yaml", "schema_folder"]

#: libyaml's parser where PyYAML was built with it (about 10x the pure-Python parser's speed;
#: the same safe constructor, so the same values), else the pure-Python one.
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def schema_folder() -> Path:
    """The folder of the packaged schemas: ``config.schema.yaml`` and ``sections/*.schema.yaml``.

    A folder on the file system, as every installed or editable ``pinnpce`` has (the
    top-level schema's ``$ref`` s are resolved as file URIs next to it).

    Raises:
        ConfigError: ``pinnpce`` imported from a zip archive (install it unpacked).
    """
    folder = importlib.resources.files("pinnpce.config").joinpath("schemas")
    if not isinstance(folder, Path):
        raise ConfigError([f"pinnpce's schemas are not files on disk ({folder!r}): install "
                           "pinnpce unpacked (pip install), not as a zip archive"])
    return folder


def default_schema_path() -> Path:
    """The packaged top-level schema, ``config.schema.yaml`` of :func:`schema_folder`."""
    return schema_folder() / "config.schema.yaml"


def load_yaml(path: str | Path) -> dict[str, Any]:
    """One YAML mapping from ``path`` (a clear :class:`ConfigError` if unreadable)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError([f"cannot read {path}: {err.strerror}"]) from None
    try:
        data = yaml.load(text, Loader=_SAFE_LOADER)  # a safe loader (see _SAFE_LOADER)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise ConfigError([f"{path}:{where}: YAML syntax error: {problem}"]) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError([f"{path}: expected a mapping at the top level, got {kind_name(data)}"])
    return data
