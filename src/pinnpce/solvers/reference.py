"""High-fidelity reference fields of a case on an output grid, batched over the parameter.

:func:`reference_solution` is what the rest of the package calls (PINN
validation, PCE-vs-Monte-Carlo, decay check, reference stage). It returns the
*uncontrolled* solution w(x, t; ν) for a batch of physical parameters ν on the
output grid of :func:`pinnpce.pdes.output_grid`, computed by

* ``method="closed_form"``: the case's :class:`~pinnpce.pdes.base.ClosedForm`
  (Cole–Hopf for Burgers, eq. burgers_analytical; Taylor–Green, eqs. ns_u, ns_v,
  NS_exact_p), exact;
* ``method="spectral"``: the Fourier pseudo-spectral ETDRK4 solvers
  (:class:`~pinnpce.solvers.spectral1d.SpectralSolver1D` for a 1D
  :class:`~pinnpce.pdes.base.SpectralModel`, :class:`~pinnpce.solvers.ns2d.SpectralNS2D`
  for a :class:`~pinnpce.pdes.base.ForcedNavierStokes2D`) on a solver grid of ``nx``
  points, then exact trigonometric interpolation onto the output grid (plain
  subsampling when the solver grid is a refinement of it);
* ``method="fd"``: the paper's upwind/implicit-Euler scheme for a case of the
  :class:`~pinnpce.pdes.base.UpwindBurgersForm` (first order; the paper's Monte
  Carlo baseline, not a reference of record);
* ``method="auto"`` (the schema's default): the closed form where the case has one,
  the spectral solver otherwise (KdV).

Solver settings: the ``<case>.reference`` section, defaults in its schema; null
``nx``/``dt`` take the case's :class:`~pinnpce.pdes.base.ReferenceResolution`, chosen
so that the error is far below any PINN error (tests/solvers measure them: Burgers
nx = 512, dt = 0.005, max error vs Cole–Hopf over t ∈ [0, 5] ~3e-11; KdV nx = 256,
dt = 0.005, time error ~3e-10 on a soliton; NS nx = 32, dt = 0.01, Taylor–Green to ~1e-14).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from pinnpce.config.settings import SectionSettings
from pinnpce.pdes.base import (
    ClosedForm,
    ParameterLowerBound,
    PDECase,
    ReferenceResolution,
    UpwindBurgersForm,
    exact_fields,
    require,
)
from pinnpce.solvers.fd_burgers import UpwindImplicitBurgers
from pinnpce.solvers.fourier import fourier_resample
from pinnpce.solvers.ns2d import SpectralNS2D
from pinnpce.solvers.spectral1d import SCHEMES, SolverInputError, SpectralSolver1D

__all__ = ["reference_solution", "resolve_settings", "ReferenceSettings", "METHODS"]

METHODS = ("auto", "closed_form", "spectral", "fd")


@dataclass(frozen=True)
class ReferenceSettings(SectionSettings):
    """The ``<case>.reference`` section (keys and defaults: reference.schema.yaml).

    Attributes:
        method: ``auto``, ``closed_form``, ``spectral`` or ``fd`` (module docstring).
        nx: solver grid points per space direction; None = the case's
            :class:`~pinnpce.pdes.base.ReferenceResolution`.
        dt: solver time step; None = the case's resolution.
        scheme: ``etdrk4`` or ``ifrk4`` (spectral solvers).
        picard_iterations: Picard iterations per implicit-Euler step (``fd``).
        chunk: parameter samples solved together.
    """

    SECTION: ClassVar[str] = "reference"

    method: str
    nx: int | None
    dt: float | None
    scheme: str
    picard_iterations: int
    chunk: int


def resolve_settings(case: PDECase, settings: ReferenceSettings | Mapping[str, Any]
                     ) -> ReferenceSettings:
    """The settings with ``method: auto`` and null ``nx``/``dt`` resolved for ``case``.

    ``auto`` is ``closed_form`` where the case has a :class:`~pinnpce.pdes.base.ClosedForm`,
    else ``spectral``; null ``nx``/``dt`` come from its
    :class:`~pinnpce.pdes.base.ReferenceResolution`.

    Raises:
        SolverInputError: unknown method/scheme, non-positive nx/dt or chunk (the message
            names the key); CapabilityError: a method the case does not support, or null
            nx/dt for a case without a reference resolution.
    """
    s = ReferenceSettings.from_section(settings, f"{case.name}.reference")
    if s.method not in METHODS:
        raise SolverInputError(
            f"{case.name}.reference.method must be one of {METHODS}, got {s.method!r}"
        )
    method = s.method
    if method == "auto":
        method = "closed_form" if isinstance(case, ClosedForm) else "spectral"
    if method == "closed_form":
        require(case, ClosedForm, f"{case.name}.reference.method: closed_form")
    if method == "fd":
        require(case, UpwindBurgersForm, f"{case.name}.reference.method: fd")
    nx, dt = s.nx, s.dt
    if nx is None or dt is None:
        resolution = require(case, ReferenceResolution,
                             f"{case.name}.reference.nx/dt left null")
        nx = resolution.reference_resolution["nx"] if nx is None else nx
        dt = resolution.reference_resolution["dt"] if dt is None else dt
    if s.scheme not in SCHEMES:
        raise SolverInputError(
            f"{case.name}.reference.scheme must be one of {SCHEMES}, got {s.scheme!r}"
        )
    if int(nx) != nx or nx < 8:
        raise SolverInputError(f"{case.name}.reference.nx must be an integer >= 8, got {nx}")
    if not (np.isfinite(dt) and dt > 0):
        raise SolverInputError(f"{case.name}.reference.dt must be > 0, got {dt}")
    if int(s.chunk) != s.chunk or s.chunk < 1:
        raise SolverInputError(
            f"{case.name}.reference.chunk must be an integer >= 1, got {s.chunk}"
        )
    return replace(s, method=method, nx=int(nx), dt=float(dt), chunk=int(s.chunk))


def _solver_points(n_out: int, n_min: int) -> int:
    """Even solver grid ≥ n_min; a multiple of n_out (exact subsampling) unless that costs > 2×."""
    multiple = n_out * max(1, int(np.ceil(n_min / n_out)))
    n = multiple if multiple <= 2 * max(n_min, n_out) else n_min
    return n + (n % 2)


def _spectral_1d(case: PDECase, nu: np.ndarray, grid: Mapping[str, np.ndarray],
                 s: ReferenceSettings) -> np.ndarray:
    (name,) = case.space_names
    nx = _solver_points(len(grid[name]), s.nx)
    if s.method == "fd":
        solver: Any = UpwindImplicitBurgers(case, nx, s.dt, s.picard_iterations)
    else:
        solver = SpectralSolver1D(case, nx, s.dt, scheme=s.scheme)
    out = np.empty((nu.size, 1, len(grid["t"]), len(grid[name])))
    for start in range(0, nu.size, s.chunk):
        part = nu[start:start + s.chunk]
        u0 = case.initial_condition(solver.x[None, :], nu=part[:, None])["u"]
        u0 = np.broadcast_to(u0, (part.size, nx))
        traj = solver.solve(u0, part, grid["t"])
        out[start:start + part.size, 0] = fourier_resample(traj, case.lengths[0], len(grid[name]))
    return out


def _spectral_2d(case: PDECase, nu: np.ndarray, grid: Mapping[str, np.ndarray],
                 s: ReferenceSettings) -> np.ndarray:
    nx_out, ny_out = len(grid["x"]), len(grid["y"])
    n = _solver_points(max(nx_out, ny_out), s.nx)
    solver = SpectralNS2D(case, n, s.dt, scheme=s.scheme)
    out = np.empty((nu.size, len(case.components), len(grid["t"]), nx_out, ny_out))
    for start in range(0, nu.size, s.chunk):
        part = nu[start:start + s.chunk]
        traj = solver.solve(part, grid["t"])
        traj = fourier_resample(traj, case.lengths[0], nx_out, axis=-2)
        out[start:start + part.size] = fourier_resample(traj, case.lengths[1], ny_out, axis=-1)
    return out


def _checked_parameter(case: PDECase, nu: Any) -> np.ndarray:
    """``nu`` as a finite float64 (B,) array inside the case's parameter domain."""
    nu = np.atleast_1d(np.asarray(nu, dtype=np.float64))
    if nu.ndim != 1 or not np.all(np.isfinite(nu)):
        raise SolverInputError(f"nu must be a finite scalar or (B,) array, got shape {nu.shape}")
    if isinstance(case, ParameterLowerBound) and np.any(nu <= case.parameter_lower_bound):
        raise SolverInputError(
            f"{case.name}: the parameter {case.parameter.name} must be > "
            f"{case.parameter_lower_bound:g}, got min = {nu.min():g} (the hermite and laguerre "
            "families can map xi to an unbounded parameter; use legendre, jacobi, lognormal or "
            f"a narrower pde.{case.parameter.name}_range)"
        )
    return nu


