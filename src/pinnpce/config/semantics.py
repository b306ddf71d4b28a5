"""Semantic checks of a config beyond its schema (each problem one line with its key path).

* the projection order against the quadrature: N_s Gauss nodes integrate exactly to
  degree 2N_s - 1, so projecting order P needs 2P <= 2N_s - 1 (``pce.order`` against
  ``quadrature.n_nodes``, ``decay.max_degree`` against ``decay.n_nodes``);
* the parameter family of ``pde`` against ``quadrature.family`` and the shape keys each
  family needs;
* ranges (``*_range`` strictly increasing; above the case's declared
  ``parameter_lower_bound``, the ParameterLowerBound capability of its dataclass), bounds with
  lower > upper, a zero horizon, risk levels delta outside (0, 1), NaN/Inf values;
* an enabled chance constraint without a bound, and the family check (both after the
  schema filled its defaults);
* case names without a PDE module and ``<case>.pde`` keys the case's dataclass lacks.

Every function returns ``[(key path, message), ...]``; :func:`pinnpce.config.validate_config`
joins them with the schema's problems.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from pinnpce.config.keys import GLOBAL_KEYS

__all__ = [
    "case_families",
    "chance_problems",
    "family_problems",
    "pde_key_problems",
    "pde_keys",
    "range_lower_bounds",
    "semantic_problems",
    "smpc_problems",
    "value_problems",
]

#: The ``<case>.pde`` shape keys of each parameter family (pinnpce.pdes.PARAMETER_FAMILIES).
#: The shape keys each xi family needs (the others take none).
FAMILY_SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "jacobi": ("jacobi_alpha", "jacobi_beta"), "laguerre": ("laguerre_shape",),
}
#: Pairs of keys that bound one quantity from below and above.
_BOUND_SUFFIXES = (("_min", "_max"), ("_lower", "_upper"), ("_lo", "_hi"))


def _walk(section: Any, path: tuple[str, ...]) -> Iterable[tuple[tuple[str, ...], str, Any]]:
    """Every (parent path, key, value) in nested mappings."""
    if isinstance(section, dict):
        for key, value in section.items():
            yield path, str(key), value
            yield from _walk(value, (*path, str(key)))


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def semantic_problems(config: Mapping[str, Any],
                      known_cases: Sequence[str] | Mapping[str, Any] | None
                      ) -> list[tuple[str, str]]:
    """Case names, unknown top-level keys, and the order/value checks of every case section.

    ``known_cases``: the case names, or ``pinnpce.pdes.CASES`` (name -> dataclass) to also
    check each ``*_range`` against the case's declared lower bound."""
    problems: list[tuple[str, str]] = []
    cases = config.get("cases") if isinstance(config.get("cases"), list) else []
    case_keys = [k for k in config if k not in GLOBAL_KEYS]
    lower_bounds = range_lower_bounds(known_cases)
    for index, name in enumerate(cases):
        if not isinstance(name, str):
            continue
        if known_cases is not None and name not in known_cases:
            close = difflib.get_close_matches(name, [str(k) for k in known_cases], n=1)
            problems.append((f"cases[{index}]", (
                f"cases[{index}]: {name!r} has no PDE module"
                + (f" (did you mean {close[0]!r}?)" if close else "")
                + f"; known cases: {', '.join(known_cases)} (add a module to pinnpce/pdes "
                "that sets CASE = <its dataclass>)")))
        elif name not in config:
            problems.append((f"cases[{index}]", (
                f"cases[{index}]: {name!r} is listed but the config has no {name!r} section "
                "(copy another case's section as a template)")))
    if known_cases is not None:
        for key in case_keys:
            if key not in known_cases:
                close = difflib.get_close_matches(key, [*GLOBAL_KEYS, *known_cases], n=1)
                problems.append((key, (
                    f"{key}: unknown top-level key"
                    + (f" (did you mean {close[0]!r}?)" if close else "")
                    + f"; top-level keys are {', '.join(GLOBAL_KEYS)} and case sections "
                    f"({', '.join(known_cases)})")))
    for case in case_keys:
        section = config.get(case)
        if not isinstance(section, dict):
            continue
        problems += _order_vs_nodes(case, section)
        problems += value_problems(case, section, lower_bounds.get(case, {}))
    return problems


