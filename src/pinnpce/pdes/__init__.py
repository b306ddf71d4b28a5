"""PDE benchmarks: one module per case, each satisfying :class:`PDECase`.

``get_case(name, **overrides)`` builds a case from its registry name with the
paper's settings as defaults; ``overrides`` are the ``<case>.pde`` config
section (e.g. ``nu_range: [0.008, 0.012]``).

Cases are discovered: every module of this package (other than ``base`` and
``_``-prefixed ones) that sets a module-level ``CASE = <its frozen dataclass>``
is registered in :data:`CASES` under the dataclass's ``name`` default, and its
dataclass is importable from here under its class name (``from pinnpce.pdes import
Burgers``). To add a PDE, write one module with such a dataclass and ``CASE``; nothing
else in the package lists the cases (this module imports none by hand).

A case may also live outside the package: the environment variable
``PINNPCE_CASE_PACKAGES`` (:data:`CASE_PACKAGES_ENV`) names importable packages,
separated by commas, whose modules are scanned by the same rule (e.g.
``PINNPCE_CASE_PACKAGES=my_cases``). It is read once, when ``pinnpce.pdes`` is first
imported, so set it in the environment of everything that runs the case (pytest,
``snakemake`` and, through it, each job).
"""

from __future__ import annotations

import importlib
import math
import numbers
import os
import pkgutil
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, fields, is_dataclass
from typing import Any

from pinnpce.pdes.base import (
    PDECase,
    PDEConfigError,
    UncertainParameter,
    periodic_grid,
    uncertain_parameters,
)

__all__ = [
    "CASES", "CASE_PACKAGES_ENV", "CaseDiscoveryError", "PDECase", "PDEConfigError",
    "UncertainParameter", "case_packages", "discover_cases", "get_case", "periodic_grid",
    "output_grid",
]  # and the class name of every discovered case (below)

#: The environment variable naming extra case packages (comma-separated import names).
CASE_PACKAGES_ENV = "PINNPCE_CASE_PACKAGES"

_NOT_CASE_MODULES = ("base",)


class CaseDiscoveryError(PDEConfigError):
    """A package named in ``PINNPCE_CASE_PACKAGES`` does not import or is not a package."""


def _case_name(cls: type, module: str) -> str:
    """The ``name`` field default of a case dataclass (its registry key); ``module`` is the
    module's full import name."""
    if not is_dataclass(cls):
        raise TypeError(f"{module}.CASE must be a case dataclass, got {cls!r}")
    for f in fields(cls):
        if f.name == "name" and f.default is not MISSING and isinstance(f.default, str):
            return f.default
    raise TypeError(f"{module}.CASE ({cls.__name__}) needs a field "
                    "name: str = '<registry key>'")


def case_packages(environ: Mapping[str, str] | None = None) -> list[str]:
    """The packages scanned for cases: ``pinnpce.pdes``, then each package named in
    ``PINNPCE_CASE_PACKAGES`` (comma-separated; blanks ignored) of ``environ``
    (default ``os.environ``)."""
    value = (os.environ if environ is None else environ).get(CASE_PACKAGES_ENV, "")
    extra = [name.strip() for name in value.split(",") if name.strip()]
    return [__name__, *(name for name in extra if name != __name__)]


def _package_modules(package: str) -> Iterable[str]:
    """Full names of the candidate case modules of ``package``, in module-name order."""
    if package == __name__:
        path = __path__
    else:
        try:
            imported = importlib.import_module(package)
        except ImportError as error:
            raise CaseDiscoveryError(
                f"{CASE_PACKAGES_ENV}: cannot import case package {package!r} ({error}); put "
                f"its parent folder on PYTHONPATH or remove it from {CASE_PACKAGES_ENV}"
            ) from error
        path = getattr(imported, "__path__", None)
        if path is None:
            raise CaseDiscoveryError(
                f"{CASE_PACKAGES_ENV}: {package!r} is a module, not a package (a folder with "
                "__init__.py holding the case modules)")
    for info in sorted(pkgutil.iter_modules(path), key=lambda m: m.name):
        if info.name.startswith("_") or (package == __name__ and info.name in _NOT_CASE_MODULES):
            continue
        yield f"{package}.{info.name}"


