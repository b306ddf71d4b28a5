"""The stochastic space of a case: its M uncertain parameters, their quadrature rule and basis.

A case has M >= 1 uncertain parameters (:func:`pinnpce.pdes.base.uncertain_parameters`:
the first parameter, then each further field with a ``<p>_range``), so ξ ∈ R^M with
independent components, ξ_k of the pce family of parameter k. The projection of eq.
projection needs a rule on R^M and a basis:

* ``quadrature.rule``: ``tensor`` (unset: the tensor Gauss rule of ``n_nodes`` points per
  dimension, N_s = n_nodes^M; for M = 1 the rule of a one-parameter run, unchanged) or
  ``smolyak`` (:func:`pinnpce.pce.smolyak_rule` of ``level``, ``growth`` and univariate
  ``univariate``: exact to total degree >= 2L - 1 with growth ``slow``);
* ``pce.index_set``: ``total_degree`` (unset: A_{M,P}, N_P = C(M+P, P), eq.
  number_of_terms) or ``hyperbolic`` (the q-norm set of ``pce.hyperbolic_q``,
  :func:`pinnpce.pce.hyperbolic_indices`).

Both are built here once for the train, reference, project and validate stages, so they
read the same nodes. ``quadrature.max_points`` (unset: no budget) refuses a rule with
more nodes (PINN evaluations) than it allows.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pinnpce import pce
from pinnpce.pdes.base import (
    PDECase,
    UncertainParameter,
    parameter_values,
    uncertain_parameters,
)

__all__ = ["QuadratureSettingsError", "xi_parameters", "xi_families", "quadrature_rule",
           "pce_basis", "residual_at_points", "RULES", "INDEX_SETS"]

RULES = ("tensor", "smolyak")
INDEX_SETS = ("total_degree", "hyperbolic")


class QuadratureSettingsError(ValueError):
    """A ``quadrature`` or ``pce`` setting that the case's ξ space cannot take (names the key)."""


def xi_parameters(case: PDECase) -> tuple[UncertainParameter, ...]:
    """The M uncertain parameters in ξ order (:func:`pinnpce.pdes.base.uncertain_parameters`)."""
    return uncertain_parameters(case)


def xi_families(case: PDECase) -> list[str]:
    """The ``pinnpce.pce`` family name of each ξ_k, ``[M]`` (e.g. ``["legendre", "legendre"]``)."""
    return [p.pce_family for p in xi_parameters(case)]


def quadrature_rule(case: PDECase, quadrature: Mapping[str, Any],
                    where: str = "quadrature") -> pce.QuadratureRule:
    """The rule on R^M of the ``quadrature`` section (module docstring).

    Args:
        case: the PDE case (its M parameters and families).
        quadrature: ``{n_nodes, [rule, level, growth, univariate, max_points]}``.
        where: the config path in messages (``"burgers.quadrature"``).

    Returns:
        :class:`pinnpce.pce.QuadratureRule` with ``nodes (N_s, M)``, ``weights (N_s,)``.

    Raises:
        QuadratureSettingsError: an unknown rule, a smolyak rule without ``level``, an
            invalid level/growth, or more nodes than ``max_points``.
    """
    families = xi_families(case)
    rule_name = quadrature.get("rule") or "tensor"
    if rule_name not in RULES:
        raise QuadratureSettingsError(f"{where}.rule: {rule_name!r} is not one of {RULES}")
    try:
        if rule_name == "tensor":
            rule = pce.gauss_rule(families, n=int(quadrature["n_nodes"]))
        else:
            if quadrature.get("level") is None:
                raise QuadratureSettingsError(
                    f"{where}.rule: smolyak needs {where}.level (>= pce.order + 1 with growth "
                    "slow, exact to total degree 2 level - 1)")
            rule = pce.smolyak_rule(families, level=int(quadrature["level"]),
                                    growth=quadrature.get("growth") or "slow",
                                    rule=quadrature.get("univariate") or "gauss")
    except pce.PCEError as err:
        raise QuadratureSettingsError(f"{where}: {err}") from None
    budget = quadrature.get("max_points")
    if budget is not None and rule.n_nodes > int(budget):
        raise QuadratureSettingsError(
            f"{where}.max_points = {budget}: the {rule.description} in M = {len(families)} "
            f"dimensions has {rule.n_nodes} nodes (PINN evaluations); lower n_nodes/level, use "
            "rule: smolyak, or raise max_points")
    return rule


def pce_basis(case: PDECase, pce_section: Mapping[str, Any], where: str = "pce") -> pce.Basis:
    """The basis of ``pce_section`` ``{order, [index_set, hyperbolic_q]}`` on the case's ξ.

    Returns:
        :class:`pinnpce.pce.Basis` with ``multi_indices (N_P, M)`` in graded order.
    """
    families = xi_families(case)
    order = int(pce_section["order"])
    index_set = pce_section.get("index_set") or "total_degree"
    if index_set not in INDEX_SETS:
        raise QuadratureSettingsError(f"{where}.index_set: {index_set!r} is not one of "
                                      f"{INDEX_SETS}")
    if index_set == "total_degree":
        return pce.total_degree(families, order=order)
    q = pce_section.get("hyperbolic_q")
    if q is None:
        raise QuadratureSettingsError(f"{where}.index_set: hyperbolic needs {where}.hyperbolic_q "
                                      "(0 < q <= 1)")
    try:
        indices = pce.hyperbolic_indices(len(families), order, float(q))
    except pce.PCEError as err:
        raise QuadratureSettingsError(f"{where}.hyperbolic_q: {err}") from None
    return pce.Basis.from_multi_indices(families, indices)


def residual_at_points(case: PDECase, d: Mapping[str, Any], points: Any) -> tuple[Any, ...]:
    """``case.residual`` with the parameters of ``points (N, n_space + 1 + M)`` (torch or
    numpy; columns ``[x, (y), t, ξ_1..ξ_M]``): ν(ξ_1) and, for M > 1, the further parameters
    as keywords (:func:`pinnpce.pdes.base.parameter_values`). M = 1 reads the last column,
    as the one-parameter trainer did.

    Returns the residual arrays ``(N,)``, one per equation.
    """
    parameters = xi_parameters(case)
    if len(parameters) == 1:
        return case.residual(d, case.parameter.from_standard(points[:, -1]))
    first, extra = parameter_values(parameters, points[:, len(case.lengths) + 1:])
    return case.residual(d, first, **extra)


def rule_size(case: str, pde: Mapping[str, Any], quadrature: Mapping[str, Any]) -> int:
    """Nodes (PINN evaluations N_s) of the rule ``quadrature`` for ``case`` with ``pde``: the
    ``rule_size`` check of :func:`pinnpce.config.validate_config` (max_points left out here,
    the caller compares). Raises ValueError with a one-line message for an invalid setting.
    """
    from pinnpce.pdes import get_case

    settings = {k: v for k, v in quadrature.items() if k != "max_points"}
    return quadrature_rule(get_case(case, **dict(pde)), settings,
                           where=f"{case}.quadrature").n_nodes
