"""Viscous Burgers' equation with uncertain viscosity (paper Section "Case Study I", eq. burgers).

    u_t + u u_x = ν(ξ) u_xx + U(t),   x ∈ [0, 4) periodic,  t ∈ [0, 5],
    ν(ξ) = 0.01 + 0.002 ξ,  ξ ~ U[-1, 1]  (ν ~ U[0.008, 0.012]),

with the initial condition taken from the closed form eq. burgers_analytical at
t = 0. For U = 0 the Cole–Hopf solution (eq. burgers_analytical) is exact:

    u_an = 2νπ e^{−π²ν(t−5)} sin(πx) / (2 + e^{−π²ν(t−5)} cos(πx)).

The control U(t) is spatially uniform; then u = s(t) + ũ(x − X(t), t) with
s' = U, X' = s (Galilean speed c = 1).

Capabilities (:mod:`pinnpce.pdes.base`): ClosedForm (Cole–Hopf), SpectralModel
(c = 1, symbol −νk²), GalileanShift (c = 1), ActuatorShapes, UpwindBurgersForm
(μ = ν: the paper's FD Monte Carlo solver), ParameterLowerBound (ν > 0),
ReferenceResolution.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from pinnpce.pdes.base import FluxForm1D, UncertainParameter, uncertain_parameter

__all__ = ["Burgers", "cole_hopf_solution"]


def cole_hopf_solution(x: Any, t: Any, nu: Any, t_shift: float = 5.0) -> np.ndarray:
    """Eq. burgers_analytical: u_an(x, t; ν), numpy-broadcast over x, t, ν. Float64.

    Returns ``(*broadcast)`` the broadcast shape of x, t, nu.
    """
    x, t, nu = (np.asarray(a, dtype=np.float64) for a in (x, t, nu))
    e = np.exp(-np.pi**2 * nu * (t - t_shift))
    return 2.0 * nu * np.pi * e * np.sin(np.pi * x) / (2.0 + e * np.cos(np.pi * x))


@dataclass(frozen=True)
class Burgers(FluxForm1D):
    """The paper's Burgers benchmark (defaults = paper settings)."""

    nu_range: tuple[float, float] = (0.008, 0.012)
    L: float = 4.0
    T: float = 5.0
    family: str = "legendre"
    jacobi_alpha: float | None = None
    jacobi_beta: float | None = None
    laguerre_shape: float | None = None
    name: str = "burgers"
    components: tuple[str, ...] = ("u",)
    ic_components: tuple[str, ...] = ("u",)
    space_names: tuple[str, ...] = ("x",)
    derivatives_needed: tuple[str, ...] = ("u", "u_t", "u_x", "u_xx")
    default_grid: Mapping[str, int] = field(default_factory=lambda: {"nx": 256, "nt": 251})

    #: c of the flux c u u_x (eq. burgers): the SpectralModel's 𝓜 g(u) = −(c/2) ∂_x u² and the
    #: GalileanShift speed
    flux_coefficient: ClassVar[float] = 1.0
    galilean_speed: ClassVar[float] = 1.0
    #: ParameterLowerBound: the viscosity must be positive
    parameter_lower_bound: ClassVar[float] = 0.0
    #: ReferenceResolution: max error vs Cole–Hopf over t ∈ [0, 5] ~3e-11 (tests/solvers)
    reference_resolution: ClassVar[Mapping[str, float]] = MappingProxyType(
        {"nx": 512, "dt": 5e-3})

    @property
    def lengths(self) -> tuple[float, ...]:
        return (self.L,)

    @property
    def parameter(self) -> UncertainParameter:
        return uncertain_parameter(self)

    def exact_solution(self, x: Any, t: Any, nu: Any) -> np.ndarray:
        """Cole–Hopf closed form for U = 0 (eq. burgers_analytical).

        ``x``, ``t``, ``nu`` broadcast together; returns u of the broadcast shape
        ``(*broadcast)`` (e.g. nu ``(B, 1, 1)``, t ``(nt, 1)``, x ``(nx,)`` -> ``(B, nt, nx)``).
        """
        return cole_hopf_solution(x, t, nu, t_shift=5.0)

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Symbol of ν ∂²_x: −ν k², complex (B, n_modes) for k (n_modes,), nu (B, 1).

        ``k_odd``: ``(n_modes,)`` (unused: ∂²_x is even).
        """
        return -nu * k**2 + 0j

    def viscosity(self, nu: Any) -> Any:
        """UpwindBurgersForm: the diffusion coefficient is ν itself."""
        return nu

    def initial_condition(self, *coords: np.ndarray, nu: Any = None) -> dict[str, np.ndarray]:
        """u(x, 0; ν) = u_an(x, 0; ν); depends on ν (pass ``nu``).

        ``coords == (x,)``; returns ``{"u": (*broadcast)}`` of x and nu, e.g. ``(nx,)``.
        """
        if nu is None:
            raise ValueError("Burgers initial condition depends on nu: pass nu=")
        (x,) = coords
        return {"u": cole_hopf_solution(x, 0.0, nu)}

    def residual(self, d: Mapping[str, Any], nu: Any, forcing: Any = 0.0) -> tuple[Any, ...]:
        """u_t + u u_x − ν u_xx − U (eq. burgers)."""
        return (d["u_t"] + d["u"] * d["u_x"] - nu * d["u_xx"] - forcing,)

    def reference_trajectory(self, t: np.ndarray, *coords: np.ndarray) -> np.ndarray:
        """u_ref = 0.4 sin(3πx/8)(0.9 + 0.3 cos(3πt/50)) + 0.1 sin(3πt/10) (Burgers section).

        ``t`` and x (``coords == (x,)``) broadcast, e.g. t ``(K, 1)``, x ``(1, nx)``;
        returns ``(*broadcast)``, e.g. ``(K, nx)``.
        """
        (x,) = coords
        t = np.asarray(t, dtype=np.float64)
        x = np.asarray(x, dtype=np.float64)
        return 0.4 * np.sin(3 * np.pi * x / 8) * (0.9 + 0.3 * np.cos(3 * np.pi * t / 50)) + (
            0.1 * np.sin(3 * np.pi * t / 10)
        )


#: The case this module registers (pinnpce.pdes discovers it).
CASE = Burgers
