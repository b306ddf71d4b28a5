"""The ``surrogate`` one-step map of the forced Taylor–Green vortex (eqs. NS_fx–NS_amplitude).

The forcing f = a(t)·(−sin y cos x, sin x cos y) keeps the Taylor–Green shape,
and the amplitude obeys the linear ODE A' = −2ν(ξ) A + a (eq. NS_amplitude).
By superposition the controlled amplitude at node ξ^(j) is

    A^(j)(t_k) = Ã^(j)(t_k) + F^(j)_k,
    F^(j)_{k+1} = φ_j F^(j)_k + γ_j a_k,   F^(j)_0 = 0,

where Ã^(j) is the *uncontrolled* PINN-PCE amplitude (the PINN-PCE velocity
projected on the mode by the case, :meth:`pinnpce.pdes.base.AmplitudeMode.mode_amplitude`)
and, for an input held constant over a step, φ_j = e^{−2ν_jΔt},
γ_j = (1 − φ_j)/(2ν_j) (exact; ``scheme="euler"`` uses φ_j = 1 − 2ν_jΔt,
γ_j = Δt; both :func:`pinnpce.solvers.amplitude_coefficients`, the step the plant
takes too). The prediction is affine in the inputs, so the SMPC is a convex QP.

:class:`AmplitudeODEMap` is the ``discretized`` map of the amplitude: the node states
themselves stepped by the same exact (or Euler) step, A^(j)_{k+1} = φ_j A^(j)_k + γ_j a_k,
from any current node states (:meth:`AmplitudeODEMap.set_current`: a measured-state loop
re-anchors them to the state estimate at every update); the surrogate enters through the
node states and, in the learning loop, the posterior of ν.

Beyond the surrogate's time window [0, T] the uncontrolled amplitude is
continued by the same ODE, Ã^(j)(t) = Ã^(j)(T) e^{−2ν_j (t − T)}, so a
prediction horizon may run past T (the paper's N_p = 15 at the last updates
does).
"""

from __future__ import annotations

import numpy as np

from pinnpce.solvers.closed_forms import amplitude_coefficients

__all__ = ["TaylorGreenAmplitudeMap", "AmplitudeODEMap"]