def range_lower_bounds(known_cases: Any) -> dict[str, dict[str, float]]:
    """``{case: {"<p>_range": bound}}``: the ``*_range`` fields of each case dataclass in
    ``known_cases`` (name -> class) whose class declares ``parameter_lower_bound`` (the
    ParameterLowerBound capability, pinnpce.pdes.base); the lower end of such a range must
    exceed the bound. The bound is the first parameter's: the ranges of a MultiParameterCase's
    further ``uncertain_fields`` (Burgers' mode amplitudes b_k, which may be negative) are
    left out. A plain list of names (no classes) gives no bounds."""
    if not isinstance(known_cases, Mapping):
        return {}
    bounds: dict[str, dict[str, float]] = {}
    for name, cls in known_cases.items():
        bound = getattr(cls, "parameter_lower_bound", None)
        if not dataclasses.is_dataclass(cls) or not _is_number(bound):
            continue
        further = {f"{p}_range" for p in tuple(getattr(cls, "uncertain_fields", ()))[1:]}
        ranges = [f.name for f in dataclasses.fields(cls)
                  if f.name.endswith("_range") and f.name not in further]
        bounds[name] = {key: float(bound) for key in ranges}
    return bounds


def _order_vs_nodes(case: str, section: Mapping[str, Any]) -> list[tuple[str, str]]:
    """N_s Gauss nodes are exact to degree 2N_s - 1: projecting order P needs 2P <= 2N_s - 1."""
    checks = [(("pce", "order"), ("quadrature", "n_nodes")),
              (("decay", "max_degree"), ("decay", "n_nodes"))]
    problems = []
    for (order_sec, order_key), (nodes_sec, nodes_key) in checks:
        order = (section.get(order_sec) or {}).get(order_key) if isinstance(
            section.get(order_sec), dict) else None
        nodes = (section.get(nodes_sec) or {}).get(nodes_key) if isinstance(
            section.get(nodes_sec), dict) else None
        smolyak = nodes_sec == "quadrature" and (section.get("quadrature") or {}).get(
            "rule") == "smolyak"  # its level is checked instead (pinnpce.config.xi_space)
        if isinstance(order, int) and isinstance(nodes, int) and not isinstance(order, bool) \
                and nodes >= 1 and 2 * order > 2 * nodes - 1 and not smolyak:
            order_path = f"{case}.{order_sec}.{order_key}"
            nodes_path = f"{case}.{nodes_sec}.{nodes_key}"
            problems.append((order_path, (
                f"{order_path} = {order} is too large for {nodes_path} = {nodes}: "
                f"N_s Gauss nodes integrate exactly to degree 2N_s - 1 = {2 * nodes - 1} and "
                f"projecting order P needs 2P = {2 * order} <= 2N_s - 1; set {nodes_path} >= "
                f"{order + 1} or {order_path} <= {nodes - 1}")))
    return problems


def family_problems(filled: Mapping[str, Any], given: Mapping[str, Any],
                    case_families: Mapping[str, str]) -> list[tuple[str, str]]:
    """pde.family against quadrature.family, and the shape keys each family needs.

    Runs on the schema-filled config, so ``quadrature.family`` holds its schema default
    when the file (``given``, the config before filling) leaves it out; the message then
    says so. An absent ``pde.family`` is the case's own default (``case_families``, from
    the case dataclasses; unknown there: the quadrature's).
    The shape-key ranges (alpha, beta > -1, shape > 0) are the schema's.
    """
    problems = []
    for case, section in filled.items():
        if case in GLOBAL_KEYS or not isinstance(section, dict):
            continue
        pde, quadrature = section.get("pde"), section.get("quadrature")
        pde = pde if isinstance(pde, dict) else {}
        if not isinstance(quadrature, dict) or not isinstance(quadrature.get("family"), str):
            continue
        quadrature_family = quadrature["family"]
        pde_given = "family" in pde
        quadrature_given = "family" in (_get(given, (case, "quadrature")) or {})
        family = pde["family"] if pde_given else case_families.get(case, quadrature_family)
        if family != quadrature_family:
            where = f"{case}.pde.family"
            problems.append((where, (
                f"{where} = {family!r}{'' if pde_given else ' (the case default)'} differs "
                f"from {case}.quadrature.family = {quadrature_family!r}"
                f"{'' if quadrature_given else ' (the default)'}: the quadrature must match "
                "the distribution of xi; set both")))
        problems += family_shape_problems(case, pde, family)
    return problems


