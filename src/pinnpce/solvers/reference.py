"""High-fidelity reference fields of a case on an output grid, batched over the parameter.

:func:`reference_solution` is what the rest of the package calls (PINN
validation, PCE-vs-Monte-Carlo, decay check, reference stage). It returns the
*uncontrolled* solution w(x, t; ν) for a batch of physical parameters ν on the
output grid of :func:`pinnpce.pdes.output_grid`, computed by

* ``method="closed_form"``: Cole–Hopf (Burgers, eq. burgers_analytical) or
  Taylor–Green (eqs. ns_u, ns_v, NS_exact_p), exact;
* ``method="spectral"``: the Fourier pseudo-spectral ETDRK4 solvers
  (:class:`~pinnpce.solvers.spectral1d.SpectralSolver1D` for Burgers/KdV,
  :class:`~pinnpce.solvers.ns2d.SpectralNS2D` for Navier–Stokes) on a solver
  grid of ``nx`` points, then exact trigonometric interpolation onto the output
  grid (plain subsampling when the solver grid is a refinement of it);
* ``method="fd"``: the paper's upwind/implicit-Euler Burgers scheme (first
  order; the paper's Monte Carlo baseline, not a reference of record);
* ``method="auto"`` (default): the closed form where the case has one,
  the spectral solver otherwise (KdV).

Solver settings (the ``<case>.reference`` config section) default per case to
values whose error is far below any PINN error (tests/solvers measure them):
Burgers nx = 512, dt = 0.005 (max error vs Cole–Hopf over t ∈ [0, 5] ~3e-11); KdV nx = 256,
dt = 0.005 (time error ~3e-10 on a soliton); NS nx = 32, dt = 0.01 (Taylor–Green to ~1e-14).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pinnpce.pdes.base import PDECase
from pinnpce.solvers.fd_burgers import UpwindImplicitBurgers
from pinnpce.solvers.fourier import fourier_resample
from pinnpce.solvers.ns2d import SpectralNS2D
from pinnpce.solvers.spectral1d import SCHEMES, SolverInputError, SpectralSolver1D

__all__ = ["reference_solution", "resolve_settings", "METHODS", "DEFAULT_SETTINGS"]

METHODS = ("auto", "closed_form", "spectral", "fd")

#: Keys of the ``reference`` section; ``None`` means "the case default" below.
DEFAULT_SETTINGS: dict[str, Any] = {
    "method": "auto", "nx": None, "dt": None, "scheme": "etdrk4", "picard_iterations": 1,
    "chunk": 64,
}

_CASE_DEFAULTS: dict[str, dict[str, Any]] = {
    "burgers": {"nx": 512, "dt": 5e-3},
    "kdv": {"nx": 256, "dt": 5e-3},
    "ns": {"nx": 32, "dt": 1e-2},
}
_FALLBACK = {"nx": 256, "dt": 1e-3}


def resolve_settings(case: PDECase, settings: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The complete solver settings: ``settings`` over the case defaults, method resolved.

    Raises:
        SolverInputError: unknown key, unknown method/scheme, a method the case
            does not support, or a non-positive nx/dt (the message names the key).
    """
    given = dict(settings or {})
    unknown = sorted(set(given) - set(DEFAULT_SETTINGS))
    if unknown:
        raise SolverInputError(
            f"{case.name}.reference: unknown key(s) {unknown}; accepted: {sorted(DEFAULT_SETTINGS)}"
        )
    out = {**DEFAULT_SETTINGS, **{k: v for k, v in given.items() if v is not None}}
    for key, value in _CASE_DEFAULTS.get(case.name, _FALLBACK).items():
        if given.get(key) is None:
            out[key] = value
    method = out["method"]
    if method not in METHODS:
        raise SolverInputError(
            f"{case.name}.reference.method must be one of {METHODS}, got {method!r}"
        )
    has_closed_form = hasattr(case, "exact_solution")
    if method == "auto":
        method = "closed_form" if has_closed_form else "spectral"
    if method == "closed_form" and not has_closed_form:
        raise SolverInputError(
            f"{case.name}.reference.method: case {case.name!r} has no closed form; "
            "use 'spectral'"
        )
    if method == "fd" and case.name != "burgers":
        raise SolverInputError(
            f"{case.name}.reference.method: 'fd' (upwind implicit Euler) exists for burgers only"
        )
    out["method"] = method
    if out["scheme"] not in SCHEMES:
        raise SolverInputError(
            f"{case.name}.reference.scheme must be one of {SCHEMES}, got {out['scheme']!r}"
        )
    if int(out["nx"]) != out["nx"] or out["nx"] < 8:
        raise SolverInputError(f"{case.name}.reference.nx must be an integer >= 8, got {out['nx']}")
    if not (np.isfinite(out["dt"]) and out["dt"] > 0):
        raise SolverInputError(f"{case.name}.reference.dt must be > 0, got {out['dt']}")
    if int(out["chunk"]) != out["chunk"] or out["chunk"] < 1:
        raise SolverInputError(
            f"{case.name}.reference.chunk must be an integer >= 1, got {out['chunk']}"
        )
    out["nx"], out["chunk"] = int(out["nx"]), int(out["chunk"])
    out["dt"] = float(out["dt"])
    return out


