"""The paper's reported numbers, read from ``config/paper_values.yaml``.

The file maps each metric key (``"<case>.<group>.<metric>"``) to one claim or a
list of claims; the layout is documented at the top of the file itself. This
module only reads and validates it: the paper's values never appear in code.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pinnpce.reporting.formatting import format_number

__all__ = ["COMPARISONS", "PaperClaim", "PaperValuesError", "load_paper_values"]

#: How a reproduced value is judged against the paper's.
COMPARISONS = (
    "lower_is_better", "higher_is_better", "target", "upper_bound", "within_range",
)

_ALLOWED_FIELDS = {
    "value", "range", "comparison", "approx", "description", "source", "note", "not_applicable",
    "beside", "readings",
}


class PaperValuesError(ValueError):
    """A malformed paper-values file (the message names the key and the fix)."""


@dataclass(frozen=True)
class PaperClaim:
    """One number (or range) the paper reports.

    Attributes:
        metric: the metrics.json key it is compared with.
        value: the paper's number (``None`` for a range).
        low, high: the range's ends (``None`` for a single value).
        comparison: one of :data:`COMPARISONS`.
        approx: the paper writes it as approximate (~, about, nearly).
        description: what it measures.
        source: where the paper states it.
        note: how the reproduction relates to it, if they differ.
        not_applicable: why the reproduction has no counterpart (empty if it has one).
        beside: a second metrics key shown next to the reproduced value (e.g. the same
            quantity in our normalisation when the claim compares in the paper's), or "".
        readings: ``{label: metrics key}``, the readings of a claim the paper leaves open
            (e.g. a speedup online, end to end, amortised), each compared with the paper's
            number like the claim itself; the comparison names the reading that comes
            closest. Empty for a claim with one reading.
    """

    metric: str
    value: float | None
    low: float | None
    high: float | None
    comparison: str
    approx: bool
    description: str
    source: str
    note: str = ""
    not_applicable: str = ""
    beside: str = ""
    readings: tuple[tuple[str, str], ...] = ()

    @property
    def case(self) -> str:
        return self.metric.split(".", 1)[0]

    @property
    def is_range(self) -> bool:
        return self.value is None

    def paper_text(self) -> str:
        """The paper's value as written in tables (``~25``, ``4.0e-04 – 7.0e-04``)."""
        prefix = "~" if self.approx else ""
        if self.is_range:
            return f"{prefix}{format_number(self.low)} – {format_number(self.high)}"
        return prefix + format_number(self.value)


def _number(raw: Any, where: str) -> float:
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
        raise PaperValuesError(f"{where}: expected a finite number, got {raw!r}")
    return float(raw)


def _claim(metric: str, raw: Any, where: str) -> PaperClaim:
    _check_claim_fields(raw, where)
    comparison = raw.get("comparison")
    if comparison not in COMPARISONS:
        raise PaperValuesError(
            f"{where}.comparison: {comparison!r} is not one of {list(COMPARISONS)}"
        )
    value, low, high = _claim_numbers(raw, comparison, where)
    beside, readings = _claim_links(raw, where)
    for text_field in ("description", "source"):
        if not isinstance(raw.get(text_field), str) or not raw[text_field].strip():
            raise PaperValuesError(f"{where}.{text_field}: required text is missing")
    return PaperClaim(
        metric=metric,
        value=value,
        low=low,
        high=high,
        comparison=str(comparison),
        approx=bool(raw.get("approx", False)),
        description=" ".join(str(raw["description"]).split()),
        source=" ".join(str(raw["source"]).split()),
        note=" ".join(str(raw.get("note", "")).split()),
        not_applicable=" ".join(str(raw.get("not_applicable", "")).split()),
        beside=beside,
        readings=tuple((str(label), str(key)) for label, key in readings.items()),
    )


def _check_claim_fields(raw: Any, where: str) -> None:
    """A claim is a mapping of known fields with exactly one of ``value`` and ``range``."""
    if not isinstance(raw, Mapping):
        raise PaperValuesError(
            f"{where}: a claim is a mapping with 'value' or 'range', got {raw!r}"
        )
    unknown = sorted(set(raw) - _ALLOWED_FIELDS)
    if unknown:
        raise PaperValuesError(
            f"{where}: unknown field(s) {unknown}; allowed: {sorted(_ALLOWED_FIELDS)}"
        )
    if ("value" in raw) == ("range" in raw):
        raise PaperValuesError(f"{where}: give exactly one of 'value' or 'range'")


def _claim_numbers(raw: Mapping[str, Any], comparison: str, where: str
                   ) -> tuple[float | None, float | None, float | None]:
    """``(value, low, high)`` of a claim: its ``value`` (not with ``within_range``) or its
    ``range: [low, high]`` with low ≤ high."""
    value = low = high = None
    if "value" in raw:
        value = _number(raw["value"], f"{where}.value")
        if comparison == "within_range":
            raise PaperValuesError(f"{where}: comparison 'within_range' needs 'range: [low, high]'")
    else:
        ends = raw["range"]
        if not isinstance(ends, list) or len(ends) != 2:
            raise PaperValuesError(f"{where}.range: expected [low, high], got {ends!r}")
        low, high = (_number(e, f"{where}.range") for e in ends)
        if not low <= high:
            raise PaperValuesError(f"{where}.range: low {low} > high {high}")
    return value, low, high


def _claim_links(raw: Mapping[str, Any], where: str) -> tuple[str, Mapping[str, str]]:
    """``(beside, readings)`` of a claim: the metric key shown beside it and the
    ``label -> metric key`` readings, each key ``<case>.<group>.<metric>``."""
    beside = raw.get("beside", "")
    if not isinstance(beside, str) or (beside and beside.count(".") < 2):
        raise PaperValuesError(
            f"{where}.beside: expected a metric key '<case>.<group>.<metric>', got {beside!r}"
        )
    readings = raw.get("readings", {})
    if not isinstance(readings, Mapping) or not all(
            isinstance(label, str) and isinstance(key, str) and key.count(".") >= 2
            for label, key in readings.items()):
        raise PaperValuesError(
            f"{where}.readings: expected a mapping 'label: <case>.<group>.<metric>', got "
            f"{readings!r}")
    return beside, readings


def load_paper_values(path: str | os.PathLike[str]) -> list[PaperClaim]:
    """Every claim of the paper-values file, in file order.

    Raises:
        PaperValuesError: missing file, not a mapping of metric keys, or a malformed claim
            (the message names the key).
    """
    import yaml

    p = Path(path)
    if not p.exists():
        raise PaperValuesError(
            f"{p}: paper-values file not found (expected config/paper_values.yaml)"
        )
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise PaperValuesError(f"{p}: not valid YAML ({exc})") from exc
    if not isinstance(data, Mapping) or not data:
        raise PaperValuesError(f"{p}: expected a mapping 'metric key -> claim(s)'")
    claims: list[PaperClaim] = []
    for metric, raw in data.items():
        if not isinstance(metric, str) or metric.count(".") < 2:
            raise PaperValuesError(
                f"{p}: key {metric!r} is not a metric key '<case>.<group>.<metric>'"
            )
        entries = raw if isinstance(raw, list) else [raw]
        for index, entry in enumerate(entries):
            where = f"{p}: {metric}" + (f"[{index}]" if isinstance(raw, list) else "")
            claims.append(_claim(metric, entry, where))
    return claims
