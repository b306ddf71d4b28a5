"""``risk_calibration.md``: the δ sweep of every case, one row per (case, δ), from the metrics.

Each row reads the δ-sweep keys of the measured loop (``<case>.smpc_learning.<key>_<d>``
with online learning, else ``<case>.smpc.<key>_<d>``, ``<d>`` = ``d0p1`` for δ = 0.1;
:func:`pinnpce.smpc.experiments.metrics.experiment_metrics`): the level δ_ξ of the back-off,
the ε_P the loop used, the violation rate with its Clopper–Pearson 95 % interval and the
count, rate/δ, the tracking error of the constrained plants and the back-off split
(quantile / ε_P / estimate noise). A δ whose rate is absent is not a row; a missing
value is ``—``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

from pinnpce.reporting.formatting import format_number, markdown_table, write_text

__all__ = ["RISK_COLUMNS", "risk_rows", "write_risk_table"]

#: (column header, metric key prefix before ``_<d>``)
RISK_COLUMNS: tuple[tuple[str, str], ...] = (
    ("delta_xi", "delta_xi"),
    ("eps_P", "epsilon_p"),
    ("violations", "violations"),
    ("rate", "violation_rate"),
    ("95% low", "violation_ci_low"),
    ("95% high", "violation_ci_high"),
    ("rate/delta", "rate_over_delta"),
    ("tracking error", "tracking_error"),
    ("quantile share", "quantile_share"),
    ("eps_P share", "epsilon_share"),
    ("noise share", "noise_share"),
)

_RATE_KEY = re.compile(r"^(?P<case>[^.]+)\.(?P<group>smpc|smpc_learning)\.violation_rate_"
                       r"(?P<tag>d[0-9p.e-]+)$")


def _delta_of(tag: str) -> float:
    return float(tag[1:].replace("p", "."))


def risk_rows(values: Mapping[str, float | None], cases: Sequence[str]) -> list[list[str]]:
    """Rows ``[case, δ, <RISK_COLUMNS>...]`` (text cells), cases in ``cases`` order, δ ascending.

    ``values``: the merged metrics (``{"<case>.<group>.<metric>": number | None}``).
    """
    found: dict[str, dict[float, tuple[str, str]]] = {}
    for key in values:
        match = _RATE_KEY.match(key)
        if match is None or match["case"] not in cases:
            continue
        found.setdefault(match["case"], {})[_delta_of(match["tag"])] = (match["group"],
                                                                        match["tag"])
    rows = []
    for case in cases:
        for delta, (group, tag) in sorted(found.get(case, {}).items()):
            cells = [case, format_number(delta)]
            for _, prefix in RISK_COLUMNS:
                value = values.get(f"{case}.{group}.{prefix}_{tag}")
                cells.append(format_number(None if value is None else float(value)))
            rows.append(cells)
    return rows


def write_risk_table(path: str | os.PathLike[str], values: Mapping[str, float | None],
                     cases: Sequence[str]) -> Path:
    """Write :func:`risk_rows` as a Markdown table to ``path`` (atomically)."""
    header = ["case", "delta", *(name for name, _ in RISK_COLUMNS)]
    rows = risk_rows(values, cases)
    text = ("# Risk used per delta (measured-state loop, tightened at each delta of "
            "smpc.chance.delta_sweep)\n\n")
    text += markdown_table(header, rows) if rows else "No case has a delta sweep.\n"
    return write_text(path, text)
