"""Reading and merging config files: ``load_config(["config/config.yaml", "quick.yaml"])``.

Later files are deep-merged over earlier ones, as ``snakemake --configfile a.yaml b.yaml``
does (ablations), then the schema's defaults are filled and everything is validated.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from pinnpce.config.errors import ConfigError
from pinnpce.config.validation import validate_config
from pinnpce.config.yaml_files import load_yaml

__all__ = ["load_config", "merge_configs"]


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
    rule_size: Any = None,
) -> dict[str, Any]:
    """Read, merge (left to right), fill defaults and validate config file(s).

    ``rule_size``: passed on to :func:`validate_config` (the Smolyak point budget).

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
        return validate_config(merged, known_cases=known_cases, schema_path=schema_path,
                               rule_size=rule_size)
    except ConfigError as err:
        raise ConfigError(err.problems, source=" + ".join(str(p) for p in paths)) from None
