"""PDE benchmarks: one module per case, each satisfying :class:`PDECase`.

``get_case(name, **overrides)`` builds a case from its registry name with the
paper's settings as defaults; ``overrides`` are the ``<case>.pde`` config
section (e.g. ``nu_range: [0.008, 0.012]``). To add a PDE, write a module with
a frozen dataclass satisfying :class:`PDECase` and add it to ``CASES``.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from pinnpce.pdes.base import PDECase, PDEConfigError, UncertainParameter, periodic_grid
from pinnpce.pdes.burgers import Burgers
from pinnpce.pdes.kdv import KdV
from pinnpce.pdes.navier_stokes import TaylorGreen

__all__ = [
    "CASES", "Burgers", "KdV", "PDECase", "PDEConfigError", "TaylorGreen",
    "UncertainParameter", "get_case", "periodic_grid", "output_grid",
]

CASES: dict[str, type] = {"burgers": Burgers, "kdv": KdV, "ns": TaylorGreen}


def get_case(name: str, **overrides: Any) -> PDECase:
    """The case registered as ``name`` with ``overrides`` applied (paper values by default).

    Raises:
        PDEConfigError: unknown case name (lists the known ones) or unknown
            override key (names it and the accepted keys).
    """
    try:
        cls = CASES[name]
    except KeyError:
        raise PDEConfigError(
            f"case {name!r} has no PDE module; known cases: {sorted(CASES)} "
            "(add a module to pinnpce/pdes and register it in CASES)"
        ) from None
    allowed = {f.name for f in fields(cls) if f.name not in ("name",)}
    unknown = sorted(set(overrides) - allowed)
    if unknown:
        raise PDEConfigError(
            f"{name}.pde: unknown key(s) {unknown}; accepted: {sorted(allowed)}"
        )
    clean = {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}
    case = cls(**clean)
    case.parameter  # validates the range  # noqa: B018
    return case


def output_grid(case: PDECase, grid: dict[str, int] | None = None) -> dict[str, Any]:
    """The output grid of a case: ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}``.

    Space is periodic without the endpoint; t = linspace(0, T, nt).
    ``grid`` keys: ``nt``, ``nx`` and, for 2D, ``ny`` (defaults: the case's).
    """
    import numpy as np

    spec = dict(case.default_grid)
    spec.update(grid or {})
    out: dict[str, Any] = {"t": np.linspace(0.0, case.T, int(spec["nt"]))}
    for name, length in zip(case.space_names, case.lengths, strict=True):
        out[name] = periodic_grid(length, int(spec[f"n{name}"]))
    return out
