"""Config checks of the stochastic space: several uncertain parameters (M > 1) and their rule.

A case dataclass that declares ``uncertain_fields`` (the MultiParameterCase capability of
:mod:`pinnpce.pdes.base`, Burgers: ``("nu", "a")``) takes, for each further field p, the
``<case>.pde`` keys ``<p>_range`` (one more dimension of xi), ``<p>_family`` and the
family's shape keys ``<p>_jacobi_alpha``, ``<p>_jacobi_beta``, ``<p>_laguerre_shape``.
Checked here before any job, each problem one line:

* a family or shape key of p without ``<p>_range``; a shape key on the wrong family, or
  one the family needs missing;
* ``quadrature.rule: smolyak`` without ``level``, or (growth ``slow``, the default) a
  level L with 2L - 1 < 2P, too small for ``pce.order`` P;
* a tensor rule with more than ``quadrature.max_points`` nodes (n_nodes^M); a Smolyak
  rule's node count is checked by the ``rule_size`` callback where the caller passes one
  (the Snakefile and ``pinnpce validate-config`` pass
  :func:`pinnpce.pinn.xi_rules.rule_size`; config imports nothing of the numerics);
* with M > 1: ``pinn.ic: hard`` whose tensor Chebyshev interpolant in xi has more than
  :data:`MAX_IC_XI_NODES` nodes (``pinn.ic_xi_points``^M), ``pinn.pce_output`` (one-dimensional
  in xi), and a reference other than a closed form (the solvers take one parameter per sample).

A pde key the case does not have (``b_range``) is :func:`~pinnpce.config.semantics.
pde_key_problems`'s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from pinnpce.config.keys import GLOBAL_KEYS
from pinnpce.config.semantics import FAMILY_SHAPE_KEYS, family_shape_problems

__all__ = ["MAX_IC_XI_NODES", "XI_DIMENSION_LIMITS", "RuleSize", "SINGLE_XI_STAGES",
           "multi_xi_cases", "stage_takes", "uncertain_fields", "xi_dimension",
           "xi_space_problems", "xi_stage_reason"]

#: ``(case, pde, quadrature) -> number of nodes`` of the configured rule (or raises
#: ValueError with a one-line message).
RuleSize = Callable[[str, Mapping[str, Any], Mapping[str, Any]], int]

_ALL_SHAPE_KEYS = tuple(sorted({k for keys in FAMILY_SHAPE_KEYS.values() for k in keys}))

#: Stages that take one uncertain parameter only, with the reason (a run whose case has
#: M > 1 leaves them out: :func:`pinnpce.config.registry.applicable_stages`). ``smpc`` runs
#: for M = 2 (:mod:`pinnpce.smpc.estimation.xi_posterior_nd`; its tensor-grid posterior
#: refuses M > 2 with a one-line error).
SINGLE_XI_STAGES: dict[str, str] = {
    "decay": "the refined-rule decay check is 1-D in xi",
    "baseline": "the Monte Carlo SMPC baseline draws one parameter per plant",
    "actuator_sweep": "the measured-state SMPC learns one parameter",
}

#: Most tensor Chebyshev nodes in xi of the hard initial condition's series (``pinn.ic_xi_points``
#: per dimension, to the power M; :mod:`pinnpce.pinn.initial`): each node is one FFT of w_0, and
#: every network evaluation contracts the series over all of them. The config-time copy of
#: ``pinnpce.pinn.initial.MAX_IC_XI_NODES`` (config imports nothing of the numerics; a test
#: holds the two equal).
MAX_IC_XI_NODES = 4096

#: Stages that take at most so many uncertain parameters, with the reason.
XI_DIMENSION_LIMITS: dict[str, tuple[int, str]] = {
    "smpc": (2, "its online posterior of xi is a tensor grid, implemented for M <= 2"),
}


def stage_takes(stage: str, m: int) -> bool:
    """Whether a per-case ``stage`` runs for a case with ``m`` uncertain parameters."""
    if m <= 1:
        return True
    return stage not in SINGLE_XI_STAGES and m <= XI_DIMENSION_LIMITS.get(stage, (m, ""))[0]


def xi_stage_reason(stage: str) -> str:
    """Why ``stage`` does not take several (or this many) uncertain parameters, one phrase."""
    if stage in SINGLE_XI_STAGES:
        return f"one uncertain parameter only: {SINGLE_XI_STAGES[stage]}"
    limit, reason = XI_DIMENSION_LIMITS.get(stage, (0, "no limit"))
    return f"at most M = {limit} uncertain parameters: {reason}"


def uncertain_fields(case_class: Any) -> tuple[str, ...]:
    """The ``uncertain_fields`` a case dataclass declares (``()`` if none)."""
    fields = getattr(case_class, "uncertain_fields", ())
    return tuple(fields) if isinstance(fields, tuple | list) else ()


def xi_dimension(case_class: Any, pde: Mapping[str, Any] | None) -> int:
    """M: 1 plus the further uncertain fields whose ``<p>_range`` the ``pde`` section sets."""
    pde = pde if isinstance(pde, Mapping) else {}
    return 1 + sum(f"{p}_range" in pde and pde[f"{p}_range"] is not None
                   for p in uncertain_fields(case_class)[1:])


def multi_xi_cases(config: Mapping[str, Any], known_cases: Any) -> tuple[str, ...]:
    """The configured cases with several uncertain parameters (M > 1), in config order
    (``known_cases``: ``pinnpce.pdes.CASES``, name -> dataclass; a plain list or None: none).
    Their runs leave out :data:`SINGLE_XI_STAGES`
    (:func:`pinnpce.config.registry.applicable_stages`) and the one-parameter figures
    (:func:`pinnpce.stages.figures.figure_applies`)."""
    classes = known_cases if isinstance(known_cases, Mapping) else {}
    out = []
    for case in config.get("cases") or ():
        section = config.get(case) if isinstance(config.get(case), Mapping) else {}
        if xi_dimension(classes.get(case), section.get("pde")) > 1:
            out.append(case)
    return tuple(out)

def _field_problems(case: str, case_class: Any, pde: Mapping[str, Any]) -> list[tuple[str, str]]:
    problems = []
    for p in uncertain_fields(case_class)[1:]:
        family = pde.get(f"{p}_family", "legendre")
        has_range = pde.get(f"{p}_range") is not None
        stray = [k for k in (f"{p}_family", *(f"{p}_{s}" for s in _ALL_SHAPE_KEYS)) if k in pde]
        if not has_range and stray:
            where = f"{case}.pde.{stray[0]}"
            problems.append((where, (
                f"{where}: describes an uncertain {p}, but {case}.pde.{p}_range is not set "
                f"({p} stays fixed at {case}.pde.{p}); set {case}.pde.{p}_range or remove "
                f"{', '.join(f'{case}.pde.{k}' for k in stray)}")))
            continue
        problems += family_shape_problems(case, pde, family, prefix=f"{p}_",
                                          needed_by=f"{case}.pde.{p}_family")
    return problems


def _rule_problems(case: str, section: Mapping[str, Any], m: int, case_class: Any,
                   rule_size: RuleSize | None) -> list[tuple[str, str]]:
    quadrature = section.get("quadrature") if isinstance(section.get("quadrature"), dict) else {}
    pce = section.get("pce") if isinstance(section.get("pce"), dict) else {}
    order = pce.get("order")
    rule = quadrature.get("rule") or "tensor"
    problems = []
    if rule == "smolyak":
        level = quadrature.get("level")
        where = f"{case}.quadrature.level"
        if level is None:
            problems.append((where, f"{where}: missing; quadrature.rule: smolyak needs a level "
                                    "(>= pce.order + 1 with growth slow)"))
        elif (isinstance(order, int) and isinstance(level, int)
              and (quadrature.get("growth") or "slow") == "slow" and 2 * order > 2 * level - 1):
            problems.append((where, (
                f"{where} = {level} is too small for {case}.pce.order = {order}: the Smolyak "
                f"grid of level L (growth slow) is exact to total degree 2L - 1 = {2 * level - 1}"
                f" and projecting order P needs 2P = {2 * order}; set level >= {order + 1}")))
    budget = quadrature.get("max_points")
    if isinstance(budget, int) and not problems:
        size: int | None = None
        if rule == "tensor" and isinstance(quadrature.get("n_nodes"), int):
            size = int(quadrature["n_nodes"]) ** m
        elif rule_size is not None and case_class is not None:
            try:
                size = rule_size(case, section.get("pde") or {}, quadrature)
            except ValueError as err:
                problems.append((f"{case}.quadrature", f"{case}.quadrature: {err}"))
        if size is not None and size > budget:
            where = f"{case}.quadrature.max_points"
            problems.append((where, (
                f"{where} = {budget}: the {rule} rule in M = {m} dimensions has {size} nodes "
                f"(PINN evaluations); lower n_nodes/level, use rule: smolyak, or raise "
                "max_points")))
    return problems


def _construction_problems(case: str, case_class: Any, pde: Mapping[str, Any]
                           ) -> list[tuple[str, str]]:
    """What the case's own constructor refuses of its further parameters (Burgers: an
    amplitude a the Cole–Hopf potential cannot take), its one-line message."""
    clean = {k: tuple(v) if isinstance(v, list) else v for k, v in pde.items()}
    try:
        case_class(**clean)
    except (TypeError, ValueError) as err:
        return [(f"{case}.pde", f"{case}.{err}" if str(err).startswith("pde.") else
                 f"{case}.pde: {err}")]
    return []


def _single_xi_problems(case: str, section: Mapping[str, Any], m: int, case_class: Any
                        ) -> list[tuple[str, str]]:
    """What M > 1 cannot take yet: a hard IC over the node budget, the PCE output, a solver
    reference."""
    pinn = section.get("pinn") if isinstance(section.get("pinn"), dict) else {}
    problems = []
    points = pinn.get("ic_xi_points")  # the schema-filled config: the defaults are there
    if pinn.get("ic") == "hard" and isinstance(points, int) and points**m > MAX_IC_XI_NODES:
        where = f"{case}.pinn.ic_xi_points"
        most = int(MAX_IC_XI_NODES ** (1.0 / m) + 1e-9)
        problems.append((where, (
            f"{where} = {points}: the hard initial condition's Chebyshev interpolant in M = {m} "
            f"dimensions has {points}^{m} = {points**m} nodes, above the budget of "
            f"{MAX_IC_XI_NODES} (pinnpce.config.xi_space.MAX_IC_XI_NODES); set it <= {most} or "
            f"{case}.pinn.ic: soft")))
    if pinn.get("pce_output"):
        where = f"{case}.pinn.pce_output"
        problems.append((where, f"{where}: the PCE-structured output is 1-D in xi; with M = "
                                f"{m} set it to 0"))
    reference = section.get("reference") if isinstance(section.get("reference"), dict) else {}
    method = reference.get("method")  # filled by the schema
    if method not in ("auto", "closed_form") or not hasattr(case_class, "exact_solution"):
        where = f"{case}.reference.method"
        problems.append((where, (
            f"{where}: with M = {m} uncertain parameters the reference must be the case's "
            f"closed form (method auto or closed_form, a case with exact_solution); got "
            f"{method!r}")))
    return problems


def xi_space_problems(config: Mapping[str, Any], known_cases: Any,
                      rule_size: RuleSize | None = None) -> list[tuple[str, str]]:
    """Every check of the module docstring on the schema-filled ``config``.

    ``known_cases``: ``pinnpce.pdes.CASES`` (name -> dataclass); other values check only
    the rule of one-parameter cases.
    """
    classes = known_cases if isinstance(known_cases, Mapping) else {}
    problems: list[tuple[str, str]] = []
    for case, section in config.items():
        if case in GLOBAL_KEYS or not isinstance(section, dict):
            continue
        case_class = classes.get(case)
        if case_class is not None and not dataclasses.is_dataclass(case_class):
            case_class = None
        pde = section.get("pde") if isinstance(section.get("pde"), dict) else {}
        m = xi_dimension(case_class, pde)
        field_problems = _field_problems(case, case_class, pde)
        problems += field_problems
        further = [k for k in pde for p in uncertain_fields(case_class)[1:]
                   if k == p or k.startswith(f"{p}_")]
        if further and not field_problems and case_class is not None:
            problems += _construction_problems(case, case_class, pde)
        problems += _rule_problems(case, section, m, case_class, rule_size)
        if m > 1:
            problems += _single_xi_problems(case, section, m, case_class)
    return problems
