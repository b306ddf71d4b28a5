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

The numerics are :func:`pinnpce.analysis.reference_at_nodes`.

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
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.analysis.reference_checks import node_moments, reference_at_nodes
from pinnpce.config import check_stage_paths, fill_section
from pinnpce.io import write_artifact, write_json
from pinnpce.pdes import get_case, output_grid
from pinnpce.pinn.xi_rules import quadrature_rule, xi_families
from pinnpce.solvers import resolve_settings

__all__ = ["run", "node_moments"]


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Solve at the Gauss nodes of ``case``; write the ``fields`` and ``metrics`` outputs."""
    check_stage_paths("reference", inputs, outputs)
    pde_case = get_case(case, **dict(params.get("pde") or {}))
    quadrature = fill_section("quadrature", params.get("quadrature"), where=f"{case}.quadrature")
    family = str(quadrature["family"])
    if family != pde_case.parameter.family:
        raise ValueError(f"{case}.quadrature.family {family!r} differs from the case's "
                         f"parameter family {pde_case.parameter.family!r}; make them agree")
    settings = resolve_settings(pde_case, fill_section(
        "reference", params.get("reference"), where=f"{case}.reference"))
    grid = output_grid(pde_case, params.get("grid"))
    rule = quadrature_rule(pde_case, quadrature, where=f"{case}.quadrature")
    solved = reference_at_nodes(pde_case, rule, grid, settings)
    metrics = solved.metrics(case)

    datasets = {name: np.asarray(values) for name, values in grid.items()}
    datasets |= {"nodes": rule.nodes, "weights": rule.weights, "node_fields": solved.node_fields,
                 "mean": solved.mean, "std": solved.std}
    attrs = {"case": case, "components": list(pde_case.components),
             "families": xi_families(pde_case),
             "method": settings.method, "settings": settings.as_dict()}
    write_artifact(outputs["fields"], "reference_fields", datasets, attrs,
                   provenance={"config": params, "seed": None})
    write_json(outputs["metrics"], metrics)
    logging.getLogger("pinnpce").info(
        "reference %s: method=%s, %d nodes, %s", case, settings.method, rule.n_nodes, metrics)
    return metrics
