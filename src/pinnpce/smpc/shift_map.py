"""The ``surrogate`` one-step map for a spatially uniform input: the Galilean shift identity.

For u_t + c u u_x = 𝓛_ν u + U(t) (Burgers c = 1, eq. burgers; KdV c = 6,
eq. kdv1) with 𝓛_ν a constant-coefficient linear operator, the controlled
solution is exactly (docs/ARCHITECTURE.md, "Controls")

    u(x, t) = s(t) + ũ(x − X(t), t),   s' = U,  X' = c·s,  s(0) = X(0) = 0,

with ũ the uncontrolled solution. So the controlled node states follow from
the uncontrolled PINN-PCE node fields ũ^(j)(x, t_k) without any time
stepping. For an input held constant over each step (U_k on [t_k, t_{k+1}))
the recursion is exact:

    s_{k+1} = s_k + Δt U_k,   X_{k+1} = X_k + c (Δt s_k + Δt² U_k / 2),

and the translation is applied by exact Fourier interpolation,
ũ(x − X) = irfft(û_m e^{−iκ_m X}), κ_m = 2π m / L. The derivative needed for
the exact gradient is ∂z/∂X = −irfft(iκ_m û_m e^{−iκ_m X}), ∂z/∂s = 1.

Because the translation X and the offset s are common to every node, the
PCE mean is the shifted uncontrolled mean and the PCE covariance is the
shifted uncontrolled covariance: tr Σ does not depend on the inputs, and the
tracking cost ‖μ_i − r_i‖² can be evaluated mode by mode by Parseval's
identity without any inverse FFT (:meth:`GalileanShiftMap.tracking_objective`,
the fast exact path the gradient controller takes; equal to the node-state
computation to round-off, tests/smpc/test_shift_map.py).

Shapes: uncontrolled node fields ``(N_s, nt, nx)`` on t_k = k·Δt, k = 0..nt−1.
"""

from __future__ import annotations

import numpy as np

from pinnpce.solvers.spectral1d import parseval_weights

__all__ = ["GalileanShiftMap", "shift_kinematics"]


