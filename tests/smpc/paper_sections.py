"""The paper's SMPC sections of config/config.yaml for the smpc tests (the one source of the
per-case values), with a test's overrides deep-merged over them."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from pinnpce.config import fill_section, load_config, merge_configs, stage_params
from pinnpce.pdes import CASES
from pinnpce.smpc.experiments.settings import BaselineSettings, SMPCSettings

PAPER_CONFIG = Path(__file__).resolve().parents[2] / "config" / "config.yaml"


@lru_cache(maxsize=1)
def paper_config() -> dict[str, Any]:
    """config/config.yaml, validated, with the schema's defaults filled."""
    return load_config(PAPER_CONFIG, known_cases=CASES)


def smpc_section(case: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The paper's ``<case>.smpc`` with ``overrides`` deep-merged and, unless they set it,
    ``chance.epsilon_p = 0`` (a number: the library tests give ε_P explicitly)."""
    section = merge_configs(paper_config()[case]["smpc"], {"chance": {"epsilon_p": 0.0}})
    return fill_section("smpc", merge_configs(section, overrides or {}), where=f"{case}.smpc")


def paper_smpc(case: str, overrides: dict[str, Any] | None = None) -> SMPCSettings:
    """:func:`smpc_section` as :class:`SMPCSettings`."""
    return SMPCSettings.from_section(smpc_section(case, overrides), f"{case}.smpc")


def paper_baseline(case: str, overrides: dict[str, Any] | None = None) -> BaselineSettings:
    """The paper's ``<case>.baseline`` with ``overrides``, as :class:`BaselineSettings`."""
    section = merge_configs(paper_config()[case]["baseline"], overrides or {})
    return BaselineSettings.from_section(
        fill_section("baseline", section, where=f"{case}.baseline"), f"{case}.baseline")


def paper_params(case: str, stage: str, **sections: dict[str, Any]) -> dict[str, Any]:
    """``stage_params`` of the paper config for ``case``/``stage`` with each named section
    (``smpc={...}``, ``baseline={...}``, ``pde={...}``) deep-merged over the paper's."""
    params = stage_params(paper_config(), case, stage)
    for name, override in sections.items():
        params[name] = merge_configs(params.get(name) or {}, override)
    return params
