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

from pinnpce.pdes.base import (
    FluxForm1D,
    PDEConfigError,
    UncertainParameter,
    uncertain_parameter,
)

__all__ = ["Burgers", "cole_hopf_solution"]


def cole_hopf_solution(x: Any, t: Any, nu: Any, t_shift: float = 5.0,
                       amplitude: Any = 2.0) -> np.ndarray:
    """Eq. burgers_analytical: u_an(x, t; ν), numpy-broadcast over x, t, ν. Float64.

    ``amplitude`` is the constant a of the Cole–Hopf potential θ = a + e^{−π²ν(t−5)} cos(πx)
    (u = −2ν θ_x/θ), 2 in the paper; any a > max e^{5π²ν} keeps θ > 0 for t ∈ [0, 5], so
    u_an = 2νπ e sin(πx)/(a + e cos(πx)) stays exact (a may be an array broadcast with x, t, ν).

    Returns ``(*broadcast)`` the broadcast shape of x, t, nu (and amplitude).
    """
    x, t, nu, a = (np.asarray(v, dtype=np.float64) for v in (x, t, nu, amplitude))
    e = np.exp(-np.pi**2 * nu * (t - t_shift))
    return 2.0 * nu * np.pi * e * np.sin(np.pi * x) / (a + e * np.cos(np.pi * x))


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
    #: a, the constant of the Cole–Hopf potential (2 in the paper's u_an); ``a_range`` makes
    #: it a second uncertain parameter (MultiParameterCase; a > e^{5π²ν} keeps u_an exact)
    a: float = 2.0
    a_range: tuple[float, float] | None = None
    a_family: str = "legendre"
    a_jacobi_alpha: float | None = None
    a_jacobi_beta: float | None = None
    a_laguerre_shape: float | None = None
    name: str = "burgers"
    components: tuple[str, ...] = ("u",)
    ic_components: tuple[str, ...] = ("u",)
    space_names: tuple[str, ...] = ("x",)
    derivatives_needed: tuple[str, ...] = ("u", "u_t", "u_x", "u_xx")
    default_grid: Mapping[str, int] = field(default_factory=lambda: {"nx": 256, "nt": 251})

    #: c of the flux c u u_x (eq. burgers): the SpectralModel's 𝓜 g(u) = −(c/2) ∂_x u² and the
    #: GalileanShift speed
    flux_coefficient: ClassVar[float] = 1.0
    #: MultiParameterCase: the fields that may be uncertain, in xi order
    uncertain_fields: ClassVar[tuple[str, ...]] = ("nu", "a")
    galilean_speed: ClassVar[float] = 1.0
    #: ParameterLowerBound: the viscosity must be positive
    parameter_lower_bound: ClassVar[float] = 0.0
    #: ReferenceResolution: max error vs Cole–Hopf over t ∈ [0, 5] ~3e-11 (tests/solvers)
    reference_resolution: ClassVar[Mapping[str, float]] = MappingProxyType(
        {"nx": 512, "dt": 5e-3})

    def __post_init__(self) -> None:
        """Refuse an amplitude a whose Cole–Hopf potential a + e^{5π²ν} cos(πx) can reach 0."""
        nu_high = uncertain_parameter(self).support[1]
        a_low = (UncertainParameter("a", *self.a_range, family=self.a_family, key_prefix="a_",
                                    jacobi_alpha=self.a_jacobi_alpha,
                                    jacobi_beta=self.a_jacobi_beta,
                                    laguerre_shape=self.a_laguerre_shape).support[0]
                 if self.a_range is not None else float(self.a))
        if np.isfinite(nu_high) and np.isfinite(a_low):
            bound = float(np.exp(5.0 * np.pi**2 * nu_high))
            if a_low <= bound:
                key = "pde.a_range" if self.a_range is not None else "pde.a"
                raise PDEConfigError(
                    f"{key}: the Cole-Hopf amplitude a must exceed exp(5 pi^2 nu) = {bound:.4g} "
                    f"at the largest nu ({nu_high:g}), got a >= {a_low:g}; raise {key} or "
                    "lower pde.nu_range")

    @property
    def lengths(self) -> tuple[float, ...]:
        return (self.L,)

    @property
    def parameter(self) -> UncertainParameter:
        return uncertain_parameter(self)

    def exact_solution(self, x: Any, t: Any, nu: Any, a: Any = None) -> np.ndarray:
        """Cole–Hopf closed form for U = 0 (eq. burgers_analytical).

        ``x``, ``t``, ``nu`` (and ``a``, None: the field ``a``) broadcast together; returns u
        of the broadcast shape ``(*broadcast)`` (e.g. nu ``(B, 1, 1)``, t ``(nt, 1)``, x
        ``(nx,)`` -> ``(B, nt, nx)``).
        """
        return cole_hopf_solution(x, t, nu, t_shift=5.0, amplitude=self.a if a is None else a)

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Symbol of ν ∂²_x: −ν k², complex (B, n_modes) for k (n_modes,), nu (B, 1).

        ``k_odd``: ``(n_modes,)`` (unused: ∂²_x is even).
        """
        return -nu * k**2 + 0j

    def viscosity(self, nu: Any) -> Any:
        """UpwindBurgersForm: the diffusion coefficient is ν itself."""
        return nu

    def initial_condition(self, *coords: np.ndarray, nu: Any = None,
                          a: Any = None) -> dict[str, np.ndarray]:
        """u(x, 0; ν, a) = u_an(x, 0; ν, a); depends on ν (pass ``nu``) and on ``a`` (None:
        the field ``a``, the paper's 2).

        ``coords == (x,)``; returns ``{"u": (*broadcast)}`` of x, nu (and a), e.g. ``(nx,)``.
        """
        if nu is None:
            raise ValueError("Burgers initial condition depends on nu: pass nu=")
        (x,) = coords
        return {"u": cole_hopf_solution(x, 0.0, nu, amplitude=self.a if a is None else a)}

    def residual(self, d: Mapping[str, Any], nu: Any, forcing: Any = 0.0,
                 a: Any = None) -> tuple[Any, ...]:
        """u_t + u u_x − ν u_xx − U (eq. burgers); ``a`` enters only through the initial
        condition (accepted, unused)."""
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
