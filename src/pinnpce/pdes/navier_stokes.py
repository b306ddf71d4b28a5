"""2D incompressible Navier–Stokes: Taylor–Green vortex, uncertain viscosity ("Case Study III").

Eqs. NS_u–NS_cont on the periodic box [0, 2π)², t ∈ [0, 5]:

    u_t + u u_x + v u_y = −p_x + ν(ξ)(u_xx + u_yy) + f_x,
    v_t + u v_x + v v_y = −p_y + ν(ξ)(v_xx + v_yy) + f_y,
    u_x + v_y = 0,

ν(ξ) = 0.01(1 + 0.2ξ), ξ ~ U[-1, 1]. Initial condition u = −sin y cos x,
v = sin x cos y. With the forcing eqs. NS_fx–NS_fy, f = a(t)·(−sin y cos x,
sin x cos y), the solution keeps the Taylor–Green shape with amplitude
A' = −2νA + a (eq. NS_amplitude); for a = 0, A = exp(−2νt) (eqs. ns_u, ns_v)
and p = −A²/4 (cos 2x + cos 2y) (eq. NS_exact_p).

Beyond the paper (MultiParameterCase, ``uncertain_fields = ("nu", "amplitude")``): the
initial amplitude A_0 of the mode (1 in the paper) may be a second uncertain parameter
(``pde.amplitude_range``); the unforced solution is then A = A_0 exp(−2νt), still closed form.

Capabilities (:mod:`pinnpce.pdes.base`): ClosedForm, AmplitudeMode (the SMPC
state is A; :meth:`TaylorGreen.mode_amplitude` is the one projection on the
mode), ForcedNavierStokes2D, ParameterLowerBound (ν > 0), ReferenceResolution.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from pinnpce.pdes.base import UncertainParameter, uncertain_parameter

__all__ = ["TaylorGreen", "taylor_green_fields", "taylor_green_amplitude",
           "taylor_green_mode_amplitude"]


def taylor_green_amplitude(t: Any, nu: Any) -> np.ndarray:
    """A(t, ν) = exp(−2νt) for the unforced vortex: t, nu broadcast -> ``(*broadcast)``."""
    return np.exp(-2.0 * np.asarray(nu, dtype=np.float64) * np.asarray(t, dtype=np.float64))


def taylor_green_fields(
    x: Any, y: Any, amplitude: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, p) of eqs. ns_u, ns_v, NS_exact_p for a given amplitude A (broadcast)."""
    x, y, a = (np.asarray(v, dtype=np.float64) for v in (x, y, amplitude))
    u = -a * np.sin(y) * np.cos(x)
    v = a * np.sin(x) * np.cos(y)
    p = -0.25 * a**2 * (np.cos(2 * x) + np.cos(2 * y))
    return u, v, p


def taylor_green_mode_amplitude(velocity: Any, x: Any, y: Any) -> np.ndarray:
    """Least-squares amplitude of a velocity field on the Taylor–Green mode.

    A = ⟨(u, v), φ⟩ / ⟨φ, φ⟩, φ = (−sin y cos x, sin x cos y), ⟨·,·⟩ the sum over the
    periodic grid (the discrete L² inner product; exact for the mode). Linear, so
    E[A] = A(E[(u, v)]) and the PCE coefficients of A are the amplitudes of the
    coefficient fields.

    Args:
        velocity: (..., 2, nt, nx, ny) components (u, v).
        x, y: (nx,), (ny,) grid.

    Returns:
        (..., nt) amplitudes.
    """
    v = np.asarray(velocity, dtype=np.float64)
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if v.ndim < 4 or v.shape[-4] != 2 or v.shape[-2:] != (x.size, y.size):
        raise ValueError(
            f"velocity: expected (..., 2, nt, {x.size}, {y.size}) with components (u, v); "
            f"got {v.shape}"
        )
    phi_u, phi_v, _ = taylor_green_fields(x[:, None], y[None, :], 1.0)
    phi = np.stack([phi_u, phi_v])  # (2, nx, ny)
    return np.einsum("...ctxy,cxy->...t", v, phi) / float(np.sum(phi * phi))


