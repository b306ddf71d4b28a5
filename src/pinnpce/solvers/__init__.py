"""High-fidelity solvers and the Monte Carlo engine, float64, batched over parameter samples.

Public API (docs/INTERFACES.md):

* :func:`reference_solution` — uncontrolled reference fields on an output grid
  (:class:`ReferenceSettings`, from the ``<case>.reference`` section);
* :class:`SpectralSolver1D` — Fourier pseudo-spectral ETDRK4/IF-RK4 for Burgers and KdV;
* :class:`UpwindImplicitBurgers` — the paper's upwind + implicit-Euler Burgers solver;
* :class:`SpectralNS2D` — 2D pseudo-spectral Navier–Stokes (vorticity form);
* :func:`amplitude_step`, :func:`amplitude_trajectory` — exact steps of eq. NS_amplitude;
* :func:`monte_carlo_moments` — seeded, chunked, Welford-streamed Monte Carlo moments;
* :func:`fourier_shift`, :func:`fourier_resample` — exact trigonometric interpolation.

Every solver takes a leading sample axis B; no Python loop runs over samples.
"""

from __future__ import annotations

from pinnpce.solvers.closed_forms import (
    amplitude_coefficients,
    amplitude_step,
    amplitude_trajectory,
    cole_hopf_solution,
    taylor_green_amplitude,
    taylor_green_fields,
)
from pinnpce.solvers.exponential import etdrk4_coefficients
from pinnpce.solvers.fd_burgers import UpwindImplicitBurgers
from pinnpce.solvers.fourier import fourier_resample, fourier_shift
from pinnpce.solvers.montecarlo import MCMoments, StreamingMoments, monte_carlo_moments
from pinnpce.solvers.ns2d import SpectralNS2D
from pinnpce.solvers.reference import ReferenceSettings, reference_solution, resolve_settings
from pinnpce.solvers.spectral1d import SolverInputError, SpectralSolver1D

__all__ = [
    "MCMoments",
    "ReferenceSettings",
    "SolverInputError",
    "SpectralNS2D",
    "SpectralSolver1D",
    "StreamingMoments",
    "UpwindImplicitBurgers",
    "amplitude_coefficients",
    "amplitude_step",
    "amplitude_trajectory",
    "cole_hopf_solution",
    "etdrk4_coefficients",
    "fourier_resample",
    "fourier_shift",
    "monte_carlo_moments",
    "reference_solution",
    "resolve_settings",
    "taylor_green_amplitude",
    "taylor_green_fields",
]
