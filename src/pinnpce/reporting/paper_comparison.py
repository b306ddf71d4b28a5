"""``paper_comparison.{md,csv,tex}``: every number the paper reports beside the reproduced one.

For each claim of ``config/paper_values.yaml`` the row holds the paper's value
(or range), the reproduced value read from the merged metrics, the ratio
reproduced / paper (for a range: against each end), a verdict following the
claim's ``comparison`` and the metrics file the value was read from. A claim
without a reproduced value stays in the table as ``not computed`` with the
reason; nothing is dropped. A claim with ``readings`` (a number the paper leaves open to
several readings, e.g. a speedup online, end to end or amortised) also lists each
reading's value and verdict and names the closest one (ratio nearest 1, for a range the
nearest end when outside it).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from pinnpce.reporting.formatting import (
    csv_text,
    format_number,
    latex_tabular,
    markdown_table,
    write_text,
)
from pinnpce.reporting.paper_values import PaperClaim

__all__ = [
    "ComparisonRow", "Reading", "TARGET_TOLERANCE", "compare_with_paper",
    "write_paper_comparison",
]

#: A claim "matches" when the ratio is within 1 ± this (10 %): ``target`` claims, and
#: ``lower_is_better`` / ``higher_is_better`` ones too, since the paper rounds its numbers
#: (2-3 significant digits, often with "~"); beyond it those are ``meets`` or ``worse``.
TARGET_TOLERANCE = 0.10

NOT_COMPUTED = "not computed"
NOT_APPLICABLE = "not applicable"


@dataclass(frozen=True)
class Reading:
    """One reading of a claim: its label, metrics key, value (None: not computed), verdict,
    and its distance from the claim, |log(value / paper)| (to the nearest end of a range, 0
    inside it; None when not computed)."""

    label: str
    metric: str
    value: float | None
    verdict: str
    distance: float | None

    def text(self) -> str:
        if self.value is None:
            return f"{self.label} not computed"
        return f"{self.label} {format_number(self.value)} ({self.verdict})"


@dataclass(frozen=True)
class ComparisonRow:
    """One claim against its reproduction.

    Attributes:
        claim: the paper's number.
        reproduced: the reproduced value, ``None`` when not computed.
        ratio: reproduced / paper value (single values), else ``None``.
        ratio_low, ratio_high: reproduced / each end of a range, else ``None``.
        verdict: ``meets``, ``worse``, ``exceeds``, ``in range``, ``below range``,
            ``above range``, ``matches``, ``differs``, ``not computed``, ``not applicable``.
        beside: the value of ``claim.beside`` (``None`` when the claim names none or it
            was not computed).
        read_from: the metrics file the value came from (empty when not computed).
        reason: why there is no reproduced value (empty when there is one).
    """

    claim: PaperClaim
    reproduced: float | None
    ratio: float | None
    ratio_low: float | None
    ratio_high: float | None
    verdict: str
    read_from: str
    reason: str
    beside: float | None = None
    readings: tuple[Reading, ...] = ()

    def closest_reading(self) -> Reading | None:
        """The computed reading nearest the paper's number (None: no reading computed)."""
        computed = [r for r in self.readings if r.distance is not None]
        return min(computed, key=lambda r: r.distance) if computed else None

    def readings_text(self) -> str:
        """``label value (verdict), ...; closest: label`` (empty without readings)."""
        if not self.readings:
            return ""
        text = "Readings: " + ", ".join(r.text() for r in self.readings)
        closest = self.closest_reading()
        return text + (f"; closest: {closest.label}" if closest is not None else "")

    def ratio_text(self) -> str:
        if self.claim.is_range:
            if self.ratio_low is None or self.ratio_high is None:
                return "—"
            return f"{format_number(self.ratio_low)} – {format_number(self.ratio_high)}"
        return format_number(self.ratio)

    def reproduced_text(self) -> str:
        if self.reproduced is None:
            return self.verdict
        text = format_number(self.reproduced)
        if self.claim.beside:
            text += f" (`{self.claim.beside}`: {format_number(self.beside)})"
        return text


def _ratio(numerator: float, denominator: float | None) -> float | None:
    if denominator is None or denominator == 0:
        return None
    return numerator / denominator