def family_shape_problems(case: str, pde: Mapping[str, Any], family: object, prefix: str = "",
                          needed_by: str = "family") -> list[tuple[str, str]]:
    """(key path, one-line message) for each shape key of ``pde`` (``<prefix>jacobi_alpha``,
    ``<prefix>jacobi_beta``, ``<prefix>laguerre_shape``) that ``family`` needs and lacks, or
    has but does not take. ``prefix``: ``""`` for ν's keys, ``"<p>_"`` for a further
    uncertain field p; ``needed_by``: how the missing-key message names the family's key
    (``family`` or ``<case>.pde.<p>_family``)."""
    problems: list[tuple[str, str]] = []
    needed = FAMILY_SHAPE_KEYS.get(family, ()) if isinstance(family, str) else ()
    for shape in sorted({k for keys in FAMILY_SHAPE_KEYS.values() for k in keys}):
        key = f"{prefix}{shape}"
        where = f"{case}.pde.{key}"
        if shape in needed and key not in pde:
            problems.append((where, (
                f"{where}: missing; {needed_by} {family} needs "
                f"{' and '.join(f'{case}.pde.{prefix}{k}' for k in needed)}")))
        elif key in pde and shape not in needed:
            problems.append((where, (
                f"{where}: applies only to family {shape.partition('_')[0]}, but "
                f"{case}.pde.{prefix}family is {family!r}; remove the key or change the "
                "family")))
    return problems


def case_families(known_cases: Any) -> dict[str, str]:
    """The default ``family`` field of each case dataclass in ``known_cases`` (name -> class)."""
    if not isinstance(known_cases, Mapping):
        return {}
    families = {}
    for name, cls in known_cases.items():
        if dataclasses.is_dataclass(cls):
            for f in dataclasses.fields(cls):
                if f.name == "family" and isinstance(f.default, str):
                    families[name] = f.default
    return families


def _range_problems(case: str, where: str, key: str, value: Any,
                    lower_bounds: Mapping[str, float]) -> list[tuple[str, str]]:
    """A ``*_range`` / ``*bounds`` pair [low, high] out of order, or below the case's bound."""
    problems: list[tuple[str, str]] = []
    pair = isinstance(value, list) and len(value) == 2 and all(map(_is_number, value))
    if pair and (key.endswith("_range") or key.endswith("bounds")):
        low, high = value
        strict = key.endswith("_range")
        if (low >= high) if strict else (low > high):
            relation = "below" if strict else "at most"
            problems.append((where, (
                f"{where}: lower end {low} must be {relation} the upper end {high} "
                "(write [low, high])")))
        elif key in lower_bounds and low <= lower_bounds[key]:
            bound = lower_bounds[key]
            relation = "positive" if bound == 0 else f"above {bound:g}"
            problems.append((where, (
                f"{where}: must be {relation}, got [{low}, {high}] (the {case} case "
                f"declares parameter_lower_bound = {bound:g})")))
    return problems


def _bound_pair_problems(section: Mapping[str, Any], parent: tuple[str, ...], key: str,
                         value: Any, where: str) -> list[tuple[str, str]]:
    """A lower-bound key (:data:`_BOUND_SUFFIXES`) above its upper-bound partner key."""
    problems: list[tuple[str, str]] = []
    for low_suffix, high_suffix in _BOUND_SUFFIXES:
        if key.endswith(low_suffix) or key == low_suffix.lstrip("_"):
            partner = key[: -len(low_suffix)] + high_suffix if key.endswith(
                low_suffix) else high_suffix.lstrip("_")
            parent_section = _get(section, parent[1:])
            high = parent_section.get(partner) if isinstance(parent_section, dict) else None
            if _is_number(value) and _is_number(high) and value > high:
                high_where = ".".join((*parent, partner))
                problems.append((where, (
                    f"{where} = {value} is above {high_where} = {high}: "
                    "the lower bound must not exceed the upper bound")))
    return problems


