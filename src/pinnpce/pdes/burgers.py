"""Viscous Burgers' equation with uncertain viscosity (paper Section "Case Study I", eq. burgers).

    u_t + u u_x = ν(ξ) u_xx + U(t),   x ∈ [0, 4) periodic,  t ∈ [0, 5],
    ν(ξ) = 0.01 + 0.002 ξ,  ξ ~ U[-1, 1]  (ν ~ U[0.008, 0.012]),

with the initial condition taken from the closed form eq. burgers_analytical at
t = 0. For U = 0 the Cole–Hopf solution (eq. burgers_analytical) is exact:

    u_an = 2νπ e^{−π²ν(t−5)} sin(πx) / (2 + e^{−π²ν(t−5)} cos(πx)).

The control U(t) is spatially uniform; then u = s(t) + ũ(x − X(t), t) with
s' = U, X' = s (Galilean speed c = 1).

Beyond the paper (MultiParameterCase): the potential's constant a (2 in u_an) and the
amplitudes b_k (k = 2..5, 0 in the paper) of further heat modes b_k e^{−k²π²νt} cos(kπx) of
the potential θ = a + e^{−π²ν(t−5)} cos(πx) + Σ_k b_k e^{−k²π²νt} cos(kπx) may be uncertain
(``pde.a_range``, ``pde.b2_range``, ...): θ solves θ_t = ν θ_xx, so u = −2ν θ_x/θ is an exact
Burgers solution while θ > 0, i.e. a > e^{5π²ν} + Σ_k |b_k| (:func:`cole_hopf_modes_solution`).
ξ ∈ R^M with M up to 6 (ν, a, b_2..b_5), the case of the M-scaling study.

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

__all__ = ["Burgers", "MODE_FIELDS", "cole_hopf_modes_solution", "cole_hopf_solution"]

#: The further heat-mode amplitudes of the potential: field name -> wavenumber factor k.
MODE_FIELDS: dict[str, int] = {"b2": 2, "b3": 3, "b4": 4, "b5": 5}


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


def cole_hopf_modes_solution(x: Any, t: Any, nu: Any, amplitude: Any,
                             modes: dict[int, Any], t_shift: float = 5.0) -> np.ndarray:
    """u = −2ν θ_x/θ for θ = a + e^{−π²ν(t−t_s)} cos(πx) + Σ_k b_k e^{−k²π²νt} cos(kπx).

    Each term solves θ_t = ν θ_xx, so u is exact while θ > 0 (a > e^{5π²ν} + Σ|b_k|).
    ``modes``: k -> b_k; x, t, nu, amplitude a and every b_k broadcast. Float64.

    Returns ``(*broadcast)`` the broadcast shape of the arguments.
    """
    x, t, nu, a = (np.asarray(v, dtype=np.float64) for v in (x, t, nu, amplitude))
    e = np.exp(-np.pi**2 * nu * (t - t_shift))
    theta = a + e * np.cos(np.pi * x)
    theta_x = -np.pi * e * np.sin(np.pi * x)
    for k, b in modes.items():
        weight = np.asarray(b, dtype=np.float64) * np.exp(-(k * np.pi) ** 2 * nu * t)
        theta = theta + weight * np.cos(k * np.pi * x)
        theta_x = theta_x - k * np.pi * weight * np.sin(k * np.pi * x)
    return -2.0 * nu * theta_x / theta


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
    #: b_k, the amplitudes of the further heat modes of the potential (0: absent); each
    #: ``b<k>_range`` is one more uncertain parameter (module docstring)
    b2: float = 0.0
    b2_range: tuple[float, float] | None = None
    b2_family: str = "legendre"
    b2_jacobi_alpha: float | None = None
    b2_jacobi_beta: float | None = None
    b2_laguerre_shape: float | None = None
    b3: float = 0.0
    b3_range: tuple[float, float] | None = None
    b3_family: str = "legendre"
    b3_jacobi_alpha: float | None = None
    b3_jacobi_beta: float | None = None
    b3_laguerre_shape: float | None = None
    b4: float = 0.0
    b4_range: tuple[float, float] | None = None
    b4_family: str = "legendre"
    b4_jacobi_alpha: float | None = None
    b4_jacobi_beta: float | None = None
    b4_laguerre_shape: float | None = None
    b5: float = 0.0
    b5_range: tuple[float, float] | None = None
    b5_family: str = "legendre"
    b5_jacobi_alpha: float | None = None
    b5_jacobi_beta: float | None = None
    b5_laguerre_shape: float | None = None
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
    uncertain_fields: ClassVar[tuple[str, ...]] = ("nu", "a", *MODE_FIELDS)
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
        modes = self._mode_bound()
        if np.isfinite(nu_high) and np.isfinite(a_low) and np.isfinite(modes):
            bound = float(np.exp(5.0 * np.pi**2 * nu_high)) + modes
            if a_low <= bound:
                key = "pde.a_range" if self.a_range is not None else "pde.a"
                extra = f" + sum_k max|b_k| ({modes:g})" if modes else ""
                raise PDEConfigError(
                    f"{key}: the Cole-Hopf amplitude a must exceed exp(5 pi^2 nu){extra} = "
                    f"{bound:.4g} at the largest nu ({nu_high:g}), got a >= {a_low:g}; raise "
                    f"{key} or lower pde.nu_range")

    def _mode_bound(self) -> float:
        """Σ_k max |b_k| over the further modes' supports (their fixed values without a range)."""
        total = 0.0
        for name in MODE_FIELDS:
            value_range = getattr(self, f"{name}_range")
            if value_range is None:
                total += abs(float(getattr(self, name)))
                continue
            support = UncertainParameter(
                name, *value_range, family=getattr(self, f"{name}_family"),
                key_prefix=f"{name}_", jacobi_alpha=getattr(self, f"{name}_jacobi_alpha"),
                jacobi_beta=getattr(self, f"{name}_jacobi_beta"),
                laguerre_shape=getattr(self, f"{name}_laguerre_shape")).support
            total += max(abs(float(support[0])), abs(float(support[1])))
        return total

    def _modes(self, given: Mapping[str, Any]) -> dict[int, Any]:
        """k -> b_k of the modes present: a passed array, else a non-zero fixed field."""
        return {k: (getattr(self, name) if given.get(name) is None else given[name])
                for name, k in MODE_FIELDS.items()
                if given.get(name) is not None or getattr(self, name) != 0.0}

    @property
    def lengths(self) -> tuple[float, ...]:
        return (self.L,)

    @property
    def parameter(self) -> UncertainParameter:
        return uncertain_parameter(self)

    def exact_solution(self, x: Any, t: Any, nu: Any, a: Any = None,
                       **modes: Any) -> np.ndarray:
        """Cole–Hopf closed form for U = 0 (eq. burgers_analytical).

        ``x``, ``t``, ``nu`` (and ``a``, None: the field ``a``; ``modes`` b2..b5, None: the
        fields, 0 in the paper) broadcast together; returns u of the broadcast shape
        ``(*broadcast)`` (e.g. nu ``(B, 1, 1)``, t ``(nt, 1)``, x ``(nx,)`` -> ``(B, nt, nx)``).
        """
        amplitude = self.a if a is None else a
        present = self._modes(modes)
        if not present:  # the paper's potential (bitwise the one-mode closed form)
            return cole_hopf_solution(x, t, nu, t_shift=5.0, amplitude=amplitude)
        return cole_hopf_modes_solution(x, t, nu, amplitude, present, t_shift=5.0)

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Symbol of ν ∂²_x: −ν k², complex (B, n_modes) for k (n_modes,), nu (B, 1).

        ``k_odd``: ``(n_modes,)`` (unused: ∂²_x is even).
        """
        return -nu * k**2 + 0j

    def viscosity(self, nu: Any) -> Any:
        """UpwindBurgersForm: the diffusion coefficient is ν itself."""
        return nu

    def initial_condition(self, *coords: np.ndarray, nu: Any = None,
                          a: Any = None, **modes: Any) -> dict[str, np.ndarray]:
        """u(x, 0; ν, a) = u_an(x, 0; ν, a); depends on ν (pass ``nu``) and on ``a`` (None:
        the field ``a``, the paper's 2).

        ``coords == (x,)``; returns ``{"u": (*broadcast)}`` of x, nu (and a), e.g. ``(nx,)``.
        """
        if nu is None:
            raise ValueError("Burgers initial condition depends on nu: pass nu=")
        (x,) = coords
        amplitude = self.a if a is None else a
        present = self._modes(modes)
        if not present:
            return {"u": cole_hopf_solution(x, 0.0, nu, amplitude=amplitude)}
        return {"u": cole_hopf_modes_solution(x, 0.0, nu, amplitude, present)}

    def residual(self, d: Mapping[str, Any], nu: Any, forcing: Any = 0.0,
                 a: Any = None, **modes: Any) -> tuple[Any, ...]:
        """u_t + u u_x − ν u_xx − U (eq. burgers); ``a`` and the modes b_k enter only through
        the initial condition (accepted, unused)."""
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