#: (max(i−1−l, 0) (N, N) and i−1−l ≥ 0 (N, 1, N)) by N: the Toeplitz pattern of input_gain
_LAGS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _lags(n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The lag table of :meth:`TaylorGreenAmplitudeMap.input_gain` for N = ``n_steps``: the
    clipped lags i−1−l (N, N) and the causal mask (N, 1, N), made once per N."""
    found = _LAGS.get(n_steps)
    if found is None:
        lag = np.arange(1, n_steps + 1)[:, None] - 1 - np.arange(n_steps)[None, :]
        found = _LAGS[n_steps] = (np.maximum(lag, 0), lag[:, None, :] >= 0)
        for table in found:
            table.setflags(write=False)
    return found


class TaylorGreenAmplitudeMap:
    """Controlled Taylor–Green amplitudes at the nodes: uncontrolled surrogate + forced response.

    Args:
        uncontrolled: (N_s, nt) uncontrolled amplitudes Ã^(j)(t_k), t_k = k·dt.
        nu: (N_s,) viscosity at each node.
        dt: control step (= spacing of the field time grid).
        scheme: ``"exact"`` (zero-order-hold solution) or ``"euler"`` (forward Euler).
    """

    n_inputs = 1
    n_state = 1

    def __init__(
        self, uncontrolled: np.ndarray, nu: np.ndarray, dt: float, scheme: str = "exact"
    ) -> None:
        amp = np.asarray(uncontrolled, dtype=np.float64)
        nu = np.asarray(nu, dtype=np.float64)
        if amp.ndim != 2 or nu.shape != (amp.shape[0],):
            raise ValueError(
                f"uncontrolled must be (N_s, nt) and nu (N_s,), got {amp.shape}, {nu.shape}"
            )
        self.n_members, self.n_times = amp.shape
        self.dt = float(dt)
        self.nu = nu
        self.uncontrolled = amp
        self.phi, self.gamma = amplitude_coefficients(nu, dt, scheme)
        self._decay = np.exp(-2.0 * nu * dt)
        # input_gain's arrays by n_steps, valid for the (phi, gamma) they were built from: one
        # entry per horizon length, so predicting the applied inputs (a shorter horizon)
        # between updates does not evict the update's gain (the dense route keys on it)
        self._gain_cache: tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]] | None = None
        self._powers_cache: tuple | None = None  # (n_steps, phi, φ^i (N, N_s)) of affine_offset
        # (≥ nt, N_s) Ã(t_k), continued past T, and the ``uncontrolled`` array it was made
        # from (re-anchoring, AmplitudeODEMap.set_current, binds a new one)
        self._continued = np.ascontiguousarray(amp.T)
        self._continued_from = amp
        self.reset()

    def reset(self) -> None:
        self.time_index = 0
        self.forced = np.zeros(self.n_members)

    def steps_available(self) -> int | None:
        return None

    def uncontrolled_at(self, k: np.ndarray) -> np.ndarray:
        """Ã^(j)(t_k) for integer k (n,), continued past T by the ODE; returns (n, N_s)."""
        k = np.asarray(k)
        last = self.n_times - 1
        inside = self.uncontrolled[:, np.minimum(k, last)].T
        extra = np.maximum(k - last, 0)[:, None]
        return inside * self._decay[None, :] ** extra

    def current(self) -> np.ndarray:
        """Node states now, (N_s, 1): Ã^(j)(t_k) + F^(j)_k."""
        return (self.uncontrolled_at(np.array([self.time_index]))[0] + self.forced)[:, None]

    def affine(self, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """(offset (N, N_s, 1), G (N, N_s, 1, N)) for the current state, N = ``n_steps``."""
        i = np.arange(1, n_steps + 1)
        powers = self.phi[None, :] ** i[:, None]  # (N, N_s) φ^i
        offset = self.uncontrolled_at(self.time_index + i) + powers * self.forced[None, :]
        return offset[:, :, None], self.input_gain(n_steps)

    def affine_offset(self, n_steps: int, out: np.ndarray) -> np.ndarray:
        """The offset of :meth:`affine`, Ã^(j)(t_{k+i}) + φ_j^i F^(j)_k, written into ``out``
        (N, N_s, 1) (the same numbers, bit for bit); returns ``out``.

        The continued uncontrolled amplitudes and the powers φ^i are tables kept between
        calls (grown or rebuilt only when the horizon outgrows them, or ``uncontrolled`` or
        ``phi`` is rebound, as re-anchoring does), so a call allocates nothing otherwise.
        """
        if not out.flags.c_contiguous or out.size != n_steps * self.n_members:
            raise ValueError(f"affine_offset: out must be a C-contiguous ({n_steps}, "
                             f"{self.n_members}, 1) array, got {out.shape}")
        cached = self._powers_cache
        if cached is None or cached[0] != n_steps or cached[1] is not self.phi:
            powers = self.phi[None, :] ** np.arange(1, n_steps + 1)[:, None]
            cached = self._powers_cache = (n_steps, self.phi, powers)
        end = self.time_index + 1 + n_steps
        if self._continued_from is not self.uncontrolled:  # rebound: a new table
            self._continued = np.ascontiguousarray(
                self.uncontrolled_at(np.arange(max(end, self.n_times))))
            self._continued_from = self.uncontrolled
        elif end > self._continued.shape[0]:  # continue Ã past T by the ODE (uncontrolled_at)
            self._continued = np.ascontiguousarray(
                self.uncontrolled_at(np.arange(max(end, 2 * self._continued.shape[0]))))
        flat = out.reshape(n_steps, self.n_members)
        np.multiply(cached[2], self.forced, out=flat)
        np.add(self._continued[self.time_index + 1: end], flat, out=flat)
        return out

    def input_gain(self, n_steps: int) -> np.ndarray:
        """G (N, N_s, 1, N): ∂A_{k+i}/∂a_{k+l} = φ^(i−1−l) γ for l ≤ i−1, else 0.

        It depends on neither the state nor the time index, so it is computed once per
        n_steps (every length asked for is kept) and the same (read-only) array is returned
        until ``phi`` or ``gamma`` is rebound; consumers may cache what they derive from it
        by identity.
        """
        cached = self._gain_cache
        if cached is None or cached[0] is not self.phi or cached[1] is not self.gamma:
            cached = self._gain_cache = (self.phi, self.gamma, {})
        gain = cached[2].get(n_steps)
        if gain is not None:
            return gain
        lag, causal = _lags(n_steps)
        table = self.phi[None, :] ** np.arange(n_steps)[:, None]  # (N, N_s) φ^k
        gain = np.where(causal, table[lag].transpose(0, 2, 1) * self.gamma[None, :, None],
                        0.0)[:, :, None, :]  # (N, N_s, 1, N)
        gain.setflags(write=False)
        cached[2][n_steps] = gain
        return gain

    def predict(self, v: np.ndarray) -> np.ndarray:
        """v (N, 1) -> node amplitudes (N, N_s, 1) at t_{k+1..k+N}."""
        v = self._check(v)
        offset, gain = self.affine(len(v))
        return offset + gain @ v[:, 0]

    def vjp(self, v: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Exact (∂ predict / ∂v)ᵀ g: v (N, 1), g (N, N_s, 1) -> (N, 1)."""
        v = self._check(v)
        _, gain = self.affine(len(v))
        return np.einsum("ijn,ijnl->l", g, gain)[:, None]

    def advance(self, v: np.ndarray) -> None:
        """Apply v (n_steps, 1) to the forced response and move ``time_index`` on."""
        v = self._check(v)
        for a in v[:, 0]:
            self.forced = self.phi * self.forced + self.gamma * a
        self.time_index += len(v)

    def _check(self, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 1:
            raise ValueError(f"v must be (N, 1) for the scalar amplitude input, got {v.shape}")
        return v


class AmplitudeODEMap(TaylorGreenAmplitudeMap):
    """The ``discretized`` amplitude map: node states stepped by eq. NS_amplitude (module doc).

    Args:
        initial: (N_s,) node amplitudes now (the PINN-PCE node amplitudes at t = 0).
        nu: (N_s,) viscosity at each node.
        dt: control step; scheme: ``"exact"`` or ``"euler"``.
        n_times: time points the map covers (its horizon is n_times − 1 steps).
    """

    def __init__(self, initial: np.ndarray, nu: np.ndarray, dt: float, scheme: str = "exact",
                 n_times: int = 2) -> None:
        a0 = np.asarray(initial, dtype=np.float64).reshape(-1)
        phi, _ = amplitude_coefficients(np.asarray(nu, dtype=np.float64), dt, scheme)
        free = a0[:, None] * phi[:, None] ** np.arange(int(n_times))[None, :]
        self._free = free                     # the un-anchored trajectory reset() restores
        super().__init__(free, nu, dt, scheme)

    def reset(self) -> None:
        """Back to t = 0 and to the node states the map was built from (undoes
        :meth:`set_current`, so one map serves plant after plant)."""
        super().reset()
        self.uncontrolled = self._free

    def set_current(self, states: np.ndarray) -> None:
        """Re-anchor: the node states now are ``states`` (N_s, 1); the unforced trajectory from
        here on is their free decay A φ^i (the forced response restarts at 0)."""
        a = np.asarray(states, dtype=np.float64).reshape(-1)
        if a.shape != (self.n_members,):
            raise ValueError(f"states must be (N_s, 1) = ({self.n_members}, 1), got "
                             f"{np.shape(states)}")
        k = self.time_index
        free = self.uncontrolled.copy()
        free[:, k:] = a[:, None] * self.phi[:, None] ** np.arange(self.n_times - k)[None, :]
        self.uncontrolled = free
        self.forced = np.zeros(self.n_members)
