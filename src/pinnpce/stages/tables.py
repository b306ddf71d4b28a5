"""Stage ``tables``: merged metrics, the paper comparison, tab:scaling_parameters, timing.

params (``pinnpce.config.stage_params(config, None, "tables")``):
``{"cases", "seed", "paper_values", <case>: <its whole config section>}``.
inputs (``pinnpce.config.artifact_paths(None, "tables", cases=...)``):
``<case>_<stage>_metrics`` (every ``results/<case>/<stage>/metrics.json``),
``<case>_<stage>_benchmark`` (Snakemake's ``results/benchmarks/<rule>/<case>.tsv``;
absent in a standalone run, then those timings are "not computed"), and
``paper_values`` (``config/paper_values.yaml``).
outputs: ``metrics`` (``results/tables/metrics.json``), ``paper_comparison_{md,csv,tex}``,
``scaling_parameters_{md,tex}``, ``timing_md`` (the longest jobs, the run's wall, CPU and
elapsed totals, wall and CPU per rule, the speedups).

``metrics.json`` is the flat object ``{"<case>.<group>.<metric>": number | null}``
of every stage metric, plus ``<case>.scaling.*`` (from the config), ``<case>.timing.*``
(wall and CPU seconds, from the benchmark files) and the derived metrics of
:mod:`pinnpce.reporting.derived_metrics`; ``metrics_sources.json`` beside it names the
file (or formula) each value came from. The paper comparison names it per row.
``risk_calibration.md`` beside it: the δ sweep of every case, one row per (case, δ)
(:mod:`pinnpce.reporting.risk_table`: δ_ξ, ε_P, violation rate with its 95 % interval,
rate/δ, tracking error, back-off split).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pinnpce.config import STAGE_SPECS, global_param
from pinnpce.io import write_json
from pinnpce.pdes import get_case
from pinnpce.pinn.xi_rules import pce_basis, quadrature_rule, xi_parameters
from pinnpce.reporting import (
    compare_with_paper,
    load_paper_values,
    merge_metrics,
    scaling_metrics,
    scaling_rows,
    timing_metrics,
    write_paper_comparison,
    write_scaling_table,
    write_timing_table,
)
from pinnpce.reporting.derived_metrics import derived_metrics_with_formulas
from pinnpce.reporting.risk_table import write_risk_table
from pinnpce.reporting.timing_table import StageTiming, read_benchmark_file

__all__ = ["OUTPUT_KEYS", "run", "scaling_spec"]

LOGGER = logging.getLogger("pinnpce")

OUTPUT_KEYS = (
    "metrics", "paper_comparison_md", "paper_comparison_csv", "paper_comparison_tex",
    "scaling_parameters_md", "scaling_parameters_tex", "timing_md",
)


def scaling_spec(case: str, section: Mapping[str, Any]) -> dict[str, Any]:
    """One row of tab:scaling_parameters from a case's config section.

    The uncertain parameters (name, range, family) come from the case's PDE module with
    the section's ``pde`` overrides (M of them, :func:`pinnpce.pdes.base.uncertain_parameters`);
    P from ``pce.order``; N_P the size of the configured index set and N_s the nodes of the
    configured rule (:mod:`pinnpce.pinn.xi_rules`; M = 1: C(1 + P, P) and
    ``quadrature.n_nodes``).
    """
    pde = dict(section.get("pde") or {})
    pde_case = get_case(case, **pde)
    parameters = xi_parameters(pde_case)
    parameter = parameters[0]
    quadrature = section.get("quadrature") or {}
    pce_section = section.get("pce") or {}
    missing = [f"{case}.{sec}.{key}" for sec, key, value in
               (("pce", "order", pce_section.get("order")),
                ("quadrature", "n_nodes", quadrature.get("n_nodes"))) if value is None]
    if missing:
        raise ValueError(f"tables stage: the config lacks {', '.join(missing)} (needed for "
                         "tab:scaling_parameters)")
    def describe(p: Any) -> dict[str, Any]:
        shape = {key: float(value) for key in ("jacobi_alpha", "jacobi_beta", "laguerre_shape")
                 if (value := getattr(p, key)) is not None}
        return {"parameter": p.name, "family": p.family, "shape": shape,
                "range": [p.low, p.high]}

    spec = {**describe(parameter), "M": len(parameters), "P": int(pce_section["order"]),
            "N_s": int(quadrature["n_nodes"])}
    if len(parameters) > 1 or quadrature.get("rule") or pce_section.get("index_set"):
        spec["N_s"] = quadrature_rule(pde_case, quadrature, where=f"{case}.quadrature").n_nodes
        spec["N_P"] = len(pce_basis(pde_case, pce_section, where=f"{case}.pce"))
        spec["further"] = [describe(p) for p in parameters[1:]]
    return spec


def _benchmark_timings(inputs: Mapping[str, Path]) -> list[StageTiming]:
    """The Snakemake benchmark files among ``inputs`` (``*_benchmark``) that exist, read;
    a warning names those absent (a standalone run has none)."""
    timings, absent = [], []
    for name, path in sorted(inputs.items()):
        if name.endswith("_benchmark"):
            if Path(path).exists():
                timings.append(read_benchmark_file(path))
            else:
                absent.append(str(path))
    if absent:
        LOGGER.warning("tables: %d benchmark file(s) not found (Snakemake writes them; a "
                       "standalone run has none), their timings are not computed: %s",
                       len(absent), ", ".join(absent))
    return timings


def run(case: str | None, params: dict[str, Any], inputs: dict[str, Path],
        outputs: dict[str, Path], threads: int = 1, log: Path | None = None
        ) -> dict[str, float]:
    """Write every table output (module docstring); returns the merged metrics (finite ones)."""
    missing = [key for key in OUTPUT_KEYS if key not in outputs]
    if missing:
        raise ValueError(f"tables stage: outputs lack {missing} (pinnpce.config.TABLE_FILES)")
    cases = list(params.get("cases") or [])
    metric_files = [Path(p) for name, p in inputs.items() if name.endswith("_metrics")]
    merged = merge_metrics(metric_files)

    rows = scaling_rows({name: scaling_spec(name, params.get(name) or {}) for name in cases})
    config_source = "config (tab:scaling_parameters)"
    for key, value in scaling_metrics(rows).items():
        merged.add(key, value, config_source)

    timings = _benchmark_timings(inputs)
    by_file = {f"{t.target}.timing.{t.stage}_{kind}": str(t.path) for t in timings
               for kind in ("seconds", "cpu_seconds")}
    for key, value in timing_metrics(timings, cases).items():
        merged.add(key, value, by_file.get(key, "sum of the benchmark files of "
                                                "train, project, smpc"))

    for key, (value, formula) in derived_metrics_with_formulas(merged.values).items():
        merged.add(key, value, f"derived: {formula}")

    values = dict(sorted(merged.values.items()))
    write_json(outputs["metrics"], values)
    write_json(Path(outputs["metrics"]).with_name("metrics_sources.json"),
               dict(sorted(merged.sources.items())))
    write_risk_table(Path(outputs["metrics"]).with_name("risk_calibration.md"), values, cases)

    paper_values = inputs.get("paper_values") or Path(str(global_param(params, "paper_values")))
    claims = load_paper_values(paper_values)
    comparison = compare_with_paper(claims, merged.values, merged.sources)
    tables_dir = Path(outputs["metrics"]).parent
    relative_to = tables_dir.parent.parent  # the repository root above results/tables
    write_paper_comparison(comparison, outputs["paper_comparison_md"],
                           outputs["paper_comparison_csv"], outputs["paper_comparison_tex"],
                           relative_to=relative_to)
    write_scaling_table(rows, outputs["scaling_parameters_md"],
                        outputs["scaling_parameters_tex"])
    write_timing_table(outputs["timing_md"], timings, merged.values, cases,
                       relative_to=relative_to,
                       worker_rules=[spec.rule for spec in STAGE_SPECS.values()
                                     if spec.resources.processes])
    return {key: value for key, value in values.items() if value is not None}
