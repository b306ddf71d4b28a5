"""``scaling_parameters.{md,tex}``: tab:scaling_parameters regenerated from the config.

One row per case: the uncertain parameter with its distribution and range (every one of
them, ``;``-separated, where a case has M > 1), the number of uncertain parameters M, the
PCE order P, the number of retained terms N_P (C(M+P, P) for the total-degree set, eq.
number_of_terms; fewer for a hyperbolic set) and the number of quadrature nodes N_s (PINN
evaluations of the projection: n_nodes^M for the tensor rule, the merged nodes of a
Smolyak rule).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pinnpce.reporting.formatting import format_number, markdown_table, write_text

__all__ = [
    "ScalingRow", "ScalingTableError", "scaling_metrics", "scaling_rows", "write_scaling_table",
]

_GREEK = {"nu": "ν", "mu": "μ", "kappa": "κ", "alpha": "α", "beta": "β", "lambda": "λ"}
_GREEK_TEX = {"nu": r"\nu", "mu": r"\mu", "kappa": r"\kappa", "alpha": r"\alpha",
              "beta": r"\beta", "lambda": r"\lambda"}


class ScalingTableError(ValueError):
    """A case description lacking a key the table needs (the message names it)."""


@dataclass(frozen=True)
class ScalingRow:
    """One row of tab:scaling_parameters.

    Attributes:
        case: case name.
        parameter: symbol of the uncertain parameter (``"nu"``).
        family: ``"legendre"`` (uniform on [low, high]), ``"jacobi"`` (Beta on [low, high]),
            ``"hermite"``, ``"laguerre"``, ``"lognormal"`` (normal, shifted Gamma,
            log-normal with mean ∓ std = low, high).
        low, high: range of the parameter (for the unbounded families: mean − std, mean + std).
        M: number of uncertain parameters.
        P: PCE order.
        N_s: quadrature nodes (per dimension for a tensor rule).
        shape: ``((key, value), ...)``, the family's shape parameters (``jacobi_alpha``,
            ``jacobi_beta``, ``laguerre_shape``); empty for the others.
        n_terms: N_P of the index set used (None: C(M+P, P), the total-degree set).
        further: the rows' descriptions of parameters 2..M (``parameter``, ``family``,
            ``low``, ``high``, ``shape`` as above; M, P, N_s unused).
    """

    case: str
    parameter: str
    family: str
    low: float
    high: float
    M: int
    P: int
    N_s: int
    shape: tuple[tuple[str, float], ...] = ()
    n_terms: int | None = None
    further: tuple[ScalingRow, ...] = ()

    @property
    def N_P(self) -> int:
        """N_P = C(M + P, P) (eq. number_of_terms), or the given size of another index set."""
        return self.n_terms if self.n_terms is not None else math.comb(self.M + self.P, self.P)

    def distribution_text(self, latex: bool = False) -> str:
        """Every uncertain parameter's distribution, ``"; "``-separated (M > 1)."""
        return "; ".join(row.own_distribution_text(latex) for row in (self, *self.further))

    def own_distribution_text(self, latex: bool = False) -> str:
        """This row's (first) parameter's distribution, e.g. ``"ν ~ U[0.008, 0.012]"``."""
        symbol = (_GREEK_TEX if latex else _GREEK).get(self.parameter, self.parameter)
        lo, hi = format_number(self.low), format_number(self.high)
        mean = format_number(0.5 * (self.low + self.high))
        std = format_number(0.5 * (self.high - self.low))
        shape = dict(self.shape)
        if self.family == "hermite":
            return f"${symbol}\\sim\\mathcal{{N}}({mean},{std}^2)$" if latex else (
                f"{symbol} ~ N({mean}, {std}²)"
            )
        if self.family == "jacobi":
            a = format_number(shape["jacobi_beta"] + 1.0)
            b = format_number(shape["jacobi_alpha"] + 1.0)
            return (f"${symbol}\\sim{lo}+({hi}-{lo})\\,\\mathrm{{Beta}}({a},{b})$" if latex
                    else f"{symbol} ~ {lo} + ({hi} − {lo}) Beta({a}, {b})")
        if self.family in ("laguerre", "lognormal"):
            name = (f"Gamma(k={format_number(shape['laguerre_shape'])})"
                    if self.family == "laguerre" else "LogNormal")
            return (f"${symbol}\\sim\\mathrm{{{name}}}$, mean ${mean}$, std ${std}$" if latex
                    else f"{symbol} ~ {name}, mean {mean}, std {std}")
        return f"${symbol}\\sim\\mathbb{{U}}[{lo},{hi}]$" if latex else f"{symbol} ~ U[{lo}, {hi}]"