def _verdict(claim: PaperClaim, value: float) -> str:
    if claim.comparison == "within_range":
        assert claim.low is not None and claim.high is not None
        if value < claim.low:
            return "below range"
        return "above range" if value > claim.high else "in range"
    assert claim.value is not None
    ratio = _ratio(value, claim.value)
    within = ratio is not None and abs(ratio - 1.0) <= TARGET_TOLERANCE
    if claim.comparison in ("lower_is_better", "higher_is_better") and within:
        return "matches"
    if claim.comparison == "lower_is_better":
        return "meets" if value <= claim.value else "worse"
    if claim.comparison == "higher_is_better":
        return "meets" if value >= claim.value else "worse"
    if claim.comparison == "upper_bound":
        return "meets" if value < claim.value else "exceeds"
    if ratio is None:
        return "matches" if value == 0 else "differs"
    return "matches" if abs(ratio - 1.0) <= TARGET_TOLERANCE else "differs"


def _distance(claim: PaperClaim, value: float) -> float | None:
    """|log(value / paper)|, for a range to its nearest end (0 inside); None if undefined."""
    if value <= 0:
        return None
    if claim.is_range:
        assert claim.low is not None and claim.high is not None
        if claim.low <= value <= claim.high:
            return 0.0
        end = claim.low if value < claim.low else claim.high
        return abs(math.log(value / end)) if end > 0 else None
    assert claim.value is not None
    return abs(math.log(value / claim.value)) if claim.value > 0 else None


def _readings(claim: PaperClaim, values: Mapping[str, float | None]) -> tuple[Reading, ...]:
    out = []
    for label, metric in claim.readings:
        value = _finite(values.get(metric))
        if value is None:
            out.append(Reading(label, metric, None, NOT_COMPUTED, None))
        else:
            out.append(Reading(label, metric, value, _verdict(claim, value),
                               _distance(claim, value)))
    return tuple(out)


def _missing_reason(
    claim: PaperClaim, values: Mapping[str, float | None], sources: Mapping[str, str]
) -> str:
    if claim.metric in values:
        return f"the stage wrote a non-finite value (null) in {sources.get(claim.metric, '?')}"
    case_files = sorted({src for key, src in sources.items() if key.startswith(claim.case + ".")})
    group = claim.metric.split(".")[1]
    if not case_files:
        return (
            f"no metrics of case {claim.case!r} were merged (its stages have not run or the "
            "case is not in the config)"
        )
    return (
        f"no merged metrics file defines {claim.metric!r} (group {group!r}); merged for "
        f"{claim.case!r}: {', '.join(case_files)}"
    )


def compare_with_paper(
    claims: Sequence[PaperClaim],
    values: Mapping[str, float | None],
    sources: Mapping[str, str],
) -> list[ComparisonRow]:
    """One :class:`ComparisonRow` per claim, in claim order.

    Args:
        claims: from :func:`pinnpce.reporting.load_paper_values`.
        values: merged metrics ``key -> number | None``.
        sources: ``key -> file`` the value was read from.
    """
    rows: list[ComparisonRow] = []
    for claim in claims:
        value = values.get(claim.metric)
        if value is not None and not math.isfinite(value):
            value = None
        readings = _readings(claim, values)
        if claim.not_applicable and value is None:
            rows.append(
                ComparisonRow(claim, None, None, None, None, NOT_APPLICABLE, "",
                              claim.not_applicable, readings=readings)
            )
            continue
        if value is None:
            rows.append(
                ComparisonRow(claim, None, None, None, None, NOT_COMPUTED, "",
                              _missing_reason(claim, values, sources), readings=readings)
            )
            continue
        rows.append(
            ComparisonRow(
                claim=claim,
                reproduced=float(value),
                ratio=None if claim.is_range else _ratio(value, claim.value),
                ratio_low=_ratio(value, claim.low) if claim.is_range else None,
                ratio_high=_ratio(value, claim.high) if claim.is_range else None,
                verdict=_verdict(claim, float(value)),
                read_from=sources.get(claim.metric, ""),
                reason="",
                beside=_finite(values.get(claim.beside)) if claim.beside else None,
                readings=readings,
            )
        )
    return rows


def _finite(value: float | None) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _relative(path: str, base: Path | None) -> str:
    """A file path relative to ``base``; other source texts (``derived: a / b``) unchanged."""
    if not path or base is None or not Path(path).exists():
        return path
    try:
        return os.path.relpath(path, base)
    except ValueError:
        return path


_COMPARISON_TEXT = {
    "lower_is_better": f"lower is better (matches: ratio within 1 ± {TARGET_TOLERANCE:g})",
    "higher_is_better": f"higher is better (matches: ratio within 1 ± {TARGET_TOLERANCE:g})",
    "target": f"target (matches: ratio within 1 ± {TARGET_TOLERANCE:g})",
    "upper_bound": "paper's upper bound",
    "within_range": "paper's range",
}


