"""Stage ``reference``: the high-fidelity solution at the Gauss nodes on the output grid.

params: ``{pde, quadrature, grid, reference}`` (docs/INTERFACES.md); no inputs;
outputs ``fields`` (``results/<case>/reference/reference.h5``, kind
``reference_fields``) and ``metrics``.

The artifact holds the output grid (``t (nt,)``, ``x (nx,)``[, ``y (ny,)``]),
the Gauss rule of ``<case>.quadrature`` (``nodes (N_s, 1)`` standard ξ,
``weights (N_s,)`` summing to 1), ``node_fields (N_s, n_comp, nt, *space)``
from :func:`pinnpce.solvers.reference_solution` at ν = ν(ξ_i) (uncontrolled),
and the Gauss-projection moments (eq. projection with the full degree N_s − 1,
which equals the quadrature moments): ``mean = Σ_i w_i w(ξ_i)`` and
``std = (Σ_i w_i (w(ξ_i) − mean)²)^{1/2}``, each ``(n_comp, nt, *space)``.
attrs: ``case``, ``components``, ``families``, ``method`` and the resolved
solver ``settings``.

Metrics (all on the output grid, at the N_s nodes):

* ``<case>.reference.solve_seconds``: wall time of the node solves;
* ``<case>.reference.time_error_estimate`` (numerical methods only): max over
  nodes, components, t and x of |w_Δt − w_{Δt/2}|, the step-halving estimate
  of the time-discretisation error of ``node_fields``;
* ``<case>.reference.closed_form_max_abs_error`` (numerical method on a case
  with a :class:`~pinnpce.pdes.base.ClosedForm`): max |node_fields − closed form|
  over the same points;
* ``<case>.reference.invariant_drift`` (a case with a
  :class:`~pinnpce.pdes.base.ConservedQuantity`, KdV): max over nodes and t of
  |I(t)/I(0) − 1| with I the case's invariant on the output grid (KdV: Σ_x u²,
  the discrete ∫u², conserved by the uncontrolled equation).
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.config import fill_section
from pinnpce.io import write_artifact, write_json
from pinnpce.pdes import get_case, output_grid
from pinnpce.pdes.base import ClosedForm, ConservedQuantity
from pinnpce.solvers import reference_solution, resolve_settings

__all__ = ["run", "node_moments"]


def node_moments(node_fields: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature mean and std: node_fields (N_s, *field), weights (N_s,) -> two (*field,)."""
    w = np.asarray(weights, dtype=np.float64).reshape(-1, *([1] * (node_fields.ndim - 1)))
    mean = (w * node_fields).sum(axis=0)
    var = (w * (node_fields - mean) ** 2).sum(axis=0)
    return mean, np.sqrt(var)


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Solve at the Gauss nodes of ``case``; write the ``fields`` and ``metrics`` outputs."""
    for key in ("fields", "metrics"):
        if key not in outputs:
            raise ValueError(f"reference stage: outputs lack {key!r} (need fields, metrics)")
    pde_case = get_case(case, **dict(params.get("pde") or {}))
    quadrature = fill_section("quadrature", params.get("quadrature"), where=f"{case}.quadrature")
    family = str(quadrature["family"])
    if family != pde_case.parameter.family:
        raise ValueError(f"{case}.quadrature.family {family!r} differs from the case's "
                         f"parameter family {pde_case.parameter.family!r}; make them agree")
    n_nodes = int(quadrature["n_nodes"])
    settings = resolve_settings(pde_case, fill_section(
        "reference", params.get("reference"), where=f"{case}.reference"))
    grid = output_grid(pde_case, params.get("grid"))
    rule = pce.gauss_rule([pde_case.parameter.pce_family], n=n_nodes)
    nu = pde_case.parameter.from_standard(rule.nodes[:, 0])

    start = time.perf_counter()
    node_fields = reference_solution(pde_case, nu, grid, settings)
    solve_seconds = time.perf_counter() - start
    mean, std = node_moments(node_fields, rule.weights)

    metrics: dict[str, float] = {f"{case}.reference.solve_seconds": solve_seconds}
    if settings.method != "closed_form":
        halved = reference_solution(pde_case, nu, grid, replace(settings, dt=settings.dt / 2))
        metrics[f"{case}.reference.time_error_estimate"] = float(
            np.abs(node_fields - halved).max())
        if isinstance(pde_case, ClosedForm):
            exact = reference_solution(pde_case, nu, grid, replace(settings, method="closed_form"))
            metrics[f"{case}.reference.closed_form_max_abs_error"] = float(
                np.abs(node_fields - exact).max())
    if isinstance(pde_case, ConservedQuantity):
        invariant = pde_case.invariant(node_fields)  # (N_s, nt)
        metrics[f"{case}.reference.invariant_drift"] = float(
            np.abs(invariant / invariant[:, :1] - 1.0).max())

    datasets = {name: np.asarray(values) for name, values in grid.items()}
    datasets |= {"nodes": rule.nodes, "weights": rule.weights, "node_fields": node_fields,
                 "mean": mean, "std": std}
    attrs = {"case": case, "components": list(pde_case.components),
             "families": [pde_case.parameter.pce_family],
             "method": settings.method, "settings": settings.as_dict()}
    write_artifact(outputs["fields"], "reference_fields", datasets, attrs,
                   provenance={"config": params, "seed": None})
    write_json(outputs["metrics"], metrics)
    logging.getLogger("pinnpce").info(
        "reference %s: method=%s, %d nodes, %s", case, settings.method, n_nodes, metrics)
    return metrics
