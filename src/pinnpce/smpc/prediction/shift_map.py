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

The same identity makes the cost separable in the two kinematic variables of each step
(:class:`ShiftObjective`, the projected Newton update of
:mod:`pinnpce.smpc.control.projected_newton`): the mode k = 0 carries the offset only, the modes
k ≥ 1 the translation only, so J is a quadratic in s plus, per step, a trigonometric
polynomial T_i(X_i) whose value and first two derivatives come from one table of phases,
and the exact Hessian in the inputs is Sᵀ D_s S + Xvᵀ diag(T_i'') Xv + 2R.

Shapes: uncontrolled node fields ``(N_s, nt, nx)`` on t_k = k·Δt, k = 0..nt−1.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np

from pinnpce.solvers.spectral1d import parseval_weights

__all__ = ["GalileanShiftMap", "ShiftObjective", "shift_kinematics"]

#: the last Sᵀ diag(h_s) S of :meth:`GalileanShiftMap.gauss_newton_hessian` and its key
_OFFSET_HESSIANS: dict[str, object] = {}


#: :meth:`GalileanShiftMap._row_spectra` by (rows bytes and shape, nx, wavenumbers bytes)
_ROW_SPECTRA: dict[tuple[bytes, int, bytes], np.ndarray] = {}


def _row_spectra(rows: np.ndarray, n_state: int, wavenumbers: np.ndarray) -> np.ndarray:
    """M (2·nk, 2q) of :meth:`GalileanShiftMap._row_spectra` for rows C (q, n) on ``n_state``
    points with wavenumbers κ (nk,); read-only."""
    nk = wavenumbers.size
    basis = np.eye(nk)
    a = np.fft.irfft(basis, n=n_state, axis=-1) @ rows.T
    b = np.fft.irfft(1j * basis, n=n_state, axis=-1) @ rows.T
    kappa = wavenumbers[:, None]
    stacked = np.empty((2 * nk, 2 * rows.shape[0]))
    stacked[0::2] = np.hstack([a, -kappa * b])
    stacked[1::2] = np.hstack([b, kappa * a])
    stacked.setflags(write=False)
    return stacked


