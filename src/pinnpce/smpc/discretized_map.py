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

The fast update (``smpc.optimizer: gauss_newton``, :mod:`pinnpce.smpc.gauss_newton`) uses
:class:`LinearizedRollout` instead: the same step in numpy float64 with hand-written exact
tangents and adjoints (tested against autograd to 1e-10), and
:meth:`SpectralStepMap.linear_preconditioner`, the exact Gauss–Newton Hessian of the
linear part of the step.

Shapes: node states (N_s, nx); inputs v (N, m); predictions (N, N_s, nx).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.sparse.csgraph
import torch

from pinnpce.pdes.base import PDECase
from pinnpce.solvers.exponential import advance_semilinear
from pinnpce.solvers.spectral1d import spectral_model

__all__ = ["SpectralStepMap", "LinearizedRollout", "actuator_shapes"]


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


#: grids up to this size apply the stage transforms of LinearizedRollout as real matrices
#: (two small matmuls beat two FFT calls there); larger grids use numpy's FFT
MATRIX_TRANSFORM_MAX_NX = 128


def _stage_transforms(npd: dict, n: int) -> dict:
    """The four real-linear maps of a flux stage, as functions of the half spectrum.

    ``to_u``: ŵ ↦ irfft(d ŵ); ``flux_of``: y ↦ f̂_c rfft(y); ``adj_in``: ḡ ↦ irfft(conj(f̂_c)
    ḡ / c); ``adj_out``: y ↦ d c rfft(y). For n ≤ :data:`MATRIX_TRANSFORM_MAX_NX` each is a
    real matrix acting on the interleaved (Re, Im) view of the complex array (same map,
    built by applying the FFT form to the unit vectors).
    """
    dl, fl, c = npd["dealias"], npd["flux"], npd["c"]
    fft = {
        "to_u": lambda w: np.fft.irfft(w * dl, n=n, axis=-1),
        "flux_of": lambda y: fl * np.fft.rfft(y, axis=-1),
        "adj_in": lambda g: np.fft.irfft(np.conj(fl) * g / c, n=n, axis=-1),
        "adj_out": lambda y: dl * c * np.fft.rfft(y, axis=-1),
    }
    if n > MATRIX_TRANSFORM_MAX_NX:
        return fft
    nk = n // 2 + 1
    unit_c = np.eye(nk, dtype=np.complex128)
    spec_in = np.empty((nk, 2, nk), dtype=np.complex128)  # interleaved basis Re, Im
    spec_in[:, 0] = unit_c
    spec_in[:, 1] = 1j * unit_c
    spec_in = spec_in.reshape(2 * nk, nk)
    mats = {
        "to_u": fft["to_u"](spec_in),  # (2nk, n)
        "adj_in": fft["adj_in"](spec_in),
        "flux_of": fft["flux_of"](np.eye(n)).view(np.float64),  # (n, 2nk)
        "adj_out": fft["adj_out"](np.eye(n)).view(np.float64),
    }
    to_u, adj_in = mats["to_u"], mats["adj_in"]
    flux_of, adj_out = mats["flux_of"], mats["adj_out"]
    return {
        "to_u": lambda w: np.ascontiguousarray(w).view(np.float64) @ to_u,
        "adj_in": lambda g: np.ascontiguousarray(g).view(np.float64) @ adj_in,
        "flux_of": lambda y: (y @ flux_of).view(np.complex128),
        "adj_out": lambda y: (y @ adj_out).view(np.complex128),
    }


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
        # numpy copies for the hand-written tangent/adjoint of LinearizedRollout
        self._np = {"E": np.exp(h * symbol), "E2": np.exp(0.5 * h * symbol), "L": symbol,
                    "flux": -0.5 * model.flux_coefficient * 1j * k_odd * dealias,
                    "dealias": dealias.astype(np.float64),
                    "shapes_hat": np.fft.rfft(shapes, axis=-1)}
        # Parseval weights of the half spectrum: Σ_x y² = Σ_κ c_κ |ŷ_κ|² / nx
        c = np.full(nk, 2.0)
        c[0] = 1.0
        if self.n_state % 2 == 0:
            c[-1] = 1.0
        self._np["c"] = c
        self._np.update(_stage_transforms(self._np, self.n_state))
        self._lin_hessian: dict[tuple, tuple[np.ndarray, list]] = {}
        self.reset()

    def reset(self) -> None:
        self.time_index = 0
        self._state = self._initial.clone()
        self._last_rollout: LinearizedRollout | None = None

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
        # the solvers' IF-RK4 loop is plain arithmetic, so it steps torch tensors as well
        return advance_semilinear(self._nonlinear, v_hat, (self._E, self._E2), self._h, f_hat,
                                  self.substeps, "ifrk4")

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

    def linearize(self, v: np.ndarray) -> LinearizedRollout:
        """The rollout of v (N, m) from the current node states, in numpy float64, with the
        stage fields kept for exact tangents (JVP) and adjoints (VJP) of the same step.

        Receding horizon: when the map has been advanced by r steps since the last
        linearized rollout, along that rollout's own first r inputs (bitwise the same node
        states), and v begins with that rollout's remaining inputs (the shifted warm plan),
        those steps are taken from it and only the new tail is stepped.
        """
        v = self._check(v)
        lin = LinearizedRollout(self, v, previous=self._last_rollout)
        self._last_rollout = lin
        return lin

    def linear_gauss_newton_hessian(self, n_steps: int, cost: object, moments: object
                                    ) -> np.ndarray:
        """Gauss–Newton Hessian H_lin (N·m, N·m) of the tracking cost for the linear part only.

        With the flux term dropped, node j's Fourier mode κ responds to v_{i,k} at step
        t > i by G_j(κ, t−1−i) b̂_k(κ), G(l) = a^l β (a = one control step of the linear
        symbol, β the step's response to a constant unit forcing; IF-RK4: per substep
        e^{hL} and h/6 (e^{hL} + 4 e^{hL/2} + 1)). With M = Πᵀ diag(1, ρ', …) Π (S, S),
        q̄ the mean state weight, c_κ the half-spectrum Parseval weights and w_t the
        time weights,

            H_lin = 2 q̄/n Σ_κ c_κ Re[conj(b̂_k(κ)) b̂_k'(κ) T_κ(i, i')] + 2 R,
            T_κ(i, i') = Σ_{t > max(i, i')} w_t Σ_{jj'} M_jj' conj(G_j(κ, t−1−i)) G_j'(κ, t−1−i').

        T depends on (N − i, N − i') only, so the matrix of the longest horizon, ordered by
        steps-to-go, holds every shorter one as its leading block (one Cholesky for all;
        see :meth:`linear_preconditioner`). Independent of the state and the inputs: a
        fixed preconditioner of the Gauss–Newton controller (:mod:`pinnpce.smpc.gauss_newton`).
        """
        chol_order = self._lin_hessian_full(n_steps, cost, moments)[0]
        nm = n_steps * self.n_inputs
        perm = self._reverse_perm(n_steps)
        return chol_order[:nm, :nm][np.ix_(perm, perm)]

    def linear_preconditioner(self, n_steps: int, cost: object, moments: object):  # noqa: ANN201
        """x ↦ H_lin⁻¹ x (N·m,) for a horizon of n_steps.

        H_lin couples two actuators only where their shapes share a Fourier mode, so it is
        block diagonal over the groups of actuators connected that way (Fourier modes: the
        cos/sin pair of one wavenumber; bumps: one group). Each group's block is factored
        once for the longest horizon in steps-to-go order; a shorter horizon uses the
        leading block of the same factor.
        """
        _, blocks = self._lin_hessian_full(n_steps, cost, moments)
        m = self.n_inputs
        perm = self._reverse_perm(n_steps)
        inverse = np.empty_like(perm)
        inverse[perm] = np.arange(perm.size)
        parts = []
        for comp, chol in blocks:
            idx = (np.arange(n_steps)[:, None] * m + comp[None, :]).reshape(-1)
            parts.append((idx, np.asfortranarray(chol[:idx.size, :idx.size])))

        def solve(x: np.ndarray) -> np.ndarray:
            ordered = np.asarray(x, dtype=np.float64)[inverse]
            y = np.empty_like(ordered)
            for idx, factor in parts:
                y[idx] = scipy.linalg.cho_solve((factor, True), ordered[idx], check_finite=False)
            return y[perm]

        return solve

    def _reverse_perm(self, n_steps: int) -> np.ndarray:
        """perm with natural[(i, k)] = ordered[perm[(i, k)]], ordered index (N−1−i)·m + k."""
        m = self.n_inputs
        i, k = np.divmod(np.arange(n_steps * m), m)
        return (n_steps - 1 - i) * m + k

    def _actuator_groups(self) -> list[np.ndarray]:
        """Actuator indices connected by a shared Fourier mode (connected components)."""
        mag = np.abs(self._np["shapes_hat"])
        coupling = mag @ mag.T
        linked = coupling > 1e-12 * coupling.max()
        _, labels = scipy.sparse.csgraph.connected_components(linked, directed=False)
        return [np.flatnonzero(labels == g) for g in np.unique(labels)]

    def _lin_hessian_full(self, n_steps: int, cost: object, moments: object
                          ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        n_max = int(n_steps)  # the first (longest) horizon; a longer one recomputes
        key = (np.asarray(cost.state_weight, dtype=np.float64).tobytes(),
               np.asarray(cost.input_weight, dtype=np.float64).tobytes(),
               float(cost.variance_weight), float(cost.terminal_factor),
               np.asarray(moments.projection, dtype=np.float64).tobytes(),
               int(moments.basis.zero_index))
        cached = self._lin_hessian.get(key)
        if cached is not None and cached[0].shape[0] >= n_steps * self.n_inputs:
            return cached
        h_full = self._linear_hessian_ordered(n_max, cost, moments)
        m = self.n_inputs
        blocks = []
        for comp in self._actuator_groups():
            idx = (np.arange(n_max)[:, None] * m + comp[None, :]).reshape(-1)
            blocks.append((comp, np.linalg.cholesky(h_full[np.ix_(idx, idx)])))
        self._lin_hessian[key] = (h_full, blocks)
        return h_full, blocks

    def _linear_hessian_ordered(self, n_max: int, cost: object, moments: object) -> np.ndarray:
        npd = self._np
        bhat = npd["shapes_hat"]  # (m, nk)
        active = np.flatnonzero(np.sum(np.abs(bhat) ** 2, axis=0)
                                > 1e-24 * max(np.max(np.abs(bhat) ** 2), 1e-300))
        if self.scheme == "euler":
            a_sub, phi = 1.0 + self._h * npd["L"], self._h * np.ones_like(npd["L"])
        else:
            a_sub, phi = npd["E"], self._h / 6.0 * (npd["E"] + 4.0 * npd["E2"] + 1.0)
        a_sub, phi = a_sub[:, active], phi[:, active]  # (S, K)
        a_step = a_sub ** self.substeps
        beta = phi * sum(a_sub ** p for p in range(self.substeps))
        lags = np.arange(n_max)
        g = a_step[:, :, None] ** lags * beta[:, :, None]  # (S, K, lag)
        proj = np.asarray(moments.projection, dtype=np.float64)
        zero = int(moments.basis.zero_index)
        d = np.full(proj.shape[0], float(cost.variance_weight))
        d[zero] = 1.0
        lam, vec = np.linalg.eigh(proj.T @ (d[:, None] * proj))  # M = V Λ Vᵀ (S, S)
        lam = np.maximum(lam, 0.0)
        g_l = np.einsum("jl,jkt->lkt", vec * np.sqrt(lam), g)  # (S, K, lag)
        # P[l, κ, u, a] = G_l(κ, a−1−u) for u ≤ a−1 (u = steps before the end, a = steps to go)
        u = np.arange(n_max)[:, None]
        a = np.arange(1, n_max + 1)[None, :]
        lag = a - 1 - u
        valid = lag >= 0
        p = np.where(valid, g_l[:, :, np.clip(lag, 0, None)], 0.0)  # (S, K, u, a)
        w_end = np.asarray(cost.time_weights(n_max), dtype=np.float64)[::-1]  # w at u = 0, 1, …
        pw = p * np.sqrt(w_end)[None, None, :, None]
        t_mat = np.einsum("lkua,lkub->kab", pw.conj(), pw, optimize=True)  # (K, a, a')
        q_bar = float(np.mean(np.asarray(cost.state_weight, dtype=np.float64)))
        scale = 2.0 * q_bar / self.n_state * npd["c"][active]
        b = bhat[:, active]  # (m, K)
        h = np.einsum("k,kab,ck,dk->acbd", scale, t_mat, b.conj(), b, optimize=True).real
        m = self.n_inputs
        h = h.reshape(n_max * m, n_max * m)
        r = np.broadcast_to(np.asarray(cost.input_weight, dtype=np.float64), (m,))
        h[np.diag_indices_from(h)] += 2.0 * np.tile(r, n_max)
        return 0.5 * (h + h.T)

    def advance(self, v: np.ndarray) -> None:
        """Apply v (r, m): the node states move on by the numpy rollout (the same step as the
        torch graph, to round-off; exactly the states :meth:`linearize` computes)."""
        v = self._check(v)
        lin = LinearizedRollout(self, v)
        self._state = torch.from_numpy(lin.hats[-1].copy())
        self.time_index += len(v)


class LinearizedRollout:
    """One numpy rollout of :class:`SpectralStepMap` with exact tangent and adjoint maps.

    Forward: z_t (N, S, n) for the inputs v (N, m) from the map's current node states,
    the same IF-RK4 (or Euler) steps as the torch graph. With N̂(ŵ) = f̂_c rfft(u²),
    u = irfft(d ŵ) (f̂_c the flux factor, d the 2/3 mask), the tangent of a stage is
    N̂'(ŵ)δŵ = f̂_c rfft(2 u irfft(d δŵ)) and its adjoint (half-spectrum cotangents,
    ḡ = ∂/∂Re + i ∂/∂Im, c_κ the Parseval weights) δŵ̄ = d c rfft(2 u irfft(conj(f̂_c) ḡ / c));
    irfft's adjoint is (c/n) rfft, rfft's is n irfft(·/c). The stage fields u are stored
    (N, substeps, 4, S, n), so :meth:`jvp` (batched over directions) and :meth:`vjp`
    are exact derivatives of :attr:`states` (float64 round-off).
    """

    def __init__(self, step_map: SpectralStepMap, v: np.ndarray,
                 previous: LinearizedRollout | None = None) -> None:
        self.map = step_map
        self.v = np.asarray(v, dtype=np.float64)
        self.start = step_map.time_index
        npd = step_map._np
        self._n = step_map.n_state
        self._npd = npd
        n_steps = self.v.shape[0]
        # element-wise sums in a fixed order: the same input row gives bitwise the same forcing
        forcing = np.einsum("im,mk->ik", self.v.astype(np.complex128), npd["shapes_hat"])
        state = step_map._state.numpy().copy()
        stages_per = 1 if step_map.scheme == "euler" else 4
        self._u = np.empty((n_steps, step_map.substeps, stages_per, *state.shape[:-1], self._n))
        self.hats = np.empty((n_steps, *state.shape), dtype=np.complex128)
        self.reused_steps = self._reuse(previous, state)
        if self.reused_steps:
            state = self.hats[self.reused_steps - 1].copy()
        for i in range(self.reused_steps, n_steps):
            state = self._step(state, forcing[i], self._u[i])
            self.hats[i] = state
        self.states = np.fft.irfft(self.hats, n=self._n, axis=-1)  # (N, S, n)

    def _reuse(self, previous: LinearizedRollout | None, state: np.ndarray) -> int:
        """Copy the steps shared with ``previous`` (see SpectralStepMap.linearize); count."""
        if previous is None or previous.map is not self.map:
            return 0
        shift = self.start - previous.start
        count = min(self.v.shape[0], previous.v.shape[0] - shift)
        if shift < 1 or count < 1:
            return 0
        if not (np.array_equal(state, previous.hats[shift - 1])
                and np.array_equal(self.v[:count], previous.v[shift:shift + count])):
            return 0
        self.hats[:count] = previous.hats[shift:shift + count]
        self._u[:count] = previous._u[shift:shift + count]
        return count

    def _nl(self, w: np.ndarray, store: np.ndarray) -> np.ndarray:
        u = self._npd["to_u"](w)
        store[...] = u
        return self._npd["flux_of"](u * u)

    def _step(self, s: np.ndarray, f: np.ndarray, store: np.ndarray) -> np.ndarray:
        npd, h = self._npd, self.map._h
        if self.map.scheme == "euler":
            for p in range(self.map.substeps):
                s = s + h * (npd["L"] * s + self._nl(s, store[p, 0]) + f)
            return s
        e, e2 = npd["E"], npd["E2"]
        for p in range(self.map.substeps):
            k1 = self._nl(s, store[p, 0]) + f
            k2 = self._nl(e2 * (s + 0.5 * h * k1), store[p, 1]) + f
            k3 = self._nl(e2 * s + 0.5 * h * k2, store[p, 2]) + f
            k4 = self._nl(e * s + h * e2 * k3, store[p, 3]) + f
            s = e * s + (h / 6.0) * (e * k1 + 2.0 * e2 * (k2 + k3) + k4)
        return s

    # -- tangent ------------------------------------------------------------------------
    def _dnl(self, u: np.ndarray, dw: np.ndarray) -> np.ndarray:
        return self._npd["flux_of"](2.0 * u * self._npd["to_u"](dw))

    def jvp(self, dv: np.ndarray) -> np.ndarray:
        """dv (D, N, m) directions -> dz (D, N, S, n), the exact ∂z/∂v · dv of each."""
        dv = np.asarray(dv, dtype=np.float64)
        npd, h = self._npd, self.map._h
        e, e2 = npd["E"], npd["E2"]
        df_all = dv @ npd["shapes_hat"]  # (D, N, nk)
        n_dir, n_steps = dv.shape[0], dv.shape[1]
        ds = np.zeros((n_dir, self.map.n_members, self._n // 2 + 1), dtype=np.complex128)
        out = np.empty((n_dir, n_steps, *ds.shape[1:]), dtype=np.complex128)
        for i in range(n_steps):
            df = df_all[:, i, None, :]
            u = self._u[i]
            for p in range(self.map.substeps):
                if self.map.scheme == "euler":
                    ds = ds + h * (npd["L"] * ds + self._dnl(u[p, 0], ds) + df)
                    continue
                dk1 = self._dnl(u[p, 0], ds) + df
                dk2 = self._dnl(u[p, 1], e2 * (ds + 0.5 * h * dk1)) + df
                dk3 = self._dnl(u[p, 2], e2 * ds + 0.5 * h * dk2) + df
                dk4 = self._dnl(u[p, 3], e * ds + h * e2 * dk3) + df
                ds = e * ds + (h / 6.0) * (e * dk1 + 2.0 * e2 * (dk2 + dk3) + dk4)
            out[:, i] = ds
        return np.fft.irfft(out, n=self._n, axis=-1)

    # -- adjoint ------------------------------------------------------------------------
    def _nl_t(self, u: np.ndarray, g: np.ndarray) -> np.ndarray:
        return self._npd["adj_out"](2.0 * u * self._npd["adj_in"](g))

    def vjp(self, g: np.ndarray) -> np.ndarray:
        """g (N, S, n) cotangent of :attr:`states` -> (∂z/∂v)ᵀ g (N, m), exactly."""
        g = np.asarray(g, dtype=np.float64)
        npd, h = self._npd, self.map._h
        ce, ce2 = np.conj(npd["E"]), np.conj(npd["E2"])
        c_over_n = npd["c"] / self._n
        n_steps = g.shape[0]
        sbar = np.zeros((self.map.n_members, self._n // 2 + 1), dtype=np.complex128)
        fbar = np.zeros((n_steps, self._n // 2 + 1), dtype=np.complex128)
        g_hat = c_over_n * np.fft.rfft(g, axis=-1)
        for i in range(n_steps - 1, -1, -1):
            sbar = sbar + g_hat[i]
            u = self._u[i]
            fb = np.zeros_like(sbar)
            for p in range(self.map.substeps - 1, -1, -1):
                if self.map.scheme == "euler":
                    fb = fb + h * sbar
                    sbar = sbar + h * np.conj(npd["L"]) * sbar + self._nl_t(u[p, 0], h * sbar)
                    continue
                k1b = (h / 6.0) * ce * sbar
                k23b = (h / 3.0) * ce2 * sbar
                k4b = (h / 6.0) * sbar
                sb = ce * sbar
                w4b = self._nl_t(u[p, 3], k4b)
                sb = sb + ce * w4b
                k3b = k23b + h * ce2 * w4b
                w3b = self._nl_t(u[p, 2], k3b)
                sb = sb + ce2 * w3b
                k2b = k23b + 0.5 * h * w3b
                w2b = self._nl_t(u[p, 1], k2b)
                sb = sb + ce2 * w2b
                k1b = k1b + 0.5 * h * ce2 * w2b
                sb = sb + self._nl_t(u[p, 0], k1b)
                fb = fb + k1b + k2b + k3b + k4b
                sbar = sb
            fbar[i] = fb.sum(axis=0)
        return np.real(fbar @ np.conj(npd["shapes_hat"]).T)
