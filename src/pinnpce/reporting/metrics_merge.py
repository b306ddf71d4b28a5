"""Merge every stage's ``metrics.json`` into one flat ``results/tables/metrics.json``.

Each stage writes ``results/<case>/<stage>/metrics.json``, a flat JSON object
``{"<case>.<group>.<metric>": number}`` (docs/ARCHITECTURE.md, "Artifact contract"). The
merge keeps, for every key, the file it was read from, so that every reproduced
number in the paper comparison names its artifact.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from pinnpce.io import read_json

__all__ = ["MergedMetrics", "MetricsMergeError", "merge_metrics", "validate_metrics_object"]

#: ``<case>.<group>.<metric>``: three or more dot-separated, non-empty parts.
METRIC_KEY = re.compile(r"^[A-Za-z0-9_\-]+\.[A-Za-z0-9_\-]+\.[A-Za-z0-9_.\-]+$")


class MetricsMergeError(ValueError):
    """A metrics file that is not flat, has a malformed key, or disagrees with another file."""


@dataclass
class MergedMetrics:
    """The merged metrics and where each value came from.

    Attributes:
        values: ``"<case>.<group>.<metric>"`` -> number (``None`` where a stage wrote null,
            i.e. a non-finite value).
        sources: the same keys -> the path of the metrics file the value was read from.
    """

    values: dict[str, float | None] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)

    def add(self, key: str, value: float | None, source: str) -> None:
        """Add one value; a second different value for ``key`` raises :class:`MetricsMergeError`."""
        if key in self.values and not _same(self.values[key], value):
            raise MetricsMergeError(
                f"metric {key!r} has two different values: {self.values[key]!r} in "
                f"{self.sources[key]} and {value!r} in {source}; a metric key belongs to one "
                "stage: rename it in one of the stages or delete the stale metrics file"
            )
        self.values.setdefault(key, value)
        self.sources.setdefault(key, source)


def _same(a: float | None, b: float | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a == b or math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)


def validate_metrics_object(obj: object, source: str) -> dict[str, float | None]:
    """Check that ``obj`` is a flat ``{"<case>.<group>.<metric>": number | null}`` object.

    Raises:
        MetricsMergeError: naming ``source`` and the offending key, for a non-object, a nested
            value (dict or list), a string or boolean value, or a key not of the form
            ``<case>.<group>.<metric>``.
    """
    if not isinstance(obj, Mapping):
        raise MetricsMergeError(
            f"{source}: a metrics file must be a JSON object of numbers, got {type(obj).__name__}"
        )
    flat: dict[str, float | None] = {}
    for key, value in obj.items():
        if not isinstance(key, str) or not METRIC_KEY.match(key):
            raise MetricsMergeError(
                f"{source}: key {key!r} is not of the form '<case>.<group>.<metric>'"
            )
        if isinstance(value, Mapping | list | tuple):
            raise MetricsMergeError(
                f"{source}: metric {key!r} is nested ({type(value).__name__}); metrics files "
                "are flat: write one key per number, e.g. '<case>.<group>.<metric>_<part>'"
            )
        if value is None:
            flat[key] = None
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise MetricsMergeError(
                f"{source}: metric {key!r} has a non-numeric value {value!r}; metrics are numbers"
            )
        flat[key] = float(value) if math.isfinite(value) else None
    return flat


def merge_metrics(paths: Iterable[str | os.PathLike[str]]) -> MergedMetrics:
    """Merge flat metrics files (in the given order; duplicates must agree).

    Args:
        paths: ``metrics.json`` files, e.g. every ``results/<case>/<stage>/metrics.json``.

    Returns:
        :class:`MergedMetrics` with values and, per key, its source file.

    Raises:
        pinnpce.io.ArtifactError: a file is missing or not JSON.
        MetricsMergeError: a file is not flat, or two files give one key different values.
    """
    merged = MergedMetrics()
    for path in paths:
        source = str(Path(path))
        for key, value in validate_metrics_object(read_json(path), source).items():
            merged.add(key, value, source)
    return merged