def shift_kinematics(n_steps: int, dt: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear maps from inputs to offsets and translations over a horizon.

    Returns ``S (N, N)`` and ``Xv (N, N)`` with, for i = 1..N (row i−1) and
    inputs U_0..U_{N−1}: s_i = s_0 + (S U)_i and
    X_i = X_0 + c·i·Δt·s_0 + (Xv U)_i, i.e. S_{iq} = Δt [q < i] and
    Xv_{iq} = c Δt² (i − q − 1/2) [q < i].
    """
    i = np.arange(1, n_steps + 1)[:, None]
    q = np.arange(n_steps)[None, :]
    below = q < i
    s_map = dt * below.astype(np.float64)
    x_map = speed * dt**2 * np.where(below, i - q - 0.5, 0.0)
    return s_map, x_map


class GalileanShiftMap:
    """Controlled node states from the uncontrolled ones by the shift identity (no time stepping).

    Args:
        uncontrolled: (N_s, nt, nx) uncontrolled node fields ũ^(j)(x_i, t_k), t_k = k·dt.
        length: period L of the domain (x_i = i·L/nx).
        speed: Galilean speed c (``case.galilean_speed`` of a
            :class:`~pinnpce.pdes.base.GalileanShift` case).
        dt: spacing of the field time grid, used as the control step.
    """

    n_inputs = 1

    def __init__(self, uncontrolled: np.ndarray, length: float, speed: float, dt: float) -> None:
        fields = np.asarray(uncontrolled, dtype=np.float64)
        if fields.ndim != 3:
            raise ValueError(f"uncontrolled node fields must be (N_s, nt, nx), got {fields.shape}")
        if speed is None:
            raise ValueError("speed: the Galilean speed c is needed (a GalileanShift case's "
                             "galilean_speed)")
        self.n_members, self.n_times, self.n_state = fields.shape
        self.dt = float(dt)
        self.speed = float(speed)
        self.length = float(length)
        self._hat = np.fft.rfft(fields, axis=-1)  # (N_s, nt, nx//2+1)
        if self.n_state % 2 == 0:
            # a real Nyquist mode cannot be translated by a non-integer shift: drop it, so
            # every translation is exact and energy preserving (smooth fields: it is ~0)
            self._hat[..., -1] = 0.0
        self._wavenumbers = 2 * np.pi * np.fft.rfftfreq(self.n_state, d=length / self.n_state)
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.reset()

    def reset(self) -> None:
        self.time_index = 0
        self.offset = 0.0  # s_k
        self.translation = 0.0  # X_k

    def steps_available(self) -> int | None:
        return self.n_times - 1 - self.time_index

    def _kinematics(self, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        if n_steps not in self._cache:
            self._cache[n_steps] = shift_kinematics(n_steps, self.dt, self.speed)
        return self._cache[n_steps]

    def _offsets_translations(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s_map, x_map = self._kinematics(u.shape[0])
        i = np.arange(1, u.shape[0] + 1)
        s = self.offset + s_map @ u
        x = self.translation + self.speed * self.dt * i * self.offset + x_map @ u
        return s, x

    def _check(self, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 1:
            raise ValueError(f"v must be (N, 1) for a uniform input, got {v.shape}")
        available = self.steps_available()
        if v.shape[0] > available:
            raise ValueError(
                f"horizon of {v.shape[0]} steps from k={self.time_index} exceeds the "
                f"{available} steps the surrogate fields cover (nt={self.n_times})"
            )
        return v[:, 0]

    def _phases(self, x: np.ndarray) -> np.ndarray:
        return np.exp(-1j * self._wavenumbers[None, :] * x[:, None])  # (N, nx//2+1)

    def _window(self, n_steps: int) -> np.ndarray:
        k = self.time_index
        return self._hat[:, k + 1 : k + 1 + n_steps].transpose(1, 0, 2)  # (N, N_s, nk)

    def current(self) -> np.ndarray:
        phase = self._phases(np.array([self.translation]))
        hat = self._hat[:, self.time_index] * phase
        return self.offset + np.fft.irfft(hat, n=self.n_state, axis=-1)

    def predict(self, v: np.ndarray) -> np.ndarray:
        u = self._check(v)
        s, x = self._offsets_translations(u)
        shifted = self._window(len(u)) * self._phases(x)[:, None, :]
        return s[:, None, None] + np.fft.irfft(shifted, n=self.n_state, axis=-1)

    def vjp(self, v: np.ndarray, g: np.ndarray) -> np.ndarray:
        u = self._check(v)
        s, x = self._offsets_translations(u)
        shifted = self._window(len(u)) * self._phases(x)[:, None, :]
        dz_dx = np.fft.irfft(-1j * self._wavenumbers * shifted, n=self.n_state, axis=-1)
        g_s = g.sum(axis=(1, 2))
        g_x = np.einsum("ijn,ijn->i", g, dz_dx)
        s_map, x_map = self._kinematics(len(u))
        return (s_map.T @ g_s + x_map.T @ g_x)[:, None]

    def advance(self, v: np.ndarray) -> None:
        u = self._check(v)
        s, x = self._offsets_translations(u)
        self.offset, self.translation = float(s[-1]), float(x[-1])
        self.time_index += len(u)

    def rows_jacobian(self, v: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """∂(C z_i^(j))/∂v_l for rows C (q, n): returns (N, N_s, q, N).

        C z_i = s_i (C 1) + C ũ(x − X_i); ∂/∂v_l = (C 1) S_il + (C ∂z/∂X)_i Xv_il.
        """
        u = self._check(v)
        rows = np.atleast_2d(np.asarray(rows, dtype=np.float64))
        s, x = self._offsets_translations(u)
        shifted = self._window(len(u)) * self._phases(x)[:, None, :]
        dz_dx = np.fft.irfft(-1j * self._wavenumbers * shifted, n=self.n_state, axis=-1)
        row_dx = dz_dx @ rows.T  # (N, N_s, q)
        row_one = rows.sum(axis=1)  # (q,)
        s_map, x_map = self._kinematics(len(u))
        return (
            row_one[None, None, :, None] * s_map[:, None, None, :]
            + row_dx[..., None] * x_map[:, None, None, :]
        )

    def fused_objective_applies(self, cost: object, moments: object) -> bool:
        """:meth:`tracking_objective` needs a uniform state weight Q = q·I and a scalar R."""
        q = np.asarray(cost.state_weight, dtype=np.float64).reshape(-1)
        return bool(np.all(q == q[0]) and np.asarray(cost.input_weight).size == 1)

    def tracking_objective(
        self, v: np.ndarray, reference: np.ndarray, cost: object, moments: object
    ) -> tuple[float, np.ndarray]:
        """J(v) of :class:`~pinnpce.smpc.problem.TrackingCost` and ∂J/∂v (N, 1), by Parseval.

        J = Σ_i w_i q ‖μ_i − r_i‖² + ρ Σ_i w_i q Σ_α ‖d_{α,i}‖² + Σ_i R v_i², with
        μ_i = s_i + m̃_i(x − X_i) and Σ_x f(x)² = (1/n) Σ_k ω_k |f̂_k|² (ω = 1 at k = 0 and
        the Nyquist mode, 2 otherwise); the variance sum is constant (translation invariant).
        Needs a uniform state weight Q = q·I and PCE/sample moments with a ``mean``
        method (the mean row applied to the node spectra).

        Args:
            v: (N, 1) inputs; reference: (N, n) r_i at t_{k+1..k+N}.
        """
        u = self._check(v)
        n_steps = len(u)
        q_all = np.asarray(cost.state_weight, dtype=np.float64)
        q = float(q_all.reshape(-1)[0])
        s, x = self._offsets_translations(u)
        k = self.time_index
        self._cache_moments(moments)
        mean_all, weights_k, trace_all, active = self._moments_cache
        mean_hat = mean_all[k + 1 : k + 1 + n_steps]
        trace = trace_all[k + 1 : k + 1 + n_steps]
        ref = np.asarray(reference, dtype=np.float64)
        if getattr(self, "_ref_key", None) is not ref or self._ref_shape != ref.shape:
            ref_hat = np.fft.rfft(ref, axis=-1)
            self._ref_hat = ref_hat[:, active]
            self._ref_rest = np.einsum("k,ik->i", weights_k[~active],
                                       np.abs(ref_hat[:, ~active]) ** 2) / self.n_state
            self._ref_key, self._ref_shape = ref, ref.shape
        w_act = weights_k[active]
        kappa = self._wavenumbers[active]
        phase = np.exp(-1j * kappa[None, :] * x[:, None])  # (N, n_active)
        shifted = mean_hat * phase
        f_hat = shifted - self._ref_hat
        f_hat[:, 0] += self.n_state * s
        w = cost.time_weights(n_steps) * q
        energy = np.einsum("k,ik->i", w_act, f_hat.real**2 + f_hat.imag**2) / self.n_state
        energy = energy + self._ref_rest
        r_weight = float(np.asarray(cost.input_weight).reshape(-1)[0])
        value = float(np.sum(w * energy) + cost.variance_weight * np.sum(w * trace)
                      + r_weight * np.sum(u * u))
        g_s = 2.0 * w * f_hat[:, 0].real
        d_shift = -1j * kappa * shifted
        g_x = 2.0 * w * np.einsum("k,ik->i", w_act,
                                  (np.conj(f_hat) * d_shift).real) / self.n_state
        s_map, x_map = self._kinematics(n_steps)
        grad = s_map.T @ g_s + x_map.T @ g_x + 2.0 * r_weight * u
        return value, grad[:, None]

    def _cache_moments(self, moments: object) -> None:
        """Mean spectrum and tr Σ over the stored time range, once per moment map."""
        if getattr(self, "_moments_id", None) == id(moments):
            return
        hat = np.moveaxis(self._hat, 0, 1)  # (nt, N_s, nk)
        mean_all = moments.mean(hat)  # (nt, nk)
        weights_k = parseval_weights(self.n_state)  # Σ_x y² = Σ_k ω_k |ŷ_k|² / n
        trace_all = np.einsum("k,tak->t", weights_k,
                              np.abs(moments.deviations(hat)) ** 2) / self.n_state
        # modes where the mean spectrum vanishes (to 1e-15 relative) contribute the
        # constant Σ ω |r̂|² only: summed once per reference, not per evaluation
        magnitude = np.abs(mean_all).max(axis=0)
        active = magnitude > 1e-15 * max(float(magnitude.max()), 1e-300)
        active[0] = True
        self._moments_id = id(moments)
        self._moments_cache = (mean_all[:, active], weights_k, trace_all, active)
        self._ref_key = None

    def gauss_newton_hessian(self, n_steps: int, cost: object, moments: object) -> np.ndarray:
        """Gauss–Newton Hessian (N, N) of the tracking cost in the inputs; independent of them.

        Per step the residual spectrum f̂_k = m̂_k e^{−iκ_k X} + n s δ_k0 − r̂_k has
        ∂f̂/∂s = n δ_k0 and ∂f̂/∂X = −iκ m̂ e^{−iκX}, so JᴴJ is diag(2n, (2/n) Σ ω κ²|m̂|²)·w q:
        translation invariant. H = Sᵀ D_s S + Xvᵀ D_X Xv + 2R I (S, Xv of shift_kinematics).
        Used as a fixed preconditioner of the gradient controller.
        """
        self._cache_moments(moments)
        mean_all, weights_k, _, active = self._moments_cache
        k = self.time_index
        mean_hat = mean_all[k + 1 : k + 1 + n_steps]
        kappa = self._wavenumbers[active]
        q = float(np.asarray(cost.state_weight, dtype=np.float64).reshape(-1)[0])
        w = cost.time_weights(n_steps) * q
        h_x = 2.0 * w * np.einsum("k,ik->i", weights_k[active] * kappa**2,
                                  np.abs(mean_hat) ** 2) / self.n_state
        h_s = 2.0 * self.n_state * w
        s_map, x_map = self._kinematics(n_steps)
        r_weight = float(np.asarray(cost.input_weight).reshape(-1)[0])
        return (s_map.T * h_s) @ s_map + (x_map.T * h_x) @ x_map + 2.0 * r_weight * np.eye(
            n_steps)
