"""The exact params of each stage: the config pieces its registry spec reads, nothing else.

So Snakemake reruns exactly the rules whose params an edit changes (an edit of
``ns.smpc.rho`` reruns the NS SMPC, its baseline, the figures drawn from them and the
tables; the PINN does not). :func:`params_json` is the canonical JSON the rules pass.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pinnpce.config.errors import ConfigError
from pinnpce.config.keys import GLOBAL_KEYS
from pinnpce.config.registry import CASE_STAGES, STAGE_SPECS, stage_spec
from pinnpce.config.schema import fill_section
from pinnpce.config.yaml_files import default_schema_path, load_yaml

__all__ = ["global_defaults", "global_param", "params_json", "stage_params"]


def _case_section(config: Mapping[str, Any], case: str) -> Mapping[str, Any]:
    """The section of ``case`` (a :class:`ConfigError` naming the configured cases if none)."""
    cases = config.get("cases", [])
    if case not in config or not isinstance(config[case], Mapping):
        raise ConfigError([
            f"case {case!r} has no section in the config (cases: {', '.join(map(str, cases))})"
        ])
    return config[case]


def _read_section(stage: str, key: str, value: Any) -> Any:
    """Section ``key`` as ``stage`` reads it: without the keys its spec ``excludes``."""
    drop = STAGE_SPECS[stage].excludes.get(key, ())
    if not drop or not isinstance(value, Mapping):
        return value
    return {k: v for k, v in value.items() if k not in drop}


def _figure_sections(config: Mapping[str, Any],
                     needs: Sequence[tuple[str, str]]) -> dict[str, dict[str, Any]]:
    """Per needed case, the config sections read by the stages whose artifacts a figure draws.

    Plus the stage spec's ``drawn_with`` (``decay``: ``pce``, the plot marks the order P).
    An edit to any other section leaves the figure's params, hence the figure, alone.
    """
    sections: dict[str, dict[str, Any]] = {}
    for case, stage in needs:
        spec = STAGE_SPECS.get(stage)
        if spec is None or not spec.per_case:
            raise ConfigError([f"figure needs unknown stage {stage!r}; stages: "
                               f"{', '.join(CASE_STAGES)}"])
        wanted = [key for key in spec.reads if key not in GLOBAL_KEYS]
        wanted += [key for key in spec.drawn_with if key not in wanted]
        case_section = _case_section(config, case)
        chosen = sections.setdefault(case, {})
        for key in wanted:
            value = _read_section(stage, key, case_section.get(key, {}))
            if key in chosen and isinstance(chosen[key], Mapping) and isinstance(value, Mapping):
                value = {**chosen[key], **value}  # two stages of one section: what either reads
            chosen[key] = value
    return {case: dict(sorted(chosen.items())) for case, chosen in sections.items()}


def _figure_params(config: Mapping[str, Any], figure: str | None,
                   figure_cases: Sequence[str] | None,
                   figure_needs: Sequence[tuple[str, str]] | None) -> dict[str, Any]:
    """:func:`stage_params` of one ``figures`` job."""
    if not figure:
        raise ConfigError(["stage 'figures' needs a figure name"])
    if figure_needs is not None:
        sections = _figure_sections(config, figure_needs)
        return copy.deepcopy({"figure": figure, "cases": sorted(sections), **sections})
    cases = list(figure_cases if figure_cases is not None else config.get("cases", []))
    return copy.deepcopy({"figure": figure, "cases": cases,
                          **{name: _case_section(config, name) for name in cases}})


def _tables_params(config: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`stage_params` of the ``tables`` job: every case's whole section."""
    cases = list(config.get("cases", []))
    return copy.deepcopy({
        "cases": cases, "seed": _global(config, "seed"),
        "paper_values": _global(config, "paper_values"),
        **{name: _case_section(config, name) for name in cases},
    })


def _pce_params(section: Mapping[str, Any], case: str) -> dict[str, Any]:
    """The ``pce`` params of a stage: the pce section with the quadrature family, N_s and
    (where set) the keys of a non-tensor rule riding along."""
    quadrature = fill_section("quadrature", section.get("quadrature"),
                              where=f"{case}.quadrature")
    return {
        **section.get("pce", {}),
        "family": quadrature["family"],
        "n_nodes": quadrature["n_nodes"],
        # the rule's keys ride along only where set (a tensor rule's params unchanged)
        **{key: quadrature[key] for key in QUADRATURE_RULE_KEYS if key in quadrature},
    }


def stage_params(config: Mapping[str, Any], case: str | None, stage: str, *,
                 figure: str | None = None,
                 figure_cases: Sequence[str] | None = None,
                 figure_needs: Sequence[tuple[str, str]] | None = None) -> dict[str, Any]:
    """The exact params dict a stage receives (docs/INTERFACES.md, "Stage functions").

    Per-case stages get the case sub-sections they read plus ``seed``/``device``
    where listed; ``pce`` params are ``{"order": P, "family": ..., "n_nodes": N_s}``
    (the quadrature rides along because the projection needs it).
    ``figures`` (one job per figure) gets ``{"figure": name, "cases": [...],
    <case>: {<section>: ...}}``: with ``figure_needs`` (the ``(case, stage)``
    pairs it draws, ``pinnpce.stages.figures.FIGURES``) only the sections those
    stages read (see :func:`_figure_sections`), so an SMPC edit redraws only the
    figures of SMPC artifacts; without it, the whole sections of ``figure_cases``
    (default all). ``tables`` gets ``{"cases", "seed", "paper_values", <case>: <section>}``
    for every case (the scaling table is regenerated from the config).
    Nothing else: an edit elsewhere does not change these params, so Snakemake
    reruns exactly the rules whose params changed.
    """
    if stage == "figures":
        return _figure_params(config, figure, figure_cases, figure_needs)
    if stage == "tables":
        return _tables_params(config)
    spec = stage_spec(stage)
    if case is None:
        raise ConfigError([f"stage {stage!r} needs a case"])
    section = _case_section(config, case)
    params: dict[str, Any] = {}
    for key in spec.reads:
        if key in GLOBAL_KEYS:
            params[key] = _global(config, key)
        elif key == "pce":
            params["pce"] = _pce_params(section, case)
        else:
            params[key] = _read_section(stage, key, section.get(key, {}))
    return copy.deepcopy(params)


#: The ``quadrature`` keys of a rule other than the tensor Gauss rule (pinnpce.pinn.xi_rules).
QUADRATURE_RULE_KEYS = ("rule", "level", "growth", "univariate", "max_points")


def global_defaults(schema_path: str | Path | None = None) -> dict[str, Any]:
    """The defaults of the top-level keys (``seed``, ``device``, ``paper_values``), read from
    the top-level schema (the one place they are written)."""
    top = load_yaml(Path(schema_path or default_schema_path()))
    return {key: copy.deepcopy(spec["default"])
            for key, spec in (top.get("properties") or {}).items()
            if isinstance(spec, dict) and "default" in spec}


def _global(config: Mapping[str, Any], key: str) -> Any:
    """``config[key]``, or the schema's default of that top-level key."""
    return config[key] if key in config else global_defaults()[key]


def global_param(params: Mapping[str, Any], key: str) -> Any:
    """A top-level key of a stage's params (``seed``, ``device``): the given value, or the
    schema's default where a caller of the stage left it out."""
    return params[key] if key in params else global_defaults()[key]


def params_json(params: Mapping[str, Any]) -> str:
    """Canonical JSON of a params dict (sorted keys): what rules pass on the command line."""
    return json.dumps(params, sort_keys=True, separators=(",", ":"))
