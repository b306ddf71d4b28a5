"""PDE benchmarks: one module per case, each satisfying :class:`PDECase`.

``get_case(name, **overrides)`` builds a case from its registry name with the
paper's settings as defaults; ``overrides`` are the ``<case>.pde`` config
section (e.g. ``nu_range: [0.008, 0.012]``).

Cases are discovered: every module of this package (other than ``base`` and
``_``-prefixed ones) that sets a module-level ``CASE = <its frozen dataclass>``
is registered in :data:`CASES` under the dataclass's ``name`` default. To add a
PDE, write one module with such a dataclass and ``CASE``; nothing else in the
package lists the cases.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import MISSING, fields, is_dataclass
from typing import Any

from pinnpce.pdes.base import (
    PDECase,
    PDEConfigError,
    UncertainParameter,
    periodic_grid,
    uncertain_parameters,
)
from pinnpce.pdes.burgers import Burgers
from pinnpce.pdes.kdv import KdV
from pinnpce.pdes.navier_stokes import TaylorGreen

__all__ = [
    "CASES", "Burgers", "KdV", "PDECase", "PDEConfigError", "TaylorGreen",
    "UncertainParameter", "discover_cases", "get_case", "periodic_grid", "output_grid",
]

_NOT_CASE_MODULES = ("base",)


def _case_name(cls: type, module: str) -> str:
    """The ``name`` field default of a case dataclass (its registry key)."""
    if not is_dataclass(cls):
        raise TypeError(f"pinnpce.pdes.{module}.CASE must be a case dataclass, got {cls!r}")
    for f in fields(cls):
        if f.name == "name" and f.default is not MISSING and isinstance(f.default, str):
            return f.default
    raise TypeError(f"pinnpce.pdes.{module}.CASE ({cls.__name__}) needs a field "
                    "name: str = '<registry key>'")


def discover_cases() -> dict[str, type]:
    """Every case of this package: ``{name: dataclass}`` from the modules' ``CASE``, in
    module-name order. Raises TypeError on a malformed ``CASE`` or a name used twice."""
    found: dict[str, type] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_") or info.name in _NOT_CASE_MODULES:
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        cls = getattr(module, "CASE", None)
        if cls is None:
            continue
        name = _case_name(cls, info.name)
        if name in found:
            raise TypeError(f"case name {name!r} is used by {found[name].__name__} and "
                            f"{cls.__name__} (pinnpce.pdes.{info.name}): names must be unique")
        found[name] = cls
    return found


CASES: dict[str, type] = discover_cases()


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
            "(add a module to pinnpce/pdes that sets CASE = <its dataclass>)"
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
    uncertain_parameters(case)  # and those of further uncertain fields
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