@dataclass(frozen=True)
class TaylorGreen:
    """The paper's Navier–Stokes benchmark (defaults = paper settings)."""

    nu_range: tuple[float, float] = (0.008, 0.012)
    T: float = 5.0
    family: str = "legendre"
    jacobi_alpha: float | None = None
    jacobi_beta: float | None = None
    laguerre_shape: float | None = None
    #: A_0, the initial amplitude of the Taylor–Green mode (1 in the paper); ``amplitude_range``
    #: makes it a second uncertain parameter (MultiParameterCase)
    amplitude: float = 1.0
    amplitude_range: tuple[float, float] | None = None
    amplitude_family: str = "legendre"
    amplitude_jacobi_alpha: float | None = None
    amplitude_jacobi_beta: float | None = None
    amplitude_laguerre_shape: float | None = None
    name: str = "ns"
    components: tuple[str, ...] = ("u", "v", "p")
    ic_components: tuple[str, ...] = ("u", "v")
    space_names: tuple[str, ...] = ("x", "y")
    derivatives_needed: tuple[str, ...] = (
        "u", "v", "u_t", "v_t", "u_x", "u_y", "v_x", "v_y",
        "u_xx", "u_yy", "v_xx", "v_yy", "p_x", "p_y",
    )
    default_grid: Mapping[str, int] = field(
        default_factory=lambda: {"nx": 64, "ny": 64, "nt": 51}
    )

    #: MultiParameterCase: the fields that may be uncertain, in xi order
    uncertain_fields: ClassVar[tuple[str, ...]] = ("nu", "amplitude")
    #: AmplitudeMode: the mode has velocity components only
    mode_components: ClassVar[tuple[str, ...]] = ("u", "v")
    #: ParameterLowerBound: the viscosity must be positive
    parameter_lower_bound: ClassVar[float] = 0.0
    #: ReferenceResolution of method: spectral (Taylor–Green to ~1e-14, tests/solvers)
    reference_resolution: ClassVar[Mapping[str, float]] = MappingProxyType(
        {"nx": 32, "dt": 1e-2})

    @property
    def lengths(self) -> tuple[float, ...]:
        return (2 * np.pi, 2 * np.pi)

    @property
    def parameter(self) -> UncertainParameter:
        return uncertain_parameter(self)

    def exact_solution(self, x: Any, y: Any, t: Any, nu: Any,
                       amplitude: Any = None) -> tuple[np.ndarray, ...]:
        """Unforced Taylor–Green (u, v, p) (eqs. ns_u, ns_v, NS_exact_p) with A = A_0 e^{−2νt};
        x, y, t, nu (and ``amplitude`` A_0, None: the field, the paper's 1) broadcast ->
        three arrays ``(*broadcast)``."""
        a = taylor_green_amplitude(t, nu)
        if amplitude is not None or self.amplitude != 1.0:
            a = a * np.asarray(self.amplitude if amplitude is None else amplitude,
                               dtype=np.float64)
        return taylor_green_fields(x, y, a)

    def initial_condition(self, *coords: np.ndarray, nu: Any = None,
                          amplitude: Any = None) -> dict[str, np.ndarray]:
        """Taylor–Green at A = A_0 (independent of ν; ``amplitude`` None: the field, the
        paper's 1): ``coords == (x, y)`` broadcast (e.g. ``(nx, 1)``, ``(1, ny)``; A_0 with
        them) -> ``{"u", "v": (*broadcast)}``."""
        x, y = coords
        u, v, _ = taylor_green_fields(x, y, self.amplitude if amplitude is None else amplitude)
        return {"u": u, "v": v}

    def forcing_shape(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """(f_x, f_y)/a(t) of eqs. NS_fx–NS_fy."""
        u, v, _ = taylor_green_fields(x, y, 1.0)
        return u, v

    def residual(self, d: Mapping[str, Any], nu: Any, forcing: Any = 0.0,
                 amplitude: Any = None) -> tuple[Any, ...]:
        """Momentum x, momentum y and continuity residuals (eqs. NS_u, NS_v, NS_cont).

        ``forcing`` is a pair (f_x, f_y) at the points, or 0; ``amplitude`` (A_0) enters only
        through the initial condition (accepted, unused).
        """
        if isinstance(forcing, tuple):
            fx, fy = forcing
        else:
            fx = fy = forcing
        u, v = d["u"], d["v"]
        r_u = d["u_t"] + u * d["u_x"] + v * d["u_y"] + d["p_x"] - nu * (d["u_xx"] + d["u_yy"]) - fx
        r_v = d["v_t"] + u * d["v_x"] + v * d["v_y"] + d["p_y"] - nu * (d["v_xx"] + d["v_yy"]) - fy
        r_c = d["u_x"] + d["v_y"]
        return (r_u, r_v, r_c)

    def mode_amplitude(self, fields: np.ndarray, grid: Mapping[str, np.ndarray]) -> np.ndarray:
        """A of ``fields (..., 2, nt, nx, ny)`` (u, v) on ``grid`` (x, y): (..., nt)
        (:func:`taylor_green_mode_amplitude`)."""
        return taylor_green_mode_amplitude(fields, grid["x"], grid["y"])

    def reference_amplitude(self, t: Any) -> np.ndarray:
        """A_ref(t) = 0.95 + 0.05 cos(2πt/T) (eq. NS_Aref): t ``(*shape)`` -> ``(*shape)``."""
        return 0.95 + 0.05 * np.cos(2 * np.pi * np.asarray(t, dtype=np.float64) / self.T)

    def reference_trajectory(self, t: np.ndarray, *coords: np.ndarray) -> np.ndarray:
        """(u_ref, v_ref) stacked on a leading axis (eq. NS_reference).

        ``t``, x, y (``coords == (x, y)``) broadcast; returns ``(2, *broadcast)``, e.g.
        ``(2, K, nx, ny)`` for t ``(K, 1, 1)``, x ``(1, nx, 1)``, y ``(1, 1, ny)``.
        """
        x, y = coords
        u, v, _ = taylor_green_fields(x, y, self.reference_amplitude(t))
        return np.stack([u, v])


#: The case this module registers (pinnpce.pdes discovers it).
CASE = TaylorGreen
