"""Text formatting shared by the tables: numbers, Markdown, LaTeX and CSV cells."""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from pathlib import Path

from pinnpce.io import atomic_output, text_provenance_line

__all__ = [
    "csv_text", "format_number", "latex_escape", "latex_tabular", "markdown_table", "write_text",
]


def format_number(value: float | None) -> str:
    """Compact text for a table cell: integers as such, 4 significant digits otherwise."""
    if value is None or not math.isfinite(value):
        return "—"
    if value == 0:
        return "0"
    if float(value).is_integer() and abs(value) < 1e6:
        return str(int(value))
    if 1e-3 <= abs(value) < 1e4:
        return f"{value:.4g}"
    return f"{value:.3e}"


_LATEX_SPECIAL = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
    "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\^{}",
    "–": "--", "—": "---", "≤": r"$\le$", "≥": r"$\ge$", "×": r"$\times$",
    "±": r"$\pm$", "≈": r"$\approx$", "−": "-", "·": r"$\cdot$", "²": r"$^2$",
    "‖": r"$\|$", "→": r"$\to$", "ν": r"$\nu$", "ξ": r"$\xi$", "Ξ": r"$\Xi$",
    "α": r"$\alpha$", "δ": r"$\delta$", "ε": r"$\varepsilon$", "μ": r"$\mu$",
    "σ": r"$\sigma$", "κ": r"$\kappa$", "λ": r"$\lambda$", "ρ": r"$\rho$",
}


def latex_escape(text: str) -> str:
    """``text`` with LaTeX's special characters escaped (plain text, no math)."""
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in text)


def _md_cell(text: str) -> str:
    return text.replace("|", r"\|").replace("\n", " ")


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured Markdown table (cells are text, ``|`` escaped)."""
    lines = ["| " + " | ".join(_md_cell(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def latex_tabular(
    header: Sequence[str], rows: Sequence[Sequence[str]], align: str, caption: str, label: str
) -> str:
    """A booktabs ``table*`` environment (full width, ``\\small``); cells are escaped plain
    text."""
    body = [" & ".join(latex_escape(c) for c in row) + r" \\" for row in rows]
    return "\n".join(
        [
            r"\begin{table*}[t]",
            r"\centering",
            r"\small",
            rf"\caption{{{latex_escape(caption)}}}",
            rf"\label{{{label}}}",
            rf"\begin{{tabular}}{{{align}}}",
            r"\toprule",
            " & ".join(latex_escape(h) for h in header) + r" \\",
            r"\midrule",
            *body,
            r"\bottomrule",
            r"\end{tabular}",
            r"\end{table*}",
            "",
        ]
    )


def csv_text(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """RFC 4180 CSV text with a header row."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buffer.getvalue()


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically (via :func:`pinnpce.io.atomic_output`).

    A ``.md`` or ``.tex`` table ends with a comment line recording its provenance
    (:func:`pinnpce.io.text_provenance_line`: git commit, config hash, versions); CSV,
    which has no comment syntax, does not.
    """
    footer = text_provenance_line(Path(path).suffix)
    if footer is not None:
        text = (text if not text or text.endswith("\n") else text + "\n") + footer
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return Path(path)
