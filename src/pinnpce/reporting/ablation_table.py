"""``results/tables/ablations.{md,csv}``: each finished ablation's headline metrics beside the
paper run's.

Values come from the runs' own merged metrics files (``results/tables/metrics.json`` of the
paper run, ``results/runs/<run>/tables/metrics.json`` of each ablation, written by the
``tables`` stage from the stages' ``metrics.json``). The headline metrics are the keys of
``config/paper_values.yaml`` (the numbers the paper reports) except the ``scaling`` group
(the PCE sizes M, P, N_P, N_s restated from the config, tabulated in
``scaling_parameters.md``), in that file's order; what each measures is the claim's
``description`` there (the stage docstrings and ``metrics_sources.json`` give the grid,
norm and time points). ``ratio`` is ablation / paper (empty where either value is missing,
not finite, or the paper run's is 0). ``timing`` keys are wall-clock seconds of one run
on one machine: compare them only between runs on the same machine.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path

from pinnpce.io import read_json
from pinnpce.reporting.formatting import csv_text, format_number, markdown_table, write_text
from pinnpce.reporting.metrics_merge import validate_metrics_object
from pinnpce.reporting.paper_values import load_paper_values

__all__ = ["ABLATION_COLUMNS", "EXCLUDED_GROUPS", "ablation_rows", "headline_metrics",
           "write_ablation_table"]

#: Metric groups of paper_values.yaml left out of the comparison (config restated).
EXCLUDED_GROUPS = ("scaling",)
#: Columns of the CSV (one row per ablation and metric).
ABLATION_COLUMNS = ("run", "metric", "paper", "ablation", "ratio", "measures")


def headline_metrics(paper_values: str | os.PathLike[str]) -> dict[str, str]:
    """Metric key -> what it measures, for every claim of ``paper_values`` (file order)
    outside :data:`EXCLUDED_GROUPS`."""
    metrics: dict[str, str] = {}
    for claim in load_paper_values(paper_values):
        group = claim.metric.split(".")[1] if claim.metric.count(".") >= 2 else ""
        if group not in EXCLUDED_GROUPS:
            metrics.setdefault(claim.metric, claim.description)
    return metrics


def _metrics(path: str | os.PathLike[str]) -> dict[str, float | None]:
    return validate_metrics_object(read_json(path), str(path))


def _ratio(value: float | None, paper: float | None) -> float | None:
    if value is None or paper is None or not (math.isfinite(value) and math.isfinite(paper)):
        return None
    return value / paper if paper != 0 else None


def ablation_rows(paper: str | os.PathLike[str], runs: Mapping[str, str | os.PathLike[str]],
                  paper_values: str | os.PathLike[str]) -> list[dict[str, object]]:
    """One row per (ablation, headline metric present in either run): :data:`ABLATION_COLUMNS`.

    Args:
        paper: the paper run's merged ``metrics.json``.
        runs: ablation run name -> its merged ``metrics.json`` (rows in this order).
        paper_values: ``config/paper_values.yaml`` (which metrics, what they measure).
    """
    headline = headline_metrics(paper_values)
    paper_metrics = _metrics(paper)
    rows: list[dict[str, object]] = []
    for run, path in runs.items():
        run_metrics = _metrics(path)
        for metric, measures in headline.items():
            if metric not in paper_metrics and metric not in run_metrics:
                continue
            base, value = paper_metrics.get(metric), run_metrics.get(metric)
            rows.append({"run": run, "metric": metric, "paper": base, "ablation": value,
                         "ratio": _ratio(value, base), "measures": measures})
    return rows


def _cell(value: object) -> str:
    return format_number(value) if isinstance(value, float | int) or value is None \
        else str(value)


def write_ablation_table(paper: str | os.PathLike[str],
                         runs: Mapping[str, str | os.PathLike[str]],
                         paper_values: str | os.PathLike[str],
                         md: str | os.PathLike[str], csv: str | os.PathLike[str]
                         ) -> list[dict[str, object]]:
    """Write :func:`ablation_rows` as Markdown (one table per ablation) and CSV; returns them."""
    rows = ablation_rows(paper, runs, paper_values)
    lines = ["# Ablations beside the paper run", "",
             f"Headline metrics (the keys of {Path(paper_values).name} outside "
             f"{', '.join(EXCLUDED_GROUPS)}) from each run's merged metrics.json; ratio = "
             "ablation / paper. Paper run: `" + str(paper) + "`. Timing keys are wall-clock "
             "seconds: compare them only between runs on the same machine.", ""]
    if not runs:
        lines += ["No ablation has finished yet.", ""]
    for run, path in runs.items():
        mine = [row for row in rows if row["run"] == run]
        lines += [f"## {run}", "", f"From `{path}`.", "",
                  markdown_table(["metric", "paper", run, "ratio", "measures"],
                                 [[str(r["metric"]), _cell(r["paper"]), _cell(r["ablation"]),
                                   _cell(r["ratio"]), str(r["measures"])] for r in mine]),
                  ""]
    write_text(md, "\n".join(lines))
    write_text(csv, csv_text(ABLATION_COLUMNS, [
        [row["run"], row["metric"], *("" if row[k] is None else repr(float(row[k]))  # type: ignore[arg-type]
                                      for k in ("paper", "ablation", "ratio")),
         row["measures"]] for row in rows]))
    return rows
