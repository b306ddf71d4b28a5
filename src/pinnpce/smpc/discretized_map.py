"""The ``discretized`` one-step map: the 1D PDE stepped at every node, m actuators of any shape.

F(z, v, ξ^(j)) advances the node state z^(j) (nx,) by one control step Δt of

    u_t + c u u_x = 𝓛_ν u + Σ_k v_k b_k(x),     (eq. controlled_discrete_dynamics)

with the input held constant over the step, b_k (m, nx) the actuator shape
functions, by ``substeps`` integrating-factor RK4 steps of the Fourier
pseudo-spectral discretisation of :mod:`pinnpce.solvers.spectral1d` (same
symbol, same 2/3 dealiasing; the paper's forward Euler is an option,
``scheme="euler"``, for fidelity comparisons only: it is unstable for the KdV
dispersion and for advection at any step). The whole horizon is one
torch float64 graph, so the gradient of any function of the predicted node
states with respect to the whole input sequence is exact (reverse-mode
autograd through every step).

Shapes: node states (N_s, nx); inputs v (N, m); predictions (N, N_s, nx).
"""

from __future__ import annotations

import numpy as np
import torch

from pinnpce.pdes.base import PDECase
from pinnpce.solvers.spectral1d import spectral_model

__all__ = ["SpectralStepMap", "actuator_shapes"]


def actuator_shapes(kind: str, count: int, x: np.ndarray, length: float,
                    width: float | None = None) -> np.ndarray:
    """Shape functions b_k(x), (m, nx).

    ``uniform``: b = 1 (m = 1, the paper's U(t)); ``fourier``: 1, cos(2πx/L), sin(2πx/L),
    cos(4πx/L), … (the first ``count`` real Fourier modes); ``bumps``: periodic Gaussians
    exp(−d(x, x_k)²/(2w²)) centred at x_k = (k + 1/2) L/m, w = ``width`` (default L/(2m)),
    d the periodic distance.
    """
    x = np.asarray(x, dtype=np.float64)
    if kind == "uniform":
        return np.ones((1, x.size))
    if int(count) < 1:
        raise ValueError(f"smpc.actuators.count must be >= 1, got {count}")
    if kind == "fourier":
        rows = [np.ones_like(x)]
        mode = 1
        while len(rows) < count:
            rows.append(np.cos(2 * np.pi * mode * x / length))
            if len(rows) < count:
                rows.append(np.sin(2 * np.pi * mode * x / length))
            mode += 1
        return np.asarray(rows)
    if kind == "bumps":
        w = width if width is not None else length / (2 * count)
        centres = (np.arange(count) + 0.5) * length / count
        d = np.abs(x[None, :] - centres[:, None])
        d = np.minimum(d, length - d)
        return np.exp(-0.5 * (d / w) ** 2)
    raise ValueError(f"smpc.actuators.kind must be uniform, fourier or bumps, got {kind!r}")


