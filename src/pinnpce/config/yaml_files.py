"""Reading YAML files (config files and schemas) with one-line errors, and the schema's place."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from pinnpce.config.errors import ConfigError
from pinnpce.config.messages import kind_name

__all__ = ["default_schema_path", "load_yaml"]

#: libyaml's parser where PyYAML was built with it (about 10x the pure-Python parser's speed;
#: the same safe constructor, so the same values), else the pure-Python one.
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def default_schema_path() -> Path:
    """``workflow/schemas/config.schema.yaml`` of the source tree this package lives in."""
    return Path(__file__).resolve().parents[3] / "workflow" / "schemas" / "config.schema.yaml"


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