def value_problems(case: str, section: Mapping[str, Any],
                   lower_bounds: Mapping[str, float] | None = None) -> list[tuple[str, str]]:
    """Ranges, bounds, horizons and risk levels anywhere inside one case section.

    ``lower_bounds``: ``{"<p>_range": bound}`` of the case (:func:`range_lower_bounds`);
    the lower end of such a range must be above the bound.
    """
    lower_bounds = lower_bounds or {}
    problems: list[tuple[str, str]] = []
    for parent, key, value in _walk(section, (case,)):
        where = ".".join((*parent, key))
        items = value if isinstance(value, list) else [value]
        if any(isinstance(v, float) and not math.isfinite(v) for v in items):
            problems.append((where, f"{where}: must be a finite number, got {value!r}"))
            continue
        problems += _range_problems(case, where, key, value, lower_bounds)
        if key == "horizon" or key.endswith("_horizon"):
            if _is_number(value) and value < 1:
                problems.append((where, (
                    f"{where}: the prediction horizon must be at least 1 step, got {value}")))
        if key == "delta" or key.endswith("_delta") or key == "deltas":
            values = value if isinstance(value, list) else [value]
            bad = [v for v in values if _is_number(v) and not 0 < v < 1]
            if bad:
                problems.append((where, (
                    f"{where}: risk level delta must lie in the open interval (0, 1), "
                    f"got {bad[0] if not isinstance(value, list) else value}")))
        problems += _bound_pair_problems(section, parent, key, value, where)
    return problems


def chance_problems(filled: Mapping[str, Any]) -> list[tuple[str, str]]:
    """An enabled chance constraint without a bound, in a config the schema has filled."""
    problems = []
    for case, section in filled.items():
        if case in GLOBAL_KEYS or not isinstance(section, dict):
            continue
        smpc = section.get("smpc")
        chance = smpc.get("chance") if isinstance(smpc, dict) else None
        if not isinstance(chance, dict) or chance.get("enabled") is not True:
            continue
        if chance.get("upper") is None and chance.get("lower") is None:
            where = f"{case}.smpc.chance"
            problems.append((where, (
                f"{where}: the chance constraint is enabled (the default) but has no bound: "
                f"set {where}.upper and/or .lower (and .sensors, the x positions, for a field "
                f"state), or {where}.enabled: false")))
    return problems


def _case_lengths(case_class: Any, section: Mapping[str, Any]) -> tuple[float, ...] | None:
    """The periodic box lengths of a case (its class built with ``<case>.pde``), if it builds."""
    pde = section.get("pde") if isinstance(section.get("pde"), dict) else {}
    try:
        lengths = case_class(**pde).lengths
        return tuple(float(v) for v in lengths)
    except Exception:  # a bad pde override is reported by _pde_key_problems / the stage
        return None