def _require(spec: Mapping[str, Any], key: str, case: str) -> Any:
    if key not in spec:
        raise ScalingTableError(f"scaling table: case {case!r} lacks {key!r} (got {sorted(spec)})")
    return spec[key]


def scaling_rows(cases: Mapping[str, Mapping[str, Any]]) -> list[ScalingRow]:
    """Rows from per-case descriptions, in the given order.

    Args:
        cases: ``case -> {"parameter": str, "family": str, "range": [low, high], "M": int,
            "P": int, "N_s": int[, "shape": {key: value}, "N_P": int, "further": [{"parameter",
            "family", "range"[, "shape"]}, ...]]}`` (built from the config by
            ``pinnpce.stages.tables``; ``further``: parameters 2..M).
    """
    rows = []
    for case, spec in cases.items():
        low, high = (float(v) for v in _require(spec, "range", case))
        integers = {}
        for key in ("M", "P", "N_s"):
            value = _require(spec, key, case)
            if isinstance(value, bool) or not isinstance(value, int) or value < (key != "P"):
                raise ScalingTableError(
                    f"scaling table: {case}.{key} must be an integer >= {int(key != 'P')}, "
                    f"got {value!r}"
                )
            integers[key] = value
        further = tuple(
            ScalingRow(case=case, parameter=str(_require(extra, "parameter", case)),
                       family=str(_require(extra, "family", case)),
                       low=float(_require(extra, "range", case)[0]),
                       high=float(_require(extra, "range", case)[1]), M=1, P=0, N_s=1,
                       shape=tuple(sorted(dict(extra.get("shape") or {}).items())))
            for extra in spec.get("further") or ())
        n_terms = spec.get("N_P")
        rows.append(
            ScalingRow(case=case, parameter=str(_require(spec, "parameter", case)),
                       family=str(_require(spec, "family", case)), low=low, high=high,
                       **integers, shape=tuple(sorted(dict(spec.get("shape") or {}).items())),
                       n_terms=None if n_terms is None else int(n_terms), further=further)
        )
    return rows


def scaling_metrics(rows: Sequence[ScalingRow]) -> dict[str, float]:
    """``<case>.scaling.{M,P,N_P,N_s}`` for the paper comparison."""
    out: dict[str, float] = {}
    for row in rows:
        for name in ("M", "P", "N_P", "N_s"):
            out[f"{row.case}.scaling.{name}"] = float(getattr(row, name))
    return out


def write_scaling_table(
    rows: Sequence[ScalingRow],
    md_path: str | os.PathLike[str] | None = None,
    tex_path: str | os.PathLike[str] | None = None,
) -> dict[str, Path]:
    """Write the table as Markdown and/or LaTeX, atomically; returns the paths written."""
    written: dict[str, Path] = {}
    header = ["Case", "Uncertain param.", "M", "P", "N_P = C(M+P, P)", "N_s"]
    if md_path is not None:
        body = [[r.case, r.distribution_text(), str(r.M), str(r.P), str(r.N_P), str(r.N_s)]
                for r in rows]
        written["md"] = write_text(
            md_path,
            "# Scaling parameters (tab:scaling_parameters, from the config)\n\n"
            + markdown_table(header, body),
        )
    if tex_path is not None:
        lines = [
            r"\begin{table}[t]", r"\centering",
            r"\caption{Scaling parameters used in the numerical studies (regenerated from the "
            r"configuration).}",
            r"\label{tab:scaling_parameters}",
            r"\begin{tabular}{lccccc}", r"\toprule",
            r"Case & Uncertain param. & \(M\) & \(P\) & \(N_P=\binom{M+P}{P}\) & \(N_s\) \\",
            r"\midrule",
        ]
        lines += [
            f"{r.case.replace('_', chr(92) + '_')} & {r.distribution_text(latex=True)} & "
            f"{r.M} & {r.P} & {r.N_P} & {r.N_s} \\\\"
            for r in rows
        ]
        lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}", ""]
        written["tex"] = write_text(tex_path, "\n".join(lines))
    return written