#: :func:`_input_tables` by (N, Δt, c, nx, W bytes, R)
_INPUT_TABLES: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _input_tables(n_steps: int, dt: float, speed: float, n_state: int, weight: np.ndarray,
                  input_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """[S; Xv] (2N, N) and Sᵀ diag(2 n W) S + 2R I (N, N) of :class:`ShiftObjective` for the
    time weights W (N,) and the input weight R: independent of the map's fields, time index
    and moments, so kept across the maps the learning loop builds at every update (the same
    products, computed once per horizon and cost); read-only."""
    key = (n_steps, dt, speed, n_state, weight.tobytes(), input_weight)
    if key not in _INPUT_TABLES:
        s_map, x_map = _shared_kinematics(n_steps, dt, speed)
        kinematics = np.ascontiguousarray(np.vstack([s_map, x_map]))
        s_part = (s_map.T * (2.0 * n_state * weight)) @ s_map + 2.0 * input_weight \
            * np.eye(n_steps)
        kinematics.setflags(write=False)
        s_part.setflags(write=False)
        if len(_INPUT_TABLES) >= 256:  # every horizon of a few costs: bounded anyway
            _INPUT_TABLES.clear()
        _INPUT_TABLES[key] = (kinematics, s_part)
    return _INPUT_TABLES[key]


@lru_cache(maxsize=32)
def _shared_kinematics(n_steps: int, dt: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`shift_kinematics`, kept for the maps rebuilt at every update (read-only)."""
    s_map, x_map = shift_kinematics(n_steps, dt, speed)
    s_map.setflags(write=False)
    x_map.setflags(write=False)
    return s_map, x_map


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
        self._set_spectra(np.fft.rfft(fields, axis=-1), fields.shape[-1], length, speed, dt)

    @classmethod
    def from_spectra(cls, spectra: np.ndarray, n_state: int, length: float, speed: float,
                     dt: float) -> GalileanShiftMap:
        """The map of the node fields whose spectra (rfft over x on ``n_state`` points) are
        ``spectra`` (N_s, nt, n_state//2+1), complex, owned by the map from then on (the
        learning loop's maps at posterior nodes: the spectra of the node fields are the same
        combination of the PCE coefficients' spectra, no transform per map); the other
        arguments as the constructor's. The Nyquist mode is dropped as there."""
        hat = np.asarray(spectra)
        if hat.ndim != 3 or hat.dtype != np.complex128 or hat.shape[-1] != n_state // 2 + 1:
            raise ValueError(f"spectra must be complex (N_s, nt, {n_state // 2 + 1}) for "
                             f"n_state = {n_state}, got {hat.dtype} {hat.shape}")
        if speed is None:
            raise ValueError("speed: the Galilean speed c is needed (a GalileanShift case's "
                             "galilean_speed)")
        out = cls.__new__(cls)
        out._set_spectra(hat, int(n_state), length, speed, dt)
        return out

    def _set_spectra(self, hat: np.ndarray, n_state: int, length: float, speed: float,
                     dt: float) -> None:
        self.n_members, self.n_times = hat.shape[:2]
        self.n_state = n_state
        self.dt = float(dt)
        self.speed = float(speed)
        self.length = float(length)
        self._hat = hat  # (N_s, nt, nx//2+1)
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
            self._cache[n_steps] = _shared_kinematics(n_steps, self.dt, self.speed)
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
        """Node states now, (N_s, nx): s_k + ũ^(j)(x − X_k, t_k)."""
        phase = self._phases(np.array([self.translation]))
        hat = self._hat[:, self.time_index] * phase
        return self.offset + np.fft.irfft(hat, n=self.n_state, axis=-1)

    def predict(self, v: np.ndarray) -> np.ndarray:
        """v (N, 1) -> node states (N, N_s, nx) at t_{k+1..k+N}."""
        u = self._check(v)
        s, x = self._offsets_translations(u)
        # the phases as powers by repeated doubling (:meth:`_phase_table`, equal to the
        # exponentials to round-off; kept for the last X, shared with the linearisation)
        shifted = self._window(len(u)) * self._phase_table(x)[:, None, :]
        return s[:, None, None] + np.fft.irfft(shifted, n=self.n_state, axis=-1)

    def vjp(self, v: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Exact (∂ predict / ∂v)ᵀ g: v (N, 1), g (N, N_s, nx) -> (N, 1)."""
        u = self._check(v)
        s, x = self._offsets_translations(u)
        shifted = self._window(len(u)) * self._phases(x)[:, None, :]
        dz_dx = np.fft.irfft(-1j * self._wavenumbers * shifted, n=self.n_state, axis=-1)
        g_s = g.sum(axis=(1, 2))
        g_x = np.einsum("ijn,ijn->i", g, dz_dx)
        s_map, x_map = self._kinematics(len(u))
        return (s_map.T @ g_s + x_map.T @ g_x)[:, None]

    def advance(self, v: np.ndarray) -> None:
        """Apply v (n_steps, 1): update the offset s and translation X, move ``time_index`` on."""
        u = self._check(v)
        s, x = self._offsets_translations(u)
        self.offset, self.translation = float(s[-1]), float(x[-1])
        self.time_index += len(u)

    def rows_jacobian(self, v: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """∂(C z_i^(j))/∂v_l for rows C (q, n), v (N, 1): returns (N, N_s, q, N).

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

    def _phase_table(self, x: np.ndarray) -> np.ndarray:
        """e^{−iκ_m X_i} (N, nx//2+1) for translations X (N,), as powers z_i^m of
        z_i = e^{−iκ_1 X_i} (κ_m = m κ_1) formed by repeated doubling (⌈log₂ nk⌉ vector
        products, each power the product of at most that many roundings; the evaluation
        and the linearisation of an SQP point share one table: kept for the last X)."""
        cached = self.__dict__.get("_phase_cache")
        if cached is not None and np.array_equal(cached[0], x):
            return cached[1]
        n_modes = self._wavenumbers.size
        table = np.empty((n_modes, x.size), dtype=np.complex128)
        table[0] = 1.0
        if n_modes > 1:
            np.exp((-1j * self._wavenumbers[1]) * x, out=table[1])
        done = 2
        while done < n_modes:  # z^(done−1+i) = z^(done−1) z^i, i = 1..width
            width = min(done - 1, n_modes - done)
            np.multiply(table[1:width + 1], table[done - 1], out=table[done: done + width])
            done += width
        phases = np.ascontiguousarray(table.T)
        self._phase_cache = (x.copy(), phases)
        return phases

    def _row_spectra(self, rows: np.ndarray) -> np.ndarray:
        """M (2·nk, 2q) with [C irfft(ŵ), C irfft(−iκŵ)] = [Re ŵ, Im ŵ] M (interleaved:
        the real view of ŵ), from (a, b) (nk, q) with C irfft(ŵ) = Re(ŵ) a + Im(ŵ) b
        (irfft is real-linear) and Re(−iκŵ) = κ Im ŵ, Im(−iκŵ) = −κ Re ŵ."""
        key = rows.tobytes() + bytes(str(rows.shape), "ascii")
        cached = getattr(self, "_row_spectra_cache", None)
        if cached is None or cached[0] != key:
            # the maps rebuilt at every update share rows, grid and period: kept per module
            shared = (key, self.n_state, self._wavenumbers.tobytes())
            stacked = _ROW_SPECTRA.get(shared)
            if stacked is None:
                stacked = _row_spectra(rows, self.n_state, self._wavenumbers)
                if len(_ROW_SPECTRA) >= 8:
                    _ROW_SPECTRA.pop(next(iter(_ROW_SPECTRA)))
                _ROW_SPECTRA[shared] = stacked
            cached = self._row_spectra_cache = (key, stacked)
        return cached[1]

    def rows_linearization(self, v: np.ndarray, rows: np.ndarray
                           ) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
        """C z_i^(j) (N, N_s, q) for rows C (q, n) at v (N, 1), and the contraction
        W (N, N_s, q) -> Σ_j W_ijq ∂(C z_i^(j))/∂v (N, q, N) of its exact Jacobian (the
        chain rule of the constraint through the moment map), both from the spectra without
        a transform back to the grid: C z_i = s_i (C 1) + Re(ŵ_i) a + Im(ŵ_i) b, ŵ_i the
        translated node spectra (:meth:`_row_spectra`, one product gives C z and C ∂z/∂X);
        ∂/∂v = (C 1) S + (C ∂z/∂X) Xv as :meth:`rows_jacobian` (equal to round-off).
        """
        u = self._check(v)
        rows = np.atleast_2d(np.asarray(rows, dtype=np.float64))
        n_rows = rows.shape[0]
        s, x = self._offsets_translations(u)
        shifted = self._window(len(u)) * self._phase_table(x)[:, None, :]  # (N, N_s, nk)
        both = shifted.view(np.float64) @ self._row_spectra(rows)  # (N, N_s, 2q)
        row_one = rows.sum(axis=1)  # (q,)
        values = s[:, None, None] * row_one + both[..., :n_rows]
        row_dx = both[..., n_rows:]  # C ∂z/∂X (N, N_s, q)
        s_map, x_map = self._kinematics(len(u))

        def contract(weights: np.ndarray) -> np.ndarray:
            w_one = weights.sum(axis=1) * row_one  # (N, q)
            w_dx = np.einsum("ijq,ijq->iq", weights, row_dx)
            return w_one[:, :, None] * s_map[:, None, :] + w_dx[:, :, None] * x_map[:, None, :]

        return values, contract

    def fused_objective_applies(self, cost: object, moments: object) -> bool:
        """:meth:`tracking_objective` needs a uniform state weight Q = q·I and a scalar R."""
        return cost.is_uniform()

    def tracking_objective(
        self, v: np.ndarray, reference: np.ndarray, cost: object, moments: object
    ) -> tuple[float, np.ndarray]:
        """J(v) of :class:`~pinnpce.smpc.control.problem.TrackingCost` and ∂J/∂v (N, 1), by
        Parseval.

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
        q, r_weight = cost.uniform_weights()  # the one cost (pinnpce.smpc.tracking_cost)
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
        phase = self._phase_table(x)[:, active]  # (N, n_active)
        shifted = mean_hat * phase
        f_hat = shifted - self._ref_hat
        f_hat[:, 0] += self.n_state * s
        w = cost.time_weights(n_steps) * q
        energy = np.einsum("k,ik->i", w_act, f_hat.real**2 + f_hat.imag**2) / self.n_state
        energy = energy + self._ref_rest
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
        # the moments are real-linear per component: taken of the real view (nt, N_s, 2·nk)
        # of the spectra (the same sums as on the complex values, several times faster)
        hat = np.ascontiguousarray(np.moveaxis(self._hat, 0, 1)).view(np.float64)
        mean_all = moments.mean(hat).view(np.complex128)  # (nt, nk)
        deviations = np.ascontiguousarray(moments.deviations(hat)).view(np.complex128)
        self.preset_moments(moments, mean_all, deviations)

    def preset_moments(self, moments: object, mean_spectra: np.ndarray,
                       deviation_spectra: np.ndarray) -> None:
        """Keep the mean spectrum ``mean_spectra`` (nt, nk) and the deviation spectra
        ``deviation_spectra`` (nt, n_dev, nk) (complex, Nyquist mode 0) of ``moments`` over
        the stored time range, as :meth:`_cache_moments` takes them from the node spectra:
        for a map whose node spectra are a known linear combination, its builder forms them
        from the combination's terms (:mod:`pinnpce.smpc.estimation.posterior_maps`)."""
        mean_all, deviations = mean_spectra, deviation_spectra
        weights_k = parseval_weights(self.n_state)  # Σ_x y² = Σ_k ω_k |ŷ_k|² / n
        trace_all = np.einsum("k,tak->t", weights_k, np.abs(deviations) ** 2) / self.n_state
        # modes where the mean spectrum vanishes (to 1e-15 relative) contribute the
        # constant Σ ω |r̂|² only: summed once per reference, not per evaluation
        magnitude = np.abs(mean_all).max(axis=0)
        active = magnitude > 1e-15 * max(float(magnitude.max()), 1e-300)
        active[0] = True
        self._moments_id = id(moments)
        self._moments_cache = (mean_all[:, active], weights_k, trace_all, active)
        self._ref_key = None

    def _newton_tables(self, n_steps: int, cost: object, moments: object) -> dict:
        """What every :class:`ShiftObjective` of a horizon, cost and moment map shares: ω m̂
        at the modes j·d (J, nt) (j = 1..J, d the gcd of the active modes; 0 where a
        multiple is inactive) and the mode-0 row (nt,), Σ_{k≥1} ω|m̂|² and ρ' tr Σ̃ per time,
        the weights (−1, κ², −κ) (3, J) of the three phase sums, [S; Xv] (2N, N), W_i and
        the v-independent Hessian part Sᵀdiag(2Wn)S + 2R I (N, N)."""
        self._cache_moments(moments)
        key = (n_steps, id(cost), self._moments_id)
        cache = self.__dict__.setdefault("_newton_cache", {})
        if key in cache and cache[key][0] is cost:
            return cache[key][1]
        mean_all, weights_k, trace_all, active = self._moments_cache
        modes = np.flatnonzero(active)[1:]
        step = int(np.gcd.reduce(modes)) if modes.size else 1
        n_powers = int(modes[-1]) // step if modes.size else 0
        weighted = np.zeros((n_powers, mean_all.shape[0]), dtype=np.complex128)  # ω_k m̂_k
        weighted[modes // step - 1] = (mean_all[:, 1:] * weights_k[modes]).T
        q, r_weight = cost.uniform_weights()
        weight = np.asarray(cost.time_weights(n_steps), dtype=np.float64) * q
        kinematics, s_part = _input_tables(n_steps, self.dt, self.speed, self.n_state, weight,
                                           float(r_weight))
        kappa = self._wavenumbers[1] * step * np.arange(1, n_powers + 1)  # κ_{jd}
        tables = {
            "modes": step * np.arange(1, n_powers + 1), "weighted_mean": weighted,
            "mean_zero": mean_all[:, 0].real,
            "mean_energy": np.einsum("k,tk->t", weights_k[modes], np.abs(mean_all[:, 1:]) ** 2),
            "variance": float(cost.variance_weight) * trace_all,
            "reduce": np.stack([-np.ones(n_powers), kappa**2, -kappa]),
            "base_wavenumber": float(self._wavenumbers[1] * step),
            "kinematics": kinematics, "weight": weight, "input_weight": r_weight,
            "s_part": s_part,
        }
        if len(cache) > 2 * self.n_times:  # every horizon of a few costs: bounded anyway
            cache.clear()
        cache[key] = (cost, tables)
        return tables

    def newton_objective(self, reference: np.ndarray, cost: object,
                         moments: object) -> ShiftObjective:
        """The separable tracking cost of this update (:class:`ShiftObjective`) for the
        reference (N, n) at t_{k+1..k+N}; needs :meth:`fused_objective_applies`."""
        return ShiftObjective(self, reference, cost, moments)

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
        q, r_weight = cost.uniform_weights()
        w = cost.time_weights(n_steps) * q
        h_x = 2.0 * w * np.einsum("k,ik->i", weights_k[active] * kappa**2,
                                  np.abs(mean_hat) ** 2) / self.n_state
        h_s = 2.0 * self.n_state * w
        s_map, x_map = self._kinematics(n_steps)
        return self._offset_hessian(n_steps, h_s) + (x_map.T * h_x) @ x_map + 2.0 * r_weight \
            * np.eye(n_steps)

    def _offset_hessian(self, n_steps: int, h_s: np.ndarray) -> np.ndarray:
        """Sᵀ diag(h_s) S (N, N) for the offset curvature h_s (N,): independent of the time
        index and the moments, kept across maps of one Δt (the learning loop builds a map
        per update)."""
        key = (n_steps, self.dt, h_s.tobytes())
        if _OFFSET_HESSIANS.get("key") != key:
            s_map = self._kinematics(n_steps)[0]
            _OFFSET_HESSIANS["key"], _OFFSET_HESSIANS["value"] = key, (s_map.T * h_s) @ s_map
        return _OFFSET_HESSIANS["value"]


class ShiftObjective:
    """The tracking cost of one update of the shift map in separable form, exact derivatives.

    With W_i = w_i q (time weight × the uniform state weight), n = nx, the mean spectrum
    m̂_ik of the uncontrolled node fields at t_{k+i}, the reference spectrum r̂_ik, Parseval
    weights ω_k and κ_k = 2πk/L, :meth:`GalileanShiftMap.tracking_objective` is exactly

        J(v) = c + Σ_i W_i n (s_i − σ_i)² + Σ_i T_i(X_i) + R Σ_i v_i²,
        σ_i = (r̂_i0 − m̂_i0)/n,   T_i(X) = −(2W_i/n) Σ_{k≥1} ω_k Re(conj(r̂_ik) m̂_ik e^{−iκ_k X}),

    c = Σ_i W_i (1/n)(Σ_{k≥1} ω_k |r̂_ik|² + Σ_{k≥1} ω_k |m̂_ik|²) + ρ' Σ_i W_i tr Σ̃_i
    (the first sum by Parseval, n Σ_x r_i(x)² − r̂_i0²), s = s₀ + S v, X = X₀ + Xv v
    (:func:`shift_kinematics`). The active modes (those where the mean spectrum is not ~0,
    :meth:`GalileanShiftMap._cache_moments`) are multiples j·d of their greatest common
    divisor d, so the phases e^{−iκ_{jd} X_i} are the powers z_i^j of z_i = e^{−iκ_d X_i},
    formed by repeated doubling (⌈log₂ J⌉ vector products, each power the product of at
    most that many roundings) instead of N·J complex exponentials; one table then gives
    T_i, T_i' and T_i'' as three real dot products per step. The exact Hessian is
    H = Sᵀ diag(2W n) S + 2R + Xvᵀ diag(T'') Xv; its first part does not depend on v (kept
    by the map per horizon and cost).

    Args:
        shift_map: the map at the update's time index.
        reference: (N, n) r_i at t_{k+1..k+N}.
        cost: the tracking cost (uniform Q = q·I, scalar R: ``fused_objective_applies``).
        moments: the moment map (``mean`` and ``deviations``).
    """

    def __init__(self, shift_map: GalileanShiftMap, reference: np.ndarray, cost: object,
                 moments: object) -> None:
        ref = np.asarray(reference, dtype=np.float64)
        n_steps = ref.shape[0]
        n = shift_map.n_state
        shared = shift_map._newton_tables(n_steps, cost, moments)
        k0 = shift_map.time_index
        window = slice(k0 + 1, k0 + 1 + n_steps)
        ref_hat = np.fft.rfft(ref, axis=-1)  # (N, nx//2+1)
        weight = shared["weight"]  # W_i (N,)
        self.n_steps = n_steps
        self.input_weight = shared["input_weight"]
        self.kinematics = shared["kinematics"]  # [S; Xv] (2N, N)
        self.s_part = shared["s_part"]
        self.x_map = shared["kinematics"][n_steps:]
        i = np.arange(1, n_steps + 1)
        self.base = np.empty(2 * n_steps)  # [s₀; X₀] of s = s₀ + S v, X = X₀ + Xv v
        self.base[:n_steps] = shift_map.offset
        self.base[n_steps:] = shift_map.translation + shift_map.speed * shift_map.dt * i \
            * shift_map.offset
        self.sigma = (ref_hat[:, 0].real - shared["mean_zero"][window]) / n
        self.s_weight = weight * n  # ½ ∂²J/∂s_i²
        ref_energy = n * np.einsum("ix,ix->i", ref, ref) - ref_hat[:, 0].real ** 2
        self.constant = float(weight @ ((ref_energy + shared["mean_energy"][window]) / n)
                              + shared["variance"][window] @ weight)
        # cross_ji = (2W_i/n) conj(r̂_ik) ω_k m̂_ik (k = j·d); with P_ji = z_i^j and
        # Q = cross ⊙ P: T_i = −Σ_j Re Q_ji, T_i' = −Σ_j κ_j Im Q_ji, T_i'' = Σ_j κ_j² Re Q_ji
        cross = np.conj(ref_hat[:, shared["modes"]]).T * shared["weighted_mean"][:, window]
        cross *= 2.0 * weight / n
        self._cross = cross  # (J, N)
        self._reduce = shared["reduce"]  # (3, J): the weights (−1, κ², −κ) of the three sums
        self._base_wavenumber = shared["base_wavenumber"]
        self._phases = np.empty(cross.shape, dtype=np.complex128)
        self._products = np.empty(cross.shape, dtype=np.complex128)
        self._sums = np.empty((3, 2 * n_steps))
        self._state = np.empty(2 * n_steps)
        self._adjoint = np.empty(2 * n_steps)

    def evaluate(self, v: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(J, ∂J/∂v (N,), T''(X) (N,)) at inputs v (N,) (class docstring)."""
        n_steps = self.n_steps
        state = self._state
        np.dot(self.kinematics, v, out=state)
        state += self.base  # [s; X]
        phases, sums = self._phases, self._sums
        n_powers = phases.shape[0]
        if n_powers:
            np.exp((-1j * self._base_wavenumber) * state[n_steps:], out=phases[0])
            done = 1
            while done < n_powers:  # z^(m+j) = z^m z^j
                width = min(done, n_powers - done)
                np.multiply(phases[:width], phases[done - 1], out=phases[done: done + width])
                done += width
            np.multiply(self._cross, phases, out=self._products)
            np.dot(self._reduce, self._products.view(np.float64), out=sums)
        else:
            sums.fill(0.0)
        t_value, t_curvature, t_slope = sums[0, 0::2], sums[1, 0::2], sums[2, 1::2]
        adjoint = self._adjoint
        ds = np.subtract(state[:n_steps], self.sigma, out=adjoint[:n_steps])
        value = (self.constant + float(self.s_weight @ (ds * ds)) + float(np.sum(t_value))
                 + self.input_weight * float(v @ v))
        ds *= 2.0 * self.s_weight
        adjoint[n_steps:] = t_slope
        grad = self.kinematics.T @ adjoint
        grad += (2.0 * self.input_weight) * v
        return value, grad, t_curvature.copy()

    def hessian(self, curvature: np.ndarray) -> np.ndarray:
        """The exact Hessian Sᵀ diag(2W n) S + 2R I + Xvᵀ diag(T'') Xv (N, N) at the point
        whose ``curvature`` T''(X) (N,) ``evaluate`` returned."""
        return self.s_part + (self.x_map.T * curvature) @ self.x_map

    def convex_hessian(self, curvature: np.ndarray) -> np.ndarray:
        """The Hessian (N, N) with every T_i'' < 0 replaced by 0: positive definite (the s-part
        and R are), the exact one where every T_i'' ≥ 0; ``curvature``: T''(X) (N,)."""
        return self.hessian(np.maximum(curvature, 0.0))