class SpectralStepMap:
    """Node states advanced by the pseudo-spectral IF-RK4 step with actuator forcing.

    Args:
        case: Burgers or KdV (symbol and flux from :func:`spectral_model`).
        initial: (N_s, nx) node states at k = 0 (the PINN-PCE node fields at t = 0).
        nu: (N_s,) physical parameter at the nodes.
        shapes: (m, nx) actuator shapes b_k.
        dt: control step; substeps: IF-RK4 steps per control step.
        n_times: steps the problem covers (``steps_available`` counts down from it).
        scheme: ``"ifrk4"`` (default, stable for the stiff/dispersive linear part) or
            ``"euler"`` (the paper's forward Euler, v̂⁺ = v̂ + h(L̂v̂ + N̂(v̂)): unstable for KdV
            dispersion and for advection at any step, only for fidelity comparisons).
    """

    #: ``tracking_objective`` needs moment maps with a projection matrix (PCEMoments)
    fused_moments = "projection"

    def __init__(self, case: PDECase, initial: np.ndarray, nu: np.ndarray, shapes: np.ndarray,
                 dt: float, substeps: int = 1, n_times: int | None = None,
                 scheme: str = "ifrk4") -> None:
        model = spectral_model(case)
        init = np.asarray(initial, dtype=np.float64)
        if init.ndim != 2:
            raise ValueError(f"initial node states must be (N_s, nx), got {init.shape}")
        self.n_members, self.n_state = init.shape
        shapes = np.atleast_2d(np.asarray(shapes, dtype=np.float64))
        if shapes.shape[1] != self.n_state:
            raise ValueError(f"actuator shapes must be (m, nx={self.n_state}), got {shapes.shape}")
        self.n_inputs = shapes.shape[0]
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.n_times = n_times
        length = float(case.lengths[0])
        nk = self.n_state // 2 + 1
        modes = np.arange(nk)
        k = 2 * np.pi / length * modes
        k_odd = k.copy()
        k_odd[-1] = 0.0
        dealias = modes < self.n_state / 3.0
        h = self.dt / self.substeps
        symbol = model.linear_symbol(k, k_odd, np.asarray(nu, dtype=np.float64)[:, None])
        if scheme not in ("ifrk4", "euler"):
            raise ValueError(f"smpc.map_scheme must be 'ifrk4' or 'euler', got {scheme!r}")
        self.scheme = scheme
        self._symbol = torch.from_numpy(symbol)
        self._E = torch.from_numpy(np.exp(h * symbol))
        self._E2 = torch.from_numpy(np.exp(0.5 * h * symbol))
        self._flux = torch.from_numpy(-0.5 * model.flux_coefficient * 1j * k_odd * dealias)
        self._dealias = torch.from_numpy(dealias.astype(np.float64))
        self._shapes_hat = torch.from_numpy(np.fft.rfft(shapes, axis=-1))  # (m, nk)
        self._h = h
        self._initial = torch.from_numpy(np.fft.rfft(init, axis=-1))
        self.reset()

    def reset(self) -> None:
        self.time_index = 0
        self._state = self._initial.clone()

    def steps_available(self) -> int | None:
        return None if self.n_times is None else self.n_times - 1 - self.time_index

    def _nonlinear(self, v_hat: torch.Tensor, f_hat: torch.Tensor) -> torch.Tensor:
        u = torch.fft.irfft(v_hat * self._dealias, n=self.n_state, dim=-1)
        return self._flux * torch.fft.rfft(u * u, dim=-1) + f_hat

    def _step(self, v_hat: torch.Tensor, f_hat: torch.Tensor) -> torch.Tensor:
        if self.scheme == "euler":
            for _ in range(self.substeps):
                v_hat = v_hat + self._h * (self._symbol * v_hat + self._nonlinear(v_hat, f_hat))
            return v_hat
        E, E2, h, N = self._E, self._E2, self._h, self._nonlinear
        for _ in range(self.substeps):
            k1 = N(v_hat, f_hat)
            k2 = N(E2 * (v_hat + 0.5 * h * k1), f_hat)
            k3 = N(E2 * v_hat + 0.5 * h * k2, f_hat)
            k4 = N(E * v_hat + h * E2 * k3, f_hat)
            v_hat = E * v_hat + (h / 6.0) * (E * k1 + 2.0 * E2 * (k2 + k3) + k4)
        return v_hat

    def _rollout(self, v: torch.Tensor) -> torch.Tensor:
        forcing = v.to(torch.complex128) @ self._shapes_hat  # (N, nk)
        state = self._state
        out = []
        for i in range(v.shape[0]):
            state = self._step(state, forcing[i])
            out.append(state)
        return torch.stack(out)  # (N, N_s, nk)

    def _check(self, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != self.n_inputs:
            raise ValueError(f"v must be (N, m={self.n_inputs}), got {v.shape}")
        available = self.steps_available()
        if available is not None and v.shape[0] > available:
            raise ValueError(f"horizon of {v.shape[0]} steps from k={self.time_index} exceeds "
                             f"the {available} steps of the problem")
        return v

    def current(self) -> np.ndarray:
        return torch.fft.irfft(self._state, n=self.n_state, dim=-1).numpy()

    def predict(self, v: np.ndarray) -> np.ndarray:
        v = self._check(v)
        with torch.no_grad():
            hat = self._rollout(torch.from_numpy(v))
            return torch.fft.irfft(hat, n=self.n_state, dim=-1).numpy()

    def vjp(self, v: np.ndarray, g: np.ndarray) -> np.ndarray:
        v_t = torch.from_numpy(self._check(v)).requires_grad_(True)
        with torch.enable_grad():
            z = torch.fft.irfft(self._rollout(v_t), n=self.n_state, dim=-1)
            (z * torch.from_numpy(np.asarray(g, dtype=np.float64))).sum().backward()
        return v_t.grad.numpy().copy()

    def tracking_objective(self, v: np.ndarray, reference: np.ndarray, cost: object,
                           moments: object) -> tuple[float, np.ndarray]:
        """J(v) of :class:`~pinnpce.smpc.problem.TrackingCost` and ∂J/∂v (N, m) in one
        forward/backward pass (PCE moments as the linear maps Π of eq. smpc_coeff_dyn)."""
        v_t = torch.from_numpy(self._check(v)).requires_grad_(True)
        proj = torch.from_numpy(np.asarray(moments.projection))  # (N_P, N_s)
        zero = int(moments.basis.zero_index)
        keep = [a for a in range(proj.shape[0]) if a != zero]
        n_steps = v_t.shape[0]
        w = torch.from_numpy(np.asarray(cost.time_weights(n_steps), dtype=np.float64))[:, None]
        q = torch.from_numpy(np.broadcast_to(np.asarray(cost.state_weight, dtype=np.float64),
                                             (self.n_state,)).copy())
        r = torch.from_numpy(np.broadcast_to(np.asarray(cost.input_weight, dtype=np.float64),
                                             (self.n_inputs,)).copy())
        ref = torch.from_numpy(np.asarray(reference, dtype=np.float64)[:n_steps])
        with torch.enable_grad():
            z = torch.fft.irfft(self._rollout(v_t), n=self.n_state, dim=-1)  # (N, N_s, n)
            coeff = torch.einsum("aj,ijn->ian", proj, z)
            err = coeff[:, zero] - ref
            dev = coeff[:, keep]
            value = (torch.sum(w * q * err**2)
                     + cost.variance_weight * torch.sum(w[:, :, None] * q * dev**2)
                     + torch.sum(r * v_t**2))
            value.backward()
        return float(value.detach()), v_t.grad.numpy().copy()

    def advance(self, v: np.ndarray) -> None:
        v = self._check(v)
        with torch.no_grad():
            hat = self._rollout(torch.from_numpy(v))
        self._state = hat[-1].clone()
        self.time_index += len(v)