def _closed_form(case: PDECase, nu: np.ndarray, grid: Mapping[str, np.ndarray]) -> np.ndarray:
    space = [np.asarray(grid[s], dtype=np.float64) for s in case.space_names]
    mesh = np.meshgrid(nu, np.asarray(grid["t"], dtype=np.float64), *space, indexing="ij")
    fields = case.exact_solution(*mesh[2:], mesh[1], mesh[0])  # type: ignore[attr-defined]
    fields = fields if isinstance(fields, tuple) else (fields,)
    return np.stack(fields, axis=1)


def _solver_points(n_out: int, n_min: int) -> int:
    """Even solver grid ≥ n_min; a multiple of n_out (exact subsampling) unless that costs > 2×."""
    multiple = n_out * max(1, int(np.ceil(n_min / n_out)))
    n = multiple if multiple <= 2 * max(n_min, n_out) else n_min
    return n + (n % 2)


def _spectral_1d(case: PDECase, nu: np.ndarray, grid: Mapping[str, np.ndarray],
                 s: Mapping[str, Any]) -> np.ndarray:
    (name,) = case.space_names
    nx = _solver_points(len(grid[name]), s["nx"])
    if s["method"] == "fd":
        solver: Any = UpwindImplicitBurgers(case, nx, s["dt"], s["picard_iterations"])
    else:
        solver = SpectralSolver1D(case, nx, s["dt"], scheme=s["scheme"])
    out = np.empty((nu.size, 1, len(grid["t"]), len(grid[name])))
    for start in range(0, nu.size, s["chunk"]):
        part = nu[start:start + s["chunk"]]
        u0 = case.initial_condition(solver.x[None, :], nu=part[:, None])["u"]
        u0 = np.broadcast_to(u0, (part.size, nx))
        traj = solver.solve(u0, part, grid["t"])
        out[start:start + part.size, 0] = fourier_resample(traj, case.lengths[0], len(grid[name]))
    return out


def _spectral_2d(case: PDECase, nu: np.ndarray, grid: Mapping[str, np.ndarray],
                 s: Mapping[str, Any]) -> np.ndarray:
    nx_out, ny_out = len(grid["x"]), len(grid["y"])
    n = _solver_points(max(nx_out, ny_out), s["nx"])
    solver = SpectralNS2D(case, n, s["dt"], scheme=s["scheme"])
    out = np.empty((nu.size, len(case.components), len(grid["t"]), nx_out, ny_out))
    for start in range(0, nu.size, s["chunk"]):
        part = nu[start:start + s["chunk"]]
        traj = solver.solve(part, grid["t"])
        traj = fourier_resample(traj, case.lengths[0], nx_out, axis=-2)
        out[start:start + part.size] = fourier_resample(traj, case.lengths[1], ny_out, axis=-1)
    return out


def reference_solution(case: PDECase, nu: Any, grid: Mapping[str, Any],
                       settings: Mapping[str, Any] | None = None) -> np.ndarray:
    """Uncontrolled high-fidelity solution on the output grid.

    Args:
        case: a registered case (``burgers``, ``kdv``, ``ns``).
        nu: (B,) physical parameters (or a scalar).
        grid: ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}`` as from
            :func:`pinnpce.pdes.output_grid` (space periodic without endpoint).
        settings: the ``<case>.reference`` section (module docstring); None = defaults.

    Returns:
        (B, n_comp, nt, *space) float64, components in ``case.components`` order.
    """
    s = resolve_settings(case, settings)
    nu = np.atleast_1d(np.asarray(nu, dtype=np.float64))
    if nu.ndim != 1 or not np.all(np.isfinite(nu)):
        raise SolverInputError(f"nu must be a finite scalar or (B,) array, got shape {nu.shape}")
    if case.name in ("burgers", "ns") and np.any(nu <= 0):
        raise SolverInputError(
            f"{case.name}: viscosity must be > 0, got min(nu) = {nu.min():g} (the hermite and "
            "laguerre families can map xi to nu <= 0; use legendre, jacobi, lognormal or a "
            "narrower pde.nu_range)"
        )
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
    if s["method"] == "closed_form":
        return _closed_form(case, nu, grid)
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise SolverInputError(
            "grid['t'] must start at 0 and increase (the initial condition is at t = 0)"
        )
    if len(case.space_names) == 1:
        return _spectral_1d(case, nu, grid, s)
    if case.name == "ns" or hasattr(case, "forcing_shape"):
        return _spectral_2d(case, nu, grid, s)
    raise SolverInputError(f"no numerical reference solver for case {case.name!r}")
