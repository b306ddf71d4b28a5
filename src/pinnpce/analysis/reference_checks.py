"""The numerics of the ``reference`` stage: node solves, their moments, their accuracy checks.

:func:`reference_at_nodes` solves at ν(ξ_i) of a Gauss rule (uncontrolled, float64) and
returns a :class:`ReferenceAtNodes` with the quadrature moments and, beside them, the
checks the stage reports (definitions in :mod:`pinnpce.stages.reference`): the
step-halving estimate of the time error, the distance to the closed form where the case
has one, the drift of the case's conserved quantity.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.pdes.base import (
    ClosedForm,
    ConservedQuantity,
    parameter_values,
    uncertain_parameters,
)

__all__ = ["ReferenceAtNodes", "node_moments", "reference_at_nodes"]


def node_moments(node_fields: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature mean and std: node_fields (N_s, *field), weights (N_s,) -> two (*field,).

    mean = Σ_i w_i w(ξ_i), std = (Σ_i w_i (w(ξ_i) − mean)²)^{1/2} (weights summing to 1:
    eq. projection at full degree N_s − 1).
    """
    w = np.asarray(weights, dtype=np.float64).reshape(-1, *([1] * (node_fields.ndim - 1)))
    mean = (w * node_fields).sum(axis=0)
    var = (w * (node_fields - mean) ** 2).sum(axis=0)
    return mean, np.sqrt(var)


@dataclass(frozen=True)
class ReferenceAtNodes:
    """The reference at the Gauss nodes and its accuracy checks.

    Attributes:
        node_fields: ``(N_s, n_comp, nt, *space)``; mean, std: ``(n_comp, nt, *space)``.
        solve_seconds: wall time of the node solves.
        checks: ``{"time_error_estimate", "closed_form_max_abs_error", "invariant_drift"}``
            where they apply (each a max abs value, see :mod:`pinnpce.stages.reference`).
    """

    node_fields: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    solve_seconds: float
    checks: dict[str, float]

    def metrics(self, case: str) -> dict[str, float]:
        return {f"{case}.reference.solve_seconds": self.solve_seconds,
                **{f"{case}.reference.{k}": v for k, v in self.checks.items()}}


def reference_at_nodes(case: Any, rule: pce.QuadratureRule, grid: Mapping[str, np.ndarray],
                       settings: Any) -> ReferenceAtNodes:
    """Solve at the nodes of ``rule`` and check the solution.

    Args:
        case: the :class:`PDECase`; rule: its rule (``nodes (N_s, M)``, M the case's uncertain
            parameters; M > 1 needs the closed form).
        grid: the output grid ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}``; settings: resolved
            :class:`~pinnpce.solvers.ReferenceSettings` (``method``, ``dt``).
    """
    from pinnpce.solvers import reference_solution

    parameters = uncertain_parameters(case)
    if len(parameters) == 1:
        nu, extra = case.parameter.from_standard(rule.nodes[:, 0]), None
    else:
        nu, extra = parameter_values(parameters, rule.nodes)
    start = time.perf_counter()
    node_fields = reference_solution(case, nu, grid, settings, extra=extra)
    solve_seconds = time.perf_counter() - start
    mean, std = node_moments(node_fields, rule.weights)
    checks: dict[str, float] = {}
    if settings.method != "closed_form":
        halved = reference_solution(case, nu, grid, replace(settings, dt=settings.dt / 2))
        checks["time_error_estimate"] = float(np.abs(node_fields - halved).max())
        if isinstance(case, ClosedForm):
            exact = reference_solution(case, nu, grid, replace(settings, method="closed_form"))
            checks["closed_form_max_abs_error"] = float(np.abs(node_fields - exact).max())
    if isinstance(case, ConservedQuantity):
        invariant = case.invariant(node_fields)  # (N_s, nt)
        checks["invariant_drift"] = float(np.abs(invariant / invariant[:, :1] - 1.0).max())
    return ReferenceAtNodes(node_fields, mean, std, solve_seconds, checks)