def write_paper_comparison(
    rows: Sequence[ComparisonRow],
    md_path: str | os.PathLike[str] | None = None,
    csv_path: str | os.PathLike[str] | None = None,
    tex_path: str | os.PathLike[str] | None = None,
    relative_to: str | os.PathLike[str] | None = None,
) -> dict[str, Path]:
    """Write the comparison as Markdown, CSV and LaTeX (each optional), atomically.

    ``relative_to``: paths of metrics files are written relative to this folder.
    Returns ``{"md" | "csv" | "tex": path}`` for the files written.
    """
    base = Path(relative_to) if relative_to is not None else None
    written: dict[str, Path] = {}
    if md_path is not None:
        written["md"] = write_text(md_path, _comparison_markdown(rows, base))
    if csv_path is not None:
        written["csv"] = write_text(csv_path, _comparison_csv(rows, base))
    if tex_path is not None:
        written["tex"] = write_text(tex_path, _comparison_latex(rows, base))
    return written


def _comparison_markdown(rows: Sequence[ComparisonRow], base: Path | None) -> str:
    """The Markdown page: a verdict count over the claims, then one table row per claim."""
    header = ["metric", "paper", "reproduced", "ratio", "verdict", "comparison",
              "what (paper source)", "read from / reason"]
    body = [
        [
            f"`{r.claim.metric}`", r.claim.paper_text(), r.reproduced_text(), r.ratio_text(),
            r.verdict, _COMPARISON_TEXT[r.claim.comparison],
            f"{r.claim.description} ({r.claim.source})"
            + (f" Note: {r.claim.note}" if r.claim.note else "")
            + (f" {r.readings_text()}." if r.readings else ""),
            _relative(r.read_from, base) if r.read_from else r.reason,
        ]
        for r in rows
    ]
    counts: dict[str, int] = {}
    for r in rows:
        counts[r.verdict] = counts.get(r.verdict, 0) + 1
    summary = ", ".join(f"{n} {verdict}" for verdict, n in sorted(counts.items()))
    return (
        "# Paper values against the reproduction\n\n"
        "Every number the paper reports (`config/paper_values.yaml`) beside the reproduced "
        "one from `results/tables/metrics.json`; ratio = reproduced / paper (for a range: "
        "against each end). Timings depend on the machine.\n\n"
        f"{len(rows)} claims: {summary}.\n\n" + markdown_table(header, body)
    )


def _comparison_csv(rows: Sequence[ComparisonRow], base: Path | None) -> str:
    """The CSV table: every field of each claim and of its reproduction, one row per claim."""
    header = ["metric", "paper_value", "paper_low", "paper_high", "approx", "comparison",
              "reproduced", "ratio", "ratio_low", "ratio_high", "verdict", "read_from",
              "reason", "description", "source", "beside_metric", "beside_value",
              "readings", "closest_reading"]
    body = [
        [
            r.claim.metric, _csv_num(r.claim.value), _csv_num(r.claim.low),
            _csv_num(r.claim.high), r.claim.approx, r.claim.comparison,
            _csv_num(r.reproduced), _csv_num(r.ratio), _csv_num(r.ratio_low),
            _csv_num(r.ratio_high), r.verdict, _relative(r.read_from, base), r.reason,
            r.claim.description, r.claim.source, r.claim.beside, _csv_num(r.beside),
            "; ".join(f"{x.label}={_csv_num(x.value)} ({x.verdict})" for x in r.readings),
            "" if r.closest_reading() is None else r.closest_reading().label,
        ]
        for r in rows
    ]
    return csv_text(header, body)


def _comparison_latex(rows: Sequence[ComparisonRow], base: Path | None) -> str:
    """The LaTeX tabular ``tab:paper_comparison``: one row per claim."""
    header = ["Metric", "Paper", "Reproduced", "Ratio", "Verdict", "Read from / reason"]
    body = [
        [r.claim.metric, r.claim.paper_text(), r.reproduced_text(), r.ratio_text(), r.verdict,
         (_relative(r.read_from, base) if r.read_from else r.reason)
         + (f"; {r.readings_text()}" if r.readings else "")]
        for r in rows
    ]
    return latex_tabular(
        header, body, r"lllllp{0.32\textwidth}",
        "Numbers reported in the paper against the reproduction (ratio = reproduced / "
        "paper).",
        "tab:paper_comparison",
    )


def _csv_num(value: float | None) -> str:
    return "" if value is None else repr(float(value))
