"""2D incompressible Navier–Stokes on [0, 2π)², pseudo-spectral in vorticity form, batched over ν.

Taking the curl of eqs. NS_u–NS_v (with eq. NS_cont) gives, for ω = v_x − u_y,

    ω_t + u ω_x + v ω_y = ν Δω + a(t) (∂_x g_y − ∂_y g_x),

where (g_x, g_y) = case.forcing_shape(x, y) is the shape of the forcing
eqs. NS_fx–NS_fy (f = a(t) g; for Taylor–Green the curl is 2 cos x cos y).
Velocity from the stream function, Δψ = −ω, u = ψ_y, v = −ψ_x (plus the
spatial mean of the initial velocity, which the zero-mean forcing conserves).
Pressure from the Poisson equation Δp = −∂_i∂_j(u_i u_j) (∇·f = 0), i.e.
p̂ = −k_i k_j (u_i u_j)^/|k|², with zero mean.

Nonlinear terms use the 2/3 rule (modes with |n_x| or |n_y| ≥ n/3 are zeroed),
time stepping is ETDRK4 with per-sample coefficients for the symbol −ν|k|²
(or integrating-factor RK4), and a(t) is held constant over each step.
Arrays use spatial index order [x, y] (``indexing="ij"``): fields (B, n, n).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

from pinnpce.pdes.base import ForcedNavierStokes2D, PDECase, periodic_grid, require
from pinnpce.solvers.arguments import (
    check_choice,
    check_grid_size,
    check_non_negative_int,
    check_parameter_bound,
    check_positive_step,
    finite_array,
)
from pinnpce.solvers.exponential import advance_semilinear, scheme_coefficients
from pinnpce.solvers.spectral1d import SCHEMES, SolverInputError, as_batch_parameter

__all__ = ["SpectralNS2D"]

_CACHE_SIZE = 8


class SpectralNS2D:
    """Batched 2D pseudo-spectral NS solver (see module docstring).

    Args:
        case: a 2D :class:`~pinnpce.pdes.base.ForcedNavierStokes2D` case on a periodic
            box (``forcing_shape(x, y)``; the ``ns`` case).
        n: grid points per direction (even, ≥ 8); x = y = periodic_grid(L, n).
        dt: time step (:meth:`solve` shortens it to land on the output times).
        scheme: ``"etdrk4"`` or ``"ifrk4"``.
    """

    def __init__(self, case: PDECase, n: int, dt: float, scheme: str = "etdrk4") -> None:
        if len(case.space_names) != 2:
            raise SolverInputError(f"SpectralNS2D needs a 2D case, got {case.name!r}")
        require(case, ForcedNavierStokes2D, "the 2D pseudo-spectral Navier-Stokes solver")
        if abs(case.lengths[0] - case.lengths[1]) > 1e-12:
            raise SolverInputError(f"SpectralNS2D needs a square box, got lengths {case.lengths}")
        n = check_grid_size(n, "n", 8, even=True, dimensions=2)
        dt = check_positive_step(dt, "dt")
        scheme = check_choice(scheme, "scheme", SCHEMES)
        self.case = case
        self.n = int(n)
        self.dt = float(dt)
        self.scheme = scheme
        self.length = float(case.lengths[0])
        self.x = periodic_grid(self.length, self.n)
        self.y = self.x.copy()
        scale = 2.0 * np.pi / self.length
        mx = np.fft.fftfreq(self.n, 1.0 / self.n)
        my = np.arange(self.n // 2 + 1, dtype=np.float64)
        self.kx = (scale * mx)[:, None] * np.ones_like(my)[None, :]
        self.ky = np.ones_like(mx)[:, None] * (scale * my)[None, :]
        nyq_x = np.abs(mx) == self.n // 2
        nyq_y = my == self.n // 2
        self.kx_odd = np.where(nyq_x[:, None], 0.0, self.kx)
        self.ky_odd = np.where(nyq_y[None, :], 0.0, self.ky)
        self.k2 = self.kx**2 + self.ky**2
        self.inv_k2 = np.where(self.k2 > 0, 1.0 / np.where(self.k2 > 0, self.k2, 1.0), 0.0)
        self.dealias = (np.abs(mx)[:, None] < self.n / 3.0) & (my[None, :] < self.n / 3.0)
        X, Y = np.meshgrid(self.x, self.y, indexing="ij")
        gx, gy = case.forcing_shape(X, Y)
        self.forcing_curl_hat = self.vorticity_hat(gx, gy)
        self._cache: OrderedDict[tuple[float, bytes], Any] = OrderedDict()

    # -- transforms ----------------------------------------------------------------------
    def _fft(self, f: np.ndarray) -> np.ndarray:
        return np.fft.rfft2(f, axes=(-2, -1))

    def _ifft(self, f_hat: np.ndarray) -> np.ndarray:
        return np.fft.irfft2(f_hat, s=(self.n, self.n), axes=(-2, -1))

    def vorticity_hat(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """ω̂ = FFT(v_x − u_y): u, v (..., n, n) -> (..., n, n//2 + 1)."""
        return 1j * self.kx_odd * self._fft(v) - 1j * self.ky_odd * self._fft(u)

    def velocity(self, omega_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Zero-mean (u, v) from ω̂ via Δψ = −ω, u = ψ_y, v = −ψ_x; each (..., n, n).

        ``omega_hat``: ``(..., n, n//2 + 1)`` rfft2 vorticity (:meth:`vorticity_hat`).
        """
        psi_hat = omega_hat * self.inv_k2
        return self._ifft(1j * self.ky_odd * psi_hat), self._ifft(-1j * self.kx_odd * psi_hat)

    def pressure(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Zero-mean p from Δp = −∂_i∂_j(u_i u_j): u, v (..., n, n) -> (..., n, n)."""
        uu, uv, vv = (self._fft(w) * self.dealias for w in (u * u, u * v, v * v))
        p_hat = -(self.kx**2 * uu + 2.0 * self.kx * self.ky * uv + self.ky**2 * vv) * self.inv_k2
        return self._ifft(p_hat)

    # -- time stepping -------------------------------------------------------------------
    def _coefficients(self, nu_col: np.ndarray, h: float) -> Any:
        key = (h, nu_col.tobytes())
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        symbol = -nu_col[:, :, None] * self.k2[None]
        coeffs = scheme_coefficients(symbol, h, self.scheme)
        self._cache[key] = coeffs
        if len(self._cache) > _CACHE_SIZE:
            self._cache.popitem(last=False)
        return coeffs

    def _nonlinear(self, w_hat: np.ndarray, source: np.ndarray | None) -> np.ndarray:
        w_hat = w_hat * self.dealias
        u, v = self.velocity(w_hat)
        wx = self._ifft(1j * self.kx_odd * w_hat)
        wy = self._ifft(1j * self.ky_odd * w_hat)
        n_hat = -self._fft(u * wx + v * wy) * self.dealias
        return n_hat if source is None else n_hat + source

    def _source(self, a: Any, batch: int) -> np.ndarray | None:
        a = finite_array(0.0 if a is None else a, "forcing")
        if a.ndim > 1 or (a.ndim == 1 and a.shape[0] not in (1, batch)):
            raise SolverInputError(
                f"forcing amplitude a must be a scalar or (B,)=({batch},), got shape {a.shape}"
            )
        if np.all(a == 0.0):
            return None
        return np.broadcast_to(a, (batch,))[:, None, None] * self.forcing_curl_hat

    def _advance(self, w: np.ndarray, coeffs: Any, h: float, src: Any, n_steps: int) -> np.ndarray:
        return advance_semilinear(self._nonlinear, w, coeffs, h, src, n_steps, self.scheme)

    def step(self, omega: Any, nu: Any, forcing: Any = 0.0, n_steps: int = 1) -> np.ndarray:
        """Advance the vorticity ``omega`` (B, n, n) by n_steps·dt with amplitude a = ``forcing``
        (scalar or (B,)) held constant. Returns (B, n, n)."""
        nu_col = check_parameter_bound(self.case, as_batch_parameter(nu))
        omega = finite_array(omega, "omega")
        if omega.ndim != 3 or omega.shape[1:] != (self.n, self.n):
            raise SolverInputError(
                f"omega must have shape (B, {self.n}, {self.n}), got {omega.shape}"
            )
        n_steps = check_non_negative_int(n_steps, "n_steps")
        if nu_col.shape[0] not in (1, omega.shape[0]) and omega.shape[0] != 1:
            raise SolverInputError(
                f"nu has {nu_col.shape[0]} values but omega has batch size {omega.shape[0]}")
        batch = max(omega.shape[0], nu_col.shape[0])
        w = np.broadcast_to(self._fft(omega), (batch, self.n, self.n // 2 + 1))
        w = self._advance(w, self._coefficients(nu_col, self.dt), self.dt,
                          self._source(forcing, batch), int(n_steps))
        return self._ifft(w)

    def solve(
        self,
        nu: Any,
        t_out: Any,
        forcing: Callable[[float], Any] | None = None,
        u0: np.ndarray | None = None,
        v0: np.ndarray | None = None,
    ) -> np.ndarray:
        """Velocity and pressure at the output times.

        Args:
            nu: scalar or (B,) viscosities.
            t_out: (nt,) strictly increasing times; the state at t_out[0] is (u0, v0).
            forcing: None or a callable t -> a(t) (scalar or (B,)), evaluated at the
                start of every step (piecewise constant).
            u0, v0: initial velocity, (n, n) or (B, n, n); default the case's
                initial condition (Taylor–Green). Must be divergence-free (only its
                vorticity and mean are used).

        Returns:
            (B, 3, nt, n, n): components (u, v, p), spatial order [x, y].
        """
        nu_col = check_parameter_bound(self.case, as_batch_parameter(nu))
        t_out = finite_array(t_out, "t_out")
        if t_out.ndim != 1 or t_out.size < 1 or np.any(np.diff(t_out) <= 0):
            raise SolverInputError("t_out must be a strictly increasing (nt,) array")
        u0, v0 = self._initial_velocity(u0, v0)
        batch = max(nu_col.shape[0], u0.shape[0] if u0.ndim == 3 else 1)
        mean_u = np.broadcast_to(u0.mean(axis=(-2, -1)), (batch,))[:, None, None]
        mean_v = np.broadcast_to(v0.mean(axis=(-2, -1)), (batch,))[:, None, None]
        w = np.broadcast_to(self.vorticity_hat(u0, v0), (batch, self.n, self.n // 2 + 1)).copy()
        out = np.empty((batch, 3, t_out.size, self.n, self.n))

        def record(j: int, w_hat: np.ndarray) -> None:
            u, v = self.velocity(w_hat)
            u, v = u + mean_u, v + mean_v
            out[:, 0, j], out[:, 1, j], out[:, 2, j] = u, v, self.pressure(u, v)

        record(0, w)
        for j in range(1, t_out.size):
            w = self._advance_interval(w, nu_col, t_out[j - 1], t_out[j] - t_out[j - 1],
                                       forcing, batch)
            record(j, w)
        return out

    def _initial_velocity(self, u0: np.ndarray | None,
                          v0: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """float64 ``(u0, v0)``, each (n, n) or (B, n, n); the case's IC when either is None."""
        if u0 is None or v0 is None:
            X, Y = np.meshgrid(self.x, self.y, indexing="ij")
            ic = self.case.initial_condition(X, Y)
            u0, v0 = ic["u"], ic["v"]
        u0, v0 = finite_array(u0, "u0"), finite_array(v0, "v0")
        if u0.shape[-2:] != (self.n, self.n) or v0.shape != u0.shape or u0.ndim not in (2, 3):
            raise SolverInputError(
                f"u0, v0 must both be (n, n) or (B, n, n) with n={self.n}, "
                f"got {u0.shape}, {v0.shape}"
            )
        return u0, v0

    def _advance_interval(self, w: np.ndarray, nu_col: np.ndarray, t0: float, span: float,
                          forcing: Callable[[float], Any] | None, batch: int) -> np.ndarray:
        """Vorticity ``w`` (B, n, n//2 + 1) advanced over [t0, t0 + span] in
        ceil(span/dt) equal steps, the forcing held constant over each step."""
        n_sub = max(1, int(np.ceil(span / self.dt - 1e-9)))
        h = span / n_sub
        coeffs = self._coefficients(nu_col, h)
        if forcing is None:
            return self._advance(w, coeffs, h, None, n_sub)
        for i in range(n_sub):
            src = self._source(forcing(t0 + i * h), batch)
            w = self._advance(w, coeffs, h, src, 1)
        return w
