"""Korteweg–de Vries equation with uncertain dispersion (paper Section "Case Study II", eq. kdv1).

    u_t + 6 u u_x + ν(ξ) u_xxx = U(t),   x ∈ [0, 20) periodic,  t ∈ [0, 2],
    ν(ξ) = 1 + 0.2 ξ,  ξ ~ U[-1, 1]  (ν ~ U[0.8, 1.2]).

Initial condition: the paper's two sech² pulses (amplitudes c/2, c = 0.75 and
0.4, centred at L/3 and 2L/3). As written it is not L-periodic (u(0) ≈ 0.0048,
u(20) ≈ 0.0115), so we use its *periodised* form, the sum over periodic images
x + nL, n = −K..K (K = 6 makes the truncation below 1e-16). This is the only
departure from the paper's formula and is forced by its periodic boundary
conditions.

Travelling soliton of this equation (used to test solvers):
u = (c/2) sech²(√(c/ν)/2 (x − ct − x₀)).

The control is spatially uniform; u = s(t) + ũ(x − X(t), t) with s' = U,
X' = 6 s (Galilean speed c = 6).

Capabilities (:mod:`pinnpce.pdes.base`): SpectralModel (c = 6, symbol +iνk³),
GalileanShift (c = 6), ActuatorShapes, ConservedQuantity (Σ_x u², conserved by
the uncontrolled equation), ParameterLowerBound (ν > 0), ReferenceResolution. No
closed form: the reference is the ETDRK4 spectral solver.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from pinnpce.pdes.base import FluxForm1D, UncertainParameter, uncertain_parameter

__all__ = ["KdV", "soliton", "periodised_soliton"]

_IMAGES = 6


def soliton(x: Any, t: Any, c: float, nu: Any, x0: float) -> np.ndarray:
    """(c/2) sech²(√(c/ν)/2 (x − ct − x₀)): x, t, nu broadcast -> ``(*broadcast)`` float64."""
    width = 0.5 * np.sqrt(c / np.asarray(nu, dtype=np.float64))
    arg = width * (np.asarray(x) - c * np.asarray(t) - x0)
    decay = np.exp(-2.0 * np.abs(arg))  # sech²(a) = 4e^{-2|a|}/(1+e^{-2|a|})², overflow-free
    return 0.5 * c * 4.0 * decay / (1.0 + decay) ** 2


def periodised_soliton(x: Any, t: Any, c: float, nu: Any, x0: float, L: float) -> np.ndarray:
    """Σ_{n=−6..6} soliton(x + nL): the L-periodic image sum of :func:`soliton`.

    x, t, nu broadcast; returns ``(*broadcast)`` float64 (e.g. x ``(nx,)`` -> ``(nx,)``).
    """
    x = np.asarray(x, dtype=np.float64)
    return sum(soliton(x + n * L, t, c, nu, x0) for n in range(-_IMAGES, _IMAGES + 1))


@dataclass(frozen=True)
class KdV(FluxForm1D):
    """The paper's KdV benchmark (defaults = paper settings)."""

    nu_range: tuple[float, float] = (0.8, 1.2)
    L: float = 20.0
    T: float = 2.0
    speeds: tuple[float, float] = (0.75, 0.4)
    family: str = "legendre"
    jacobi_alpha: float | None = None
    jacobi_beta: float | None = None
    laguerre_shape: float | None = None
    name: str = "kdv"
    components: tuple[str, ...] = ("u",)
    ic_components: tuple[str, ...] = ("u",)
    space_names: tuple[str, ...] = ("x",)
    derivatives_needed: tuple[str, ...] = ("u", "u_t", "u_x", "u_xxx")
    default_grid: Mapping[str, int] = field(default_factory=lambda: {"nx": 256, "nt": 101})

    #: c of the flux c u u_x (eq. kdv1): the SpectralModel's 𝓜 g(u) = −(c/2) ∂_x u² and the
    #: GalileanShift speed
    flux_coefficient: ClassVar[float] = 6.0
    galilean_speed: ClassVar[float] = 6.0
    #: ReferenceResolution: time error ~3e-10 on a soliton (tests/solvers)
    reference_resolution: ClassVar[Mapping[str, float]] = MappingProxyType(
        {"nx": 256, "dt": 5e-3})
    #: ParameterLowerBound: the dispersion coefficient must be positive (paper: U[0.8, 1.2])
    parameter_lower_bound: ClassVar[float] = 0.0
    #: ConservedQuantity
    invariant_name: ClassVar[str] = "sum of u^2 over the x grid"

    @property
    def lengths(self) -> tuple[float, ...]:
        return (self.L,)

    @property
    def parameter(self) -> UncertainParameter:
        return uncertain_parameter(self)

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Symbol of −ν ∂³_x: +i ν k³ (Nyquist mode 0), complex (B, n_modes), nu (B, 1).

        ``k``, ``k_odd``: ``(n_modes,)`` rfft wave numbers, ``k_odd`` with the Nyquist mode
        0 (``k`` is unused: ∂³_x is odd).
        """
        return 1j * nu * k_odd**3

    def invariant(self, fields: np.ndarray) -> np.ndarray:
        """Σ_x u(x, t)² of fields (B, n_comp, nt, nx): (B, nt) (∫u² is conserved)."""
        return (np.asarray(fields)[:, 0] ** 2).sum(axis=-1)

    def initial_condition(self, *coords: np.ndarray, nu: Any = None) -> dict[str, np.ndarray]:
        """Periodised two-pulse profile (independent of ν: the paper's IC uses √c/2).

        ``coords == (x,)``; returns ``{"u": (*x.shape)}``, e.g. ``(nx,)`` for x ``(nx,)``.
        """
        (x,) = coords
        c1, c2 = self.speeds
        u = periodised_soliton(x, 0.0, c1, 1.0, self.L / 3, self.L) + periodised_soliton(
            x, 0.0, c2, 1.0, 2 * self.L / 3, self.L
        )
        return {"u": u}

    def residual(self, d: Mapping[str, Any], nu: Any, forcing: Any = 0.0) -> tuple[Any, ...]:
        """u_t + 6 u u_x + ν u_xxx − U (eq. kdv1)."""
        return (d["u_t"] + 6.0 * d["u"] * d["u_x"] + nu * d["u_xxx"] - forcing,)

    def reference_trajectory(self, t: np.ndarray, *coords: np.ndarray) -> np.ndarray:
        """u_ref = 0.5 cos(πx/L) e^{−0.1t} + 0.05 sin(2πt/T) (eq. kdv_ref).

        ``t`` and x (``coords == (x,)``) broadcast, e.g. t ``(K, 1)``, x ``(1, nx)``;
        returns ``(*broadcast)``, e.g. ``(K, nx)``.
        """
        (x,) = coords
        t = np.asarray(t, dtype=np.float64)
        return 0.5 * np.cos(np.pi * np.asarray(x) / self.L) * np.exp(-0.1 * t) + 0.05 * np.sin(
            2 * np.pi * t / self.T
        )


#: The case this module registers (pinnpce.pdes discovers it).
CASE = KdV