def _checked_grid(case: PDECase, grid: Mapping[str, Any]) -> np.ndarray:
    """The (nt,) times of ``grid`` after checking its space axes are the periodic output grid."""
    missing = [k for k in ("t", *case.space_names) if k not in grid]
    if missing:
        raise SolverInputError(f"grid lacks {missing}; build it with pinnpce.pdes.output_grid")
    t = np.asarray(grid["t"], dtype=np.float64)
    if t.ndim != 1 or t.size < 1:
        raise SolverInputError(f"grid['t'] must be a non-empty (nt,) array, got shape {t.shape}")
    for name, length in zip(case.space_names, case.lengths, strict=True):
        x = np.asarray(grid[name], dtype=np.float64)
        expected = np.arange(x.size) * (length / x.size)
        if x.ndim != 1 or not np.allclose(x, expected, rtol=0, atol=1e-12 * length):
            raise SolverInputError(
                f"grid[{name!r}] must be the periodic grid of {x.size} points on [0, {length}) "
                "without endpoint (pinnpce.pdes.output_grid)"
            )
    return t


def reference_solution(case: PDECase, nu: Any, grid: Mapping[str, Any],
                       settings: ReferenceSettings | Mapping[str, Any],
                       extra: Mapping[str, Any] | None = None) -> np.ndarray:
    """Uncontrolled high-fidelity solution on the output grid.

    Args:
        case: a registered case (``burgers``, ``kdv``, ``ns``).
        nu: (B,) physical parameters (or a scalar).
        grid: ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}`` as from
            :func:`pinnpce.pdes.output_grid` (space periodic without endpoint).
        settings: the ``<case>.reference`` section (module docstring) with every key, as
            :func:`pinnpce.config.fill_section` gives it, or :class:`ReferenceSettings`.
        extra: further uncertain parameters of a MultiParameterCase, name -> (B,) paired with
            ``nu`` (M > 1; the closed form only: the solvers take one parameter per sample).

    Returns:
        (B, n_comp, nt, *space) float64, components in ``case.components`` order.
    """
    s = resolve_settings(case, settings)
    nu = _checked_parameter(case, nu)
    t = _checked_grid(case, grid)
    if extra:
        if s.method != "closed_form":
            raise SolverInputError(
                f"{case.name}: the further uncertain parameters {sorted(extra)} need the closed "
                f"form (reference.method: closed_form); the {s.method} solver takes one "
                "parameter per sample")
        return exact_fields(case, grid, nu, **{k: np.asarray(v, dtype=np.float64).reshape(-1)
                                                for k, v in extra.items()})
    if s.method == "closed_form":
        return exact_fields(case, grid, nu)
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise SolverInputError(
            "grid['t'] must start at 0 and increase (the initial condition is at t = 0)"
        )
    if len(case.space_names) == 1:
        return _spectral_1d(case, nu, grid, s)
    return _spectral_2d(case, nu, grid, s)