def discover_cases(packages: Iterable[str] | None = None) -> dict[str, type]:
    """Every case: ``{name: dataclass}`` from the ``CASE`` of each module of ``packages``
    (default :func:`case_packages`: this package, then ``PINNPCE_CASE_PACKAGES``), in
    package then module-name order. Raises TypeError on a malformed ``CASE`` or a name used
    twice, :class:`CaseDiscoveryError` naming the variable for a package that does not
    import or is not a package."""
    found: dict[str, type] = {}
    where: dict[str, str] = {}
    for package in case_packages() if packages is None else packages:
        for module_name in _package_modules(package):
            module = importlib.import_module(module_name)
            cls = getattr(module, "CASE", None)
            if cls is None:
                continue
            name = _case_name(cls, module_name)
            if name in found:
                raise TypeError(f"case name {name!r} is used by {found[name].__name__} "
                                f"({where[name]}) and {cls.__name__} ({module_name}): names "
                                "must be unique")
            found[name] = cls
            where[name] = module_name
    return found


def _case_classes(cases: dict[str, type]) -> dict[str, type]:
    """``{class name: dataclass}`` of the discovered cases, exported from this package.
    Raises TypeError where a class name is one of this package's own names."""
    classes = {cls.__name__: cls for cls in cases.values()}
    clashes = sorted(set(classes) & set(__all__))
    if clashes:
        raise TypeError(f"case class name(s) {clashes} are names of pinnpce.pdes itself: "
                        "rename the dataclass")
    return classes


CASES: dict[str, type] = discover_cases()
# Each case's dataclass under its class name (Burgers, KdV, TaylorGreen, ...), from the
# discovery: no case is imported by hand.
globals().update(_case_classes(CASES))
__all__ += sorted(cls.__name__ for cls in CASES.values())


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
            "(add a module to pinnpce/pdes, or to a package named in "
            f"{CASE_PACKAGES_ENV}, that sets CASE = <its dataclass>)"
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


#: Largest output grid (nt times the space points) :func:`output_grid` builds.
MAX_OUTPUT_GRID_POINTS = 10**8


def _checked_grid(grid: Any) -> dict[str, int]:
    """The ``grid`` section (None: empty) after checking it maps nt/nx/ny to integers >= 2
    (the grid schema's rules, for params that did not come through the config)."""
    if grid is None:
        return {}
    if not isinstance(grid, Mapping):
        raise PDEConfigError(f"grid must be a mapping of nt, nx[, ny], got {grid!r:.40}")
    for key, value in grid.items():
        if key not in ("nt", "nx", "ny"):
            raise PDEConfigError(f"grid.{key}: unknown key; the grid takes nt, nx and ny")
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 2:
            raise PDEConfigError(f"grid.{key} must be an integer >= 2, got {value!r:.40}")
    return dict(grid)


def output_grid(case: PDECase, grid: dict[str, int] | None = None) -> dict[str, Any]:
    """The output grid of a case: ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}``.

    Space is periodic without the endpoint; t = linspace(0, T, nt).
    ``grid`` keys: ``nt``, ``nx`` and, for 2D, ``ny`` (defaults: the case's).
    """
    import numpy as np

    spec = dict(case.default_grid)
    spec.update(_checked_grid(grid))
    n_points = int(spec["nt"]) * math.prod(int(spec[f"n{name}"]) for name in case.space_names)
    if n_points > MAX_OUTPUT_GRID_POINTS:
        raise PDEConfigError(
            f"grid: {dict(spec)} has {n_points} points (nt x space), above the budget of "
            f"{MAX_OUTPUT_GRID_POINTS} (pinnpce.pdes.MAX_OUTPUT_GRID_POINTS)")
    out: dict[str, Any] = {"t": np.linspace(0.0, case.T, int(spec["nt"]))}
    for name, length in zip(case.space_names, case.lengths, strict=True):
        out[name] = periodic_grid(length, int(spec[f"n{name}"]))
    return out