def _sensor_position_problems(case: str, lengths: tuple[float, ...] | None,
                              smpc: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Point sensors on a domain that is not 1D; sensor/chance positions outside [0, L]."""
    problems: list[tuple[str, str]] = []
    measurement = smpc.get("measurement") if isinstance(smpc.get("measurement"), dict) else {}
    chance = smpc.get("chance") if isinstance(smpc.get("chance"), dict) else {}
    if measurement.get("sensors") == "points" and lengths is not None and len(lengths) != 1:
        where = f"{case}.smpc.measurement.sensors"
        problems.append((where, f"{where}: point sensors need a 1D field state; the {case} "
                                "state is measured as a whole (sensors: full)"))
    for where, values in ((f"{case}.smpc.measurement.positions", measurement.get("positions")),
                          (f"{case}.smpc.chance.sensors", chance.get("sensors"))):
        if not isinstance(values, list) or lengths is None or len(lengths) != 1:
            continue
        outside = [v for v in values if _is_number(v) and not 0.0 <= v <= lengths[0]]
        if outside:
            problems.append((where, (
                f"{where}: position(s) {outside} lie outside the domain [0, {lengths[0]:g}] "
                f"of {case}; give x inside it")))
    return problems


def _actuator_sweep_problems(case: str, case_class: Any,
                             smpc: Mapping[str, Any]) -> list[tuple[str, str]]:
    """An actuator sweep on a case without actuator shapes, a uniform item with count != 1,
    or repeated counts."""
    problems: list[tuple[str, str]] = []
    actuators = smpc.get("actuators") if isinstance(smpc.get("actuators"), dict) else {}
    sweep = actuators.get("sweep")
    if not isinstance(sweep, list) or not sweep:
        return problems
    where = f"{case}.smpc.actuators.sweep"
    if not callable(getattr(case_class, "actuator_shapes", None)):
        problems.append((where, f"{where}: case {case} has no actuator shapes (its state is "
                                "not a field over x): remove the sweep"))
        return problems
    counts = []
    for i, item in enumerate(sweep):
        if not isinstance(item, dict):
            continue
        count = item.get("count")  # filled by the schema (smpc.actuators.sweep items)
        if item.get("kind") == "uniform" and count not in (None, 1):
            problems.append((f"{where}[{i}]", (
                f"{where}[{i}]: the uniform input is one actuator; drop count or set 1")))
        counts.append(1 if item.get("kind") == "uniform" else count)
    if len(set(map(str, counts))) != len(counts):
        problems.append((where, (
            f"{where}: actuator counts must be distinct (metrics <case>.actuators.m<count>),"
            f" got {counts}")))
    return problems


def smpc_problems(config: Mapping[str, Any], known_cases: Any) -> list[tuple[str, str]]:
    """``<case>.smpc`` checks that need the case: sensor positions inside the domain [0, L]
    (``measurement.positions``, ``chance.sensors``), point sensors only on a 1D domain,
    actuator sweeps only for cases with actuator shapes, distinct counts, uniform = 1."""
    if not isinstance(known_cases, Mapping):
        return []
    problems = []
    for case, case_class in known_cases.items():
        section = config.get(case)
        smpc = section.get("smpc") if isinstance(section, dict) else None
        if not isinstance(smpc, dict):
            continue
        lengths = _case_lengths(case_class, section)
        problems += _sensor_position_problems(case, lengths, smpc)
        problems += _loop_actuator_problems(case, case_class, smpc)
        problems += _field_state_problems(case, case_class, smpc)
        problems += _baseline_variant_problems(case, case_class, section.get("baseline"))
        problems += _actuator_sweep_problems(case, case_class, smpc)
    return problems


def _field_state_problems(case: str, case_class: Any,
                          smpc: Mapping[str, Any]) -> list[tuple[str, str]]:
    """What the smpc stage needs of a field state (a case without ``mode_amplitude``, the
    AmplitudeMode capability): an enabled chance constraint names its ``sensors`` (the x
    positions of the rows); the uniform input on the shift map (``map: surrogate``, or
    ``auto`` with the uniform input) needs GalileanShift (``galilean_speed``), else
    ``map: discretized``."""
    if callable(getattr(case_class, "mode_amplitude", None)):
        return []
    problems = []
    chance = smpc.get("chance") if isinstance(smpc.get("chance"), dict) else {}
    if chance.get("enabled") is True and not chance.get("sensors"):
        where = f"{case}.smpc.chance.sensors"
        problems.append((where, (
            f"{where}: the chance constraint is enabled and the {case} state is a field over "
            f"x: give the sensor positions of its rows, e.g. sensors: [0.5], or set "
            f"{case}.smpc.chance.enabled: false")))
    loop = smpc.get("loop_actuators") if isinstance(smpc.get("loop_actuators"), dict) else {}
    uniform = loop.get("kind") in (None, "uniform")
    shift_map = smpc.get("map") == "surrogate" or (uniform and smpc.get("map") in (None, "auto"))
    if shift_map and uniform and getattr(case_class, "galilean_speed", None) is None:
        where = f"{case}.smpc.map"
        problems.append((where, (
            f"{where}: {smpc.get('map') or 'auto'} with the uniform input is the shift map, "
            f"which needs the GalileanShift capability (galilean_speed) that case {case} "
            "lacks: set map: discretized (the PDE stepped at each node; needs SpectralModel) "
            "or name actuators in loop_actuators")))
    return problems


def _baseline_variant_problems(case: str, case_class: Any,
                               baseline: Any) -> list[tuple[str, str]]:
    """``<case>.baseline.variants``: b and c run the shift map over the samples, which a
    field state needs GalileanShift (``galilean_speed``) for."""
    if callable(getattr(case_class, "mode_amplitude", None)) or not isinstance(baseline, dict):
        return []
    shifted = [v for v in baseline.get("variants") or () if v in ("b", "c")]
    if not shifted or getattr(case_class, "galilean_speed", None) is not None:
        return []
    where = f"{case}.baseline.variants"
    return [(where, f"{where}: {', '.join(shifted)} run the shift map over the samples, which "
                    f"needs the GalileanShift capability (galilean_speed) that case {case} "
                    "lacks: set variants: [a] (the default is [a, b, c])")]


def _loop_actuator_problems(case: str, case_class: Any,
                            smpc: Mapping[str, Any]) -> list[tuple[str, str]]:
    """``<case>.smpc.loop_actuators``: a non-uniform set needs the case's actuator shapes and
    not the shift map (``map: surrogate``); the uniform input is one actuator."""
    loop = smpc.get("loop_actuators")  # filled by the schema: kind and count present
    if not isinstance(loop, dict) or loop.get("kind") in (None, "uniform"):
        if isinstance(loop, dict) and loop.get("count") not in (None, 1):
            where = f"{case}.smpc.loop_actuators.count"
            return [(where, f"{where}: the uniform input is one actuator; drop count or set 1")]
        return []
    where = f"{case}.smpc.loop_actuators.kind"
    if not callable(getattr(case_class, "actuator_shapes", None)):
        return [(where, f"{where}: case {case} has no actuator shapes (its state is not a "
                        "field over x): remove loop_actuators (the uniform input)")]
    if smpc.get("map") == "surrogate":
        return [(where, f"{where}: {loop.get('kind')!r} needs the discretized map; "
                        f"{case}.smpc.map is 'surrogate' (the shift map of the uniform input): "
                        "set map: auto or discretized")]
    return []


def pde_keys(known_cases: Any) -> dict[str, list[str]]:
    """Accepted ``<case>.pde`` keys: the dataclass fields of each case class, when given.

    ``known_cases`` may be ``pinnpce.pdes.CASES`` (name -> case dataclass); a plain
    list of names gives no per-case keys.
    """
    if not isinstance(known_cases, Mapping):
        return {}
    keys = {}
    for name, cls in known_cases.items():
        if dataclasses.is_dataclass(cls):
            keys[name] = [f.name for f in dataclasses.fields(cls) if f.name != "name"]
    return keys


def pde_key_problems(config: Mapping[str, Any],
                      pde_keys: Mapping[str, Sequence[str]]) -> list[tuple[str, str]]:
    """``<case>.pde`` keys the case's dataclass does not have (``get_case`` would refuse them)."""
    problems = []
    for case, allowed in pde_keys.items():
        section = config.get(case)
        pde = section.get("pde") if isinstance(section, dict) else None
        if not isinstance(pde, dict):
            continue
        for key in pde:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), list(allowed), n=1)
                where = f"{case}.pde.{key}"
                problems.append((where, (
                    f"{where}: the {case} case has no parameter {key!r}"
                    + (f" (did you mean {close[0]!r}?)" if close else "")
                    + f"; accepted: {', '.join(allowed)}")))
    return problems


def _get(section: Mapping[str, Any], path: Sequence[str]) -> Any:
    for key in path:
        section = section.get(key) if isinstance(section, dict) else None
    return section
