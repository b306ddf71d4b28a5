"""The ``discretized`` one-step map: the 1D PDE stepped at every node, m actuators of any shape.

F(z, v, ξ^(j)) advances the node state z^(j) (nx,) by one control step Δt of

    u_t = 𝓛_ν u + 𝓜 g(u) + Σ_k v_k b_k(x),     (eq. controlled_discrete_dynamics)

the case's :class:`~pinnpce.pdes.base.SpectralModel` (Burgers/KdV: 𝓜 g(u) = −c u u_x),

with the input held constant over the step, b_k (m, nx) the actuator shape
functions, by ``substeps`` integrating-factor RK4 steps of the Fourier
pseudo-spectral discretisation of :mod:`pinnpce.solvers.spectral1d` (same
symbol, same 2/3 dealiasing; the paper's forward Euler is an option,
``scheme="euler"``, for fidelity comparisons only: it is unstable for the KdV
dispersion and for advection at any step). The whole horizon is one
torch float64 graph, so the gradient of any function of the predicted node
states with respect to the whole input sequence is exact (reverse-mode
autograd through every step).

The fast update (``smpc.optimizer: gauss_newton``, :mod:`pinnpce.smpc.control.gauss_newton`) uses
:class:`LinearizedRollout` instead: the same step in numpy float64 with hand-written exact
tangents and adjoints (tested against autograd to 1e-10), and the exact Gauss–Newton
Hessian of the linear part of the step (:class:`pinnpce.smpc.control.gauss_newton.LinearPartHessian`
of :meth:`SpectralStepMap.linear_step`). The Fourier operators (wave numbers, 2/3 mask,
flux factor, Parseval weights, the case's symbol) are those of the solvers
(:func:`pinnpce.solvers.spectral1d.spectral_operators`), the integrating factors
:func:`pinnpce.solvers.exponential.scheme_coefficients`.

Shapes: node states (N_s, nx); inputs v (N, m); predictions (N, N_s, nx).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pinnpce.pdes.base import PDECase
from pinnpce.smpc.prediction.moments import ProjectionMoments
from pinnpce.solvers.exponential import advance_semilinear, scheme_coefficients
from pinnpce.solvers.fft import irfft_small, last_axis_kernels, rfft_small
from pinnpce.solvers.spectral1d import spectral_operators

__all__ = ["SpectralStepMap", "LinearizedRollout", "LinearStep"]


@dataclass(frozen=True)
class LinearStep:
    """The linear part of a :class:`SpectralStepMap` control step, per node (S = N_s).

    Attributes:
        symbol: (S, nk) Fourier symbol L of 𝓛_ν at each node; E, E2: (S, nk) e^{hL}, e^{hL/2}.
        h: substep Δt/substeps; substeps; scheme: ``ifrk4`` or ``euler``.
        shapes_hat: (m, nk) rfft of the actuator shapes; parseval: (nk,) Parseval weights.
        n_state: nx; n_inputs: m.
        flux: (nk,) the flux factor 𝓜̂ of N̂ = 𝓜̂ FFT(g(u)) with its 2/3 mask (None: not given).
    """

    symbol: np.ndarray
    E: np.ndarray
    E2: np.ndarray
    h: float
    substeps: int
    scheme: str
    shapes_hat: np.ndarray
    parseval: np.ndarray
    n_state: int
    n_inputs: int
    flux: np.ndarray | None = None


#: grids up to this size apply the stage transforms of LinearizedRollout as real matrices
#: (two small matmuls beat two FFT calls there); larger grids use numpy's FFT
MATRIX_TRANSFORM_MAX_NX = 128


def _stage_transforms(npd: dict, n: int) -> dict:
    """The four real-linear maps of a flux stage, as functions of the half spectrum, and
    their restrictions to the n_low dealiased modes (:func:`_low_mode_transforms`).

    ``to_u``: ŵ ↦ irfft(d ŵ); ``flux_of``: y ↦ f̂_c rfft(y); ``adj_in``: ḡ ↦ irfft(conj(f̂_c)
    ḡ / c); ``adj_out``: y ↦ d c rfft(y). For n ≤ :data:`MATRIX_TRANSFORM_MAX_NX` each is a
    real matrix acting on the interleaved (Re, Im) view of the complex array (same map,
    built by applying the FFT form to the unit vectors).
    """
    dl, fl, c = npd["dealias"], npd["flux"], npd["c"]
    # products formed once (the same values the expressions formed at every call)
    dlc, cfl = dl * c, np.conj(fl)
    rfft_n, irfft_n = last_axis_kernels(n)
    fft = {
        "to_u": lambda w: irfft_n(w * dl),
        "flux_of": lambda y: fl * rfft_n(y),
        "adj_in": lambda g: irfft_n(cfl * g / c),
        "adj_out": lambda y: dlc * rfft_n(y),
        # the adjoint's maps on the scaled cotangents ḡ/c (exact: c ∈ {1, 2})
        "adj_in_scaled": lambda g: irfft_n(cfl * g),
        "adj_out_scaled": lambda y: dl * rfft_n(y),
    }
    if n > MATRIX_TRANSFORM_MAX_NX:
        return {**fft, **_low_mode_transforms(npd, fft, n, None)}
    nk = n // 2 + 1
    unit_c = np.eye(nk, dtype=np.complex128)
    spec_in = np.empty((nk, 2, nk), dtype=np.complex128)  # interleaved basis Re, Im
    spec_in[:, 0] = unit_c
    spec_in[:, 1] = 1j * unit_c
    spec_in = spec_in.reshape(2 * nk, nk)
    mats = {name: fft[name](spec_in) for name in ("to_u", "adj_in", "adj_in_scaled")}
    mats.update({name: fft[name](np.eye(n)).view(np.float64)  # (n, 2nk)
                 for name in ("flux_of", "adj_out", "adj_out_scaled")})
    to_u, adj_in = mats["to_u"], mats["adj_in"]
    flux_of, adj_out = mats["flux_of"], mats["adj_out"]
    adj_in_s, adj_out_s = mats["adj_in_scaled"], mats["adj_out_scaled"]
    out = {
        "to_u": lambda w: np.ascontiguousarray(w).view(np.float64) @ to_u,
        "adj_in": lambda g: np.ascontiguousarray(g).view(np.float64) @ adj_in,
        "flux_of": lambda y: (y @ flux_of).view(np.complex128),
        "adj_out": lambda y: (y @ adj_out).view(np.complex128),
        "adj_in_scaled": lambda g: np.ascontiguousarray(g).view(np.float64) @ adj_in_s,
        "adj_out_scaled": lambda y: (y @ adj_out_s).view(np.complex128),
    }
    return {**out, **_low_mode_transforms(npd, out, n, mats)}


def _low_mode_transforms(npd: dict, full: dict, n: int, mats: dict | None) -> dict:
    """The stage maps on the n_low leading (dealiased) modes only, bitwise their full forms.

    d and f̂_c vanish above the 2/3 cut, so a stage's input is read and its flux written on
    the n_low modes κ < n/3 alone; the modes above evolve by the linear part only. The inputs
    come zero-padded to the half spectrum (…, nk) (the rollouts keep one buffer whose upper
    modes stay zero), so the transform (FFT, or matrix for small n) sees the same numbers as
    the full form's masked input: ``to_u_pad`` (…, nk) -> (…, n) (d = 1 below the cut),
    ``flux_low`` (…, n) -> (…, n_low); ``adj_in_pad``, ``adj_out_low`` the adjoint's on the
    scaled cotangents ḡ/c, the buffer holding ``adj_factor`` · ḡ/c (``adj_factor``
    conj(f̂_c) below the cut, or None where that is 1 or folded into the matrix). Where d
    is not a prefix mask, n_low = nk (no split).
    """
    nk = n // 2 + 1
    dl, fl = npd["dealias"], npd["flux"]
    n_low = int(np.count_nonzero(dl))
    if not (np.all(dl[:n_low] == 1.0) and np.all(fl[n_low:] == 0)):
        n_low = nk
    if mats is None:
        rfft_n, irfft_n = last_axis_kernels(n)
        fl_low, cfl_low = fl[:n_low], np.conj(fl[:n_low])
        return {"n_low": n_low, "to_u_pad": irfft_n, "adj_in_pad": irfft_n,
                "adj_factor": None if np.all(cfl_low == 1.0) else cfl_low,
                "flux_low": lambda y: fl_low * rfft_n(y)[..., :n_low],
                "adj_out_low": lambda y: rfft_n(y)[..., :n_low]}
    adj_in, adj_out = mats["adj_in_scaled"], mats["adj_out_scaled"]
    return {"n_low": n_low, "to_u_pad": full["to_u"], "adj_factor": None,
            "flux_low": lambda y: full["flux_of"](y)[..., :n_low],
            "adj_in_pad": lambda b: b.view(np.float64) @ adj_in,
            "adj_out_low": lambda y: (y @ adj_out).view(np.complex128)[..., :n_low]}


#: the per-node step constants (S, nk) the tangent and adjoint rollouts use, split at n_low
_SPLIT_CONSTANTS = ("E", "E2", "hE2", "twoE2", "ceE", "ceE2", "h6ceE", "h3ceE2", "hceE2",
                    "h2ceE2")


#: rows (directions or cotangents × N_s) from which the rollouts split the spectrum at n_low:
#: below, the fewer numpy calls of the full-spectrum stages are faster (bitwise the same)
SPLIT_MIN_ROWS = 32


def _mode_split(npd: dict) -> dict:
    """``low``, ``high``: each constant of :data:`_SPLIT_CONSTANTS` on the modes below and
    above n_low (contiguous copies, (S, n_low) and (S, nk − n_low))."""
    n_low = npd["n_low"]
    return {"low": {k: np.ascontiguousarray(npd[k][..., :n_low]) for k in _SPLIT_CONSTANTS},
            "high": {k: np.ascontiguousarray(npd[k][..., n_low:]) for k in _SPLIT_CONSTANTS}}


class SpectralStepMap:
    """Node states advanced by the pseudo-spectral IF-RK4 step with actuator forcing.

    Args:
        case: a case with a :class:`~pinnpce.pdes.base.SpectralModel` (Burgers, KdV).
        initial: (N_s, nx) node states at k = 0 (the PINN-PCE node fields at t = 0).
        nu: (N_s,) physical parameter at the nodes.
        shapes: (m, nx) actuator shapes b_k.
        dt: control step; substeps: IF-RK4 steps per control step.
        n_times: steps the problem covers (``steps_available`` counts down from it).
        scheme: ``"ifrk4"`` (default, stable for the stiff/dispersive linear part) or
            ``"euler"`` (the paper's forward Euler, v̂⁺ = v̂ + h(L̂v̂ + N̂(v̂)): unstable for KdV
            dispersion and for advection at any step, only for fidelity comparisons).
    """

    def __init__(self, case: PDECase, initial: np.ndarray, nu: np.ndarray, shapes: np.ndarray,
                 dt: float, substeps: int = 1, n_times: int | None = None,
                 scheme: str = "ifrk4") -> None:
        init = np.asarray(initial, dtype=np.float64)
        if init.ndim != 2:
            raise ValueError(f"initial node states must be (N_s, nx), got {init.shape}")
        self.n_members, self.n_state = init.shape
        shapes = np.atleast_2d(np.asarray(shapes, dtype=np.float64))
        if shapes.shape[1] != self.n_state:
            raise ValueError(f"actuator shapes must be (m, nx={self.n_state}), got {shapes.shape}")
        self.n_inputs = shapes.shape[0]
        self.shapes = shapes
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.n_times = n_times
        ops = spectral_operators(case, self.n_state)
        self._model = ops.model  # g and g' of the case's SpectralModel
        h = self.dt / self.substeps
        symbol = ops.symbol(nu)  # (N_s, nk)
        if scheme not in ("ifrk4", "euler"):
            raise ValueError(f"smpc.map_scheme must be 'ifrk4' or 'euler', got {scheme!r}")
        self.scheme = scheme
        e_full, e_half = scheme_coefficients(symbol, h, "ifrk4")
        self._symbol = torch.from_numpy(symbol)
        self._E = torch.from_numpy(e_full)
        self._E2 = torch.from_numpy(e_half)
        self._flux = torch.from_numpy(ops.flux)
        self._dealias = torch.from_numpy(ops.dealias.astype(np.float64))
        self._shapes_hat = torch.from_numpy(np.fft.rfft(shapes, axis=-1))  # (m, nk)
        self._h = h
        self._initial = torch.from_numpy(np.fft.rfft(init, axis=-1))
        # numpy copies for the hand-written tangent/adjoint of LinearizedRollout; c: the
        # Parseval weights of the half spectrum, Σ_x y² = Σ_κ c_κ |ŷ_κ|² / nx
        self._np = {"E": e_full, "E2": e_half, "L": symbol, "flux": ops.flux,
                    "dealias": ops.dealias.astype(np.float64),
                    "shapes_hat": np.fft.rfft(shapes, axis=-1), "c": ops.parseval}
        self._np.update(_stage_transforms(self._np, self.n_state))
        # the IF-RK4 steps' constant products, formed once: (h E2), (2 E2) and the adjoint's
        # (h/6) conj(E), (h/3) conj(E2), h conj(E2), (h/2) conj(E2) (the same products the
        # expressions formed at every stage before, so the rollouts are bitwise unchanged)
        ce, ce2 = np.conj(e_full), np.conj(e_half)
        self._np.update(hE2=h * e_half, twoE2=2.0 * e_half, ceE=ce, ceE2=ce2,
                        h6ceE=(h / 6.0) * ce, h3ceE2=(h / 3.0) * ce2, hceE2=h * ce2,
                        h2ceE2=0.5 * h * ce2)
        self._np.update(_mode_split(self._np))
        self.reset()

    def reset(self) -> None:
        self.time_index = 0
        self._state = self._initial.clone()
        self._last_rollout: LinearizedRollout | None = None

    def steps_available(self) -> int | None:
        return None if self.n_times is None else self.n_times - 1 - self.time_index

    def set_current(self, states: np.ndarray) -> None:
        """Replace the current node states by ``states`` (N_s, nx) (a state estimate's
        re-anchoring, :func:`pinnpce.smpc.prediction.reprojection.anchor_node_states`); the time
        stays."""
        z = np.asarray(states, dtype=np.float64)
        if z.shape != (self.n_members, self.n_state):
            raise ValueError(f"states must be (N_s, nx) = {(self.n_members, self.n_state)}, "
                             f"got {z.shape}")
        self._state = torch.from_numpy(np.fft.rfft(z, axis=-1))
        self._last_rollout = None

    def _nonlinear(self, v_hat: torch.Tensor, f_hat: torch.Tensor) -> torch.Tensor:
        u = torch.fft.irfft(v_hat * self._dealias, n=self.n_state, dim=-1)
        return self._flux * torch.fft.rfft(self._model.nonlinearity(u), dim=-1) + f_hat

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
        """Node states now, (N_s, n) on the x grid."""
        return torch.fft.irfft(self._state, n=self.n_state, dim=-1).numpy()

    def predict(self, v: np.ndarray) -> np.ndarray:
        """v (N, m) -> node states (N, N_s, n) at t_{k+1..k+N}."""
        v = self._check(v)
        with torch.no_grad():
            hat = self._rollout(torch.from_numpy(v))
            return torch.fft.irfft(hat, n=self.n_state, dim=-1).numpy()

    def vjp(self, v: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Exact (∂ predict / ∂v)ᵀ g by autograd: v (N, m), g (N, N_s, n) -> (N, m)."""
        v_t = torch.from_numpy(self._check(v)).requires_grad_(True)
        with torch.enable_grad():
            z = torch.fft.irfft(self._rollout(v_t), n=self.n_state, dim=-1)
            (z * torch.from_numpy(np.asarray(g, dtype=np.float64))).sum().backward()
        return v_t.grad.numpy().copy()

    def rows_jacobian(self, v: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """∂(C z_i^(j))/∂v (N, S, q, N·m) for rows C (q, n) at v (N, m), exactly: one numpy
        tangent rollout (:meth:`LinearizedRollout.jvp`) batched over the N·m unit input
        directions, instead of one autograd VJP per (step, member, row) (Allen–Cahn, N = 5,
        5 actuators, one row: 0.1 s per VJP x 25 per constraint evaluation before)."""
        v = self._check(v)
        n_steps, m = v.shape
        directions = np.eye(n_steps * m).reshape(n_steps * m, n_steps, m)
        dz = self.linearize(v).jvp(directions)  # (N·m, N, S, n)
        return np.einsum("kisn,qn->isqk", dz, np.atleast_2d(np.asarray(rows, dtype=np.float64)))

    def fused_objective_applies(self, cost: object, moments: object) -> bool:
        """:meth:`tracking_objective` needs moments with a projection matrix (PCEMoments)."""
        return isinstance(moments, ProjectionMoments)

    def tracking_objective(self, v: np.ndarray, reference: np.ndarray, cost: object,
                           moments: object) -> tuple[float, np.ndarray]:
        """J(v) of :class:`~pinnpce.smpc.control.problem.TrackingCost` and ∂J/∂v (N, m) in one
        forward/backward pass (PCE moments as the linear maps Π of eq. smpc_coeff_dyn);
        v (N, m), reference (N', n) at t_{k+1..}, N' ≥ N (the first N rows are used)."""
        v_t = torch.from_numpy(self._check(v)).requires_grad_(True)
        proj = torch.from_numpy(np.asarray(moments.projection))  # (N_P, N_s)
        zero = int(moments.basis.zero_index)
        keep = [a for a in range(proj.shape[0]) if a != zero]
        n_steps = v_t.shape[0]
        wq = torch.from_numpy(cost.state_weights(n_steps, self.n_state))  # W = w Q (N, n)
        r = torch.from_numpy(cost.input_weights(self.n_inputs).copy())
        ref = torch.from_numpy(np.asarray(reference, dtype=np.float64)[:n_steps])
        with torch.enable_grad():
            z = torch.fft.irfft(self._rollout(v_t), n=self.n_state, dim=-1)  # (N, N_s, n)
            coeff = torch.einsum("aj,ijn->ian", proj, z)
            err = coeff[:, zero] - ref
            dev = coeff[:, keep]
            value = (torch.sum(wq * err**2)
                     + cost.variance_weight * torch.sum(wq[:, None] * dev**2)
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

    def linear_step(self) -> LinearStep:
        """The linear part of one control step (what the Gauss–Newton preconditioner of
        :mod:`pinnpce.smpc.control.gauss_newton` needs; independent of the state and inputs)."""
        npd = self._np
        return LinearStep(symbol=npd["L"], E=npd["E"], E2=npd["E2"], h=self._h,
                          substeps=self.substeps, scheme=self.scheme,
                          shapes_hat=npd["shapes_hat"], parseval=npd["c"],
                          n_state=self.n_state, n_inputs=self.n_inputs, flux=npd["flux"])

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
    irfft's adjoint is (c/n) rfft, rfft's is n irfft(·/c). The stage fields' g'(u) are
    stored (N, substeps, 4, S, n) (all the tangent and the adjoint need of u), so
    :meth:`jvp` (batched over directions) and :meth:`vjp` are exact derivatives of
    :attr:`states` (float64 round-off).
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
        self._gp = np.empty((n_steps, step_map.substeps, stages_per, *state.shape[:-1], self._n))
        self.hats = np.empty((n_steps, *state.shape), dtype=np.complex128)
        self.reused_steps = self._reuse(previous, state)
        if self.reused_steps:
            state = self.hats[self.reused_steps - 1].copy()
        for i in range(self.reused_steps, n_steps):
            state = self._step(state, forcing[i], self._gp[i])
            self.hats[i] = state
        self.states = irfft_small(self.hats, self._n)  # (N, S, n)

    def mean_nonlinearity_derivative(self) -> np.ndarray:
        """(S, n) the mean of g'(u) at node j and grid point x over the rollout's steps and
        stages (the stored stage fields; the state the SQP's Galerkin Hessian,
        :func:`pinnpce.smpc.control.gauss_newton.galerkin_linear_hessian`, linearises about)."""
        return np.mean(self._gp, axis=(0, 1, 2))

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
        self._gp[:count] = previous._gp[shift:shift + count]
        return count

    def _nl(self, w: np.ndarray, store: np.ndarray) -> np.ndarray:
        u = self._npd["to_u"](w)
        store[...] = self.map._model.nonlinearity_derivative(u)
        return self._npd["flux_of"](self.map._model.nonlinearity(u))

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
            k4 = self._nl(e * s + npd["hE2"] * k3, store[p, 3]) + f
            s = e * s + (h / 6.0) * (e * k1 + npd["twoE2"] * (k2 + k3) + k4)
        return s

    # -- tangent ------------------------------------------------------------------------
    def _dnl(self, gp: np.ndarray, dw: np.ndarray) -> np.ndarray:
        return self._npd["flux_of"](gp * self._npd["to_u"](dw))

    def jvp(self, dv: np.ndarray) -> np.ndarray:
        """dv (D, N, m) directions -> dz (D, N, S, n), the exact ∂z/∂v · dv of each.

        Causality: a direction is zero before its first non-zero step and so is its tangent;
        where the directions are sorted by that step (the unit inputs in step-major order:
        the whole Jacobian), step i is taken only for the directions that have started
        (bitwise the same tangents, about half the work for the whole Jacobian).
        """
        dv = np.asarray(dv, dtype=np.float64)
        df_all = dv @ self._npd["shapes_hat"]  # (D, N, nk)
        n_dir, n_steps = dv.shape[0], dv.shape[1]
        started = np.any(dv != 0.0, axis=2)  # (D, N)
        first = np.where(started.any(axis=1), started.argmax(axis=1), n_steps)
        if np.all(np.diff(first) >= 0):
            n_active = np.searchsorted(first, np.arange(n_steps), side="right")  # (N,)
        else:
            n_active = np.full(n_steps, n_dir)
        out = np.zeros((n_dir, n_steps, self.map.n_members, self._n // 2 + 1),
                       dtype=np.complex128)
        if self.map.scheme == "euler":
            self._tangent_euler(df_all, out)
        else:
            self._tangent_ifrk4(df_all, n_active, out)
        return irfft_small(out, self._n)

    def _tangent_euler(self, df_all: np.ndarray, out: np.ndarray) -> None:
        """Forward-Euler tangent: forcing tangents df_all (D, N, nk) -> out (D, N, S, nk)."""
        h, lin = self.map._h, self._npd["L"]
        ds = np.zeros_like(out[:, 0])
        for i in range(out.shape[1]):
            df, gp = df_all[:, i, None, :], self._gp[i]
            for p in range(self.map.substeps):
                ds = ds + h * (lin * ds + self._dnl(gp[p, 0], ds) + df)
            out[:, i] = ds

    def _tangent_ifrk4(self, df_all: np.ndarray, n_active: np.ndarray,
                       out: np.ndarray) -> None:
        """IF-RK4 tangent of :meth:`_step` (the hot loop of the Gauss–Newton update), the
        dealiased modes through the flux stages and, for a batch of
        :data:`SPLIT_MIN_ROWS` rows or more, the modes above n_low by the linear part alone
        (the flux is zero there): the same operations in the same order on each mode, so
        bitwise the full-spectrum tangent. df_all (D, N, nk) -> out (D, N, S, nk), step i
        for the first ``n_active[i]`` directions only."""
        n_low, lo, hi, u_stage, flux, _, _ = self._kernels(out.shape[0] * out.shape[2])
        e, e2, he2, two_e2 = lo["E"], lo["E2"], lo["hE2"], lo["twoE2"]
        half_h, h6 = 0.5 * self.map._h, self.map._h / 6.0
        ds, pad = np.zeros_like(out[:, 0]), np.zeros_like(out[:, 0])
        for i in range(out.shape[1]):
            active = int(n_active[i])
            if not active:
                continue
            df, gp, buf = df_all[:active, i, None, :], self._gp[i], pad[:active]
            df_l, df_h = df[..., :n_low], df[..., n_low:]
            da, da_h = ds[:active, :, :n_low], ds[:active, :, n_low:]
            for g in gp:
                dk1 = flux(u_stage(g[0], da, buf)) + df_l
                dk2 = flux(u_stage(g[1], e2 * (da + half_h * dk1), buf)) + df_l
                dk3 = flux(u_stage(g[2], e2 * da + half_h * dk2, buf)) + df_l
                eds = e * da
                dk4 = flux(u_stage(g[3], eds + he2 * dk3, buf)) + df_l
                da = eds + h6 * (e * dk1 + two_e2 * (dk2 + dk3) + dk4)
                if hi is not None:
                    da_h = hi["E"] * da_h + h6 * (hi["E"] * df_h + hi["twoE2"] * (df_h + df_h)
                                                  + df_h)
            ds[:active, :, :n_low], ds[:active, :, n_low:] = da, da_h
            out[:active, i] = ds[:active]

    def _kernels(self, rows: int) -> tuple:
        """The stage maps of a tangent or adjoint rollout of ``rows`` rows: (n_low, the
        constants (S, n_low), those above n_low or None, u_stage (g', w, buf) ↦ g' irfft(d ŵ),
        flux y ↦ f̂_c rfft(y), adj_stage (g', k, buf) ↦ g' irfft(conj(f̂_c) k), adj_out
        y ↦ d rfft(y)), on the n_low dealiased modes through the zero-padded buffer buf
        (…, nk) for rows ≥ :data:`SPLIT_MIN_ROWS`, else on the whole half spectrum (n_low =
        nk); the adjoint's on the cotangents scaled by 1/c."""
        npd = self._npd
        if rows < SPLIT_MIN_ROWS:
            def u_full(gp: np.ndarray, w: np.ndarray, buf: np.ndarray) -> np.ndarray:
                y = npd["to_u"](w)
                y *= gp
                return y

            def adj_full(gs: np.ndarray, k: np.ndarray, buf: np.ndarray) -> np.ndarray:
                y = npd["adj_in_scaled"](k)
                y *= gs
                return y

            return (self._n // 2 + 1, {k: npd[k] for k in _SPLIT_CONSTANTS}, None, u_full,
                    npd["flux_of"], adj_full, npd["adj_out_scaled"])
        n_low, factor = npd["n_low"], npd["adj_factor"]

        def u_stage(gp: np.ndarray, w: np.ndarray, buf: np.ndarray) -> np.ndarray:
            buf[..., :n_low] = w
            y = npd["to_u_pad"](buf)
            y *= gp
            return y

        def adj_stage(gs: np.ndarray, k: np.ndarray, buf: np.ndarray) -> np.ndarray:
            if factor is None:
                buf[..., :n_low] = k
            else:
                np.multiply(factor, k, out=buf[..., :n_low])
            y = npd["adj_in_pad"](buf)
            y *= gs
            return y

        return (n_low, npd["low"], npd["high"], u_stage, npd["flux_low"], adj_stage,
                npd["adj_out_low"])

    # -- adjoint ------------------------------------------------------------------------
    def _nl_t(self, gp: np.ndarray, g: np.ndarray) -> np.ndarray:
        return self._npd["adj_out"](gp * self._npd["adj_in"](g))

    def vjp(self, g: np.ndarray) -> np.ndarray:
        """g (N, S, n) cotangent of :attr:`states` -> (∂z/∂v)ᵀ g (N, m), exactly; or a batch
        of B cotangents g (N, B, S, n) -> (N, B, m) in one adjoint rollout."""
        g = np.asarray(g, dtype=np.float64)
        npd = self._npd
        if self.map.scheme == "euler":
            fbar = self._adjoint_euler((npd["c"] / self._n) * rfft_small(g))
        else:  # only the non-zero (step, member) cotangents, scaled by 1/c (exact: c ∈ {1, 2})
            nonzero = np.any(g != 0.0, axis=(-2, -1))  # (N, *B)
            g_scaled = ((npd["c"] / self._n) * rfft_small(g[nonzero])) / npd["c"]
            fbar = self._adjoint_ifrk4(nonzero, g_scaled) * npd["c"]
        return np.real(fbar @ np.conj(npd["shapes_hat"]).T)

    def _adjoint_euler(self, g_hat: np.ndarray) -> np.ndarray:
        """Forward-Euler adjoint: g_hat (N, *B, S, nk) -> forcing cotangents (N, *B, nk)."""
        h, lin_t = self.map._h, np.conj(self._npd["L"])
        sbar = np.zeros_like(g_hat[0])
        fbar = np.zeros_like(g_hat[..., 0, :])
        for i in range(g_hat.shape[0] - 1, -1, -1):
            sbar = sbar + g_hat[i]
            gp = self._gp[i]
            fb = np.zeros_like(sbar)
            for p in range(self.map.substeps - 1, -1, -1):
                fb = fb + h * sbar
                sbar = sbar + h * lin_t * sbar + self._nl_t(gp[p, 0], h * sbar)
            fbar[i] = fb.sum(axis=-2)
        return fbar

    def _adjoint_ifrk4(self, nonzero: np.ndarray, g_scaled: np.ndarray) -> np.ndarray:
        """IF-RK4 adjoint of :meth:`_step` (reverse stage order) on cotangents scaled by 1/c:
        ``nonzero`` (N, *B) which cotangents are non-zero, g_scaled (nnz, S, nk) those, in
        C order -> scaled forcing cotangents (N, *B, nk). The modes above n_low by the
        linear part alone (:meth:`_kernels`); a member is stepped only from its last
        non-zero step back (:meth:`_adjoint_prefix`); a zero cotangent adds nothing
        (bitwise the full-spectrum adjoint of the dense cotangents)."""
        (n_steps, *batch), shape = nonzero.shape, g_scaled.shape[1:]
        kernels = self._kernels(int(np.prod(batch, dtype=int)) * shape[0])
        n_low = kernels[0]
        steps, *members = np.nonzero(nonzero)
        bounds = np.searchsorted(steps, np.arange(n_steps + 1))
        n_active = self._adjoint_prefix(nonzero)
        sig = np.zeros((*batch, *shape), dtype=np.complex128)
        fbar, pad = np.zeros((n_steps, *batch, shape[-1]), dtype=np.complex128), sig.copy()
        for i in range(n_steps - 1, -1, -1):
            cut = slice(None) if n_active is None else slice(0, int(n_active[i]))
            s_all, injected = sig[cut], g_scaled[bounds[i]:bounds[i + 1]]  # a view: in place
            if members:
                s_all[members[0][bounds[i]:bounds[i + 1]]] += injected
            elif len(injected):
                s_all += injected[0]
            s_low, s_high = s_all[..., :n_low], s_all[..., n_low:]
            fb_low = fb_high = None
            for p in range(self.map.substeps - 1, -1, -1):
                s_low, stage = self._adjoint_stages_low(s_low, self._gp[i, p], pad[cut], kernels)
                fb_low = stage if fb_low is None else fb_low + stage
                if kernels[2] is not None:
                    s_high, stage = self._adjoint_stages_high(s_high, kernels[2])
                    fb_high = stage if fb_high is None else fb_high + stage
            fbar[i][cut][..., :n_low] = fb_low.sum(axis=-2)
            sig[cut][..., :n_low] = s_low
            if fb_high is not None:
                fbar[i][cut][..., n_low:] = fb_high.sum(axis=-2)
                sig[cut][..., n_low:] = s_high
        return fbar

    def _adjoint_stages_low(self, sbar: np.ndarray, gs: np.ndarray, buf: np.ndarray,
                            kernels: tuple) -> tuple[np.ndarray, np.ndarray]:
        """One reverse IF-RK4 substep on the modes below n_low: scaled state cotangent
        sbar (…, S, n_low), stage fields g'(u) gs (4, S, n), a zero-padded buffer buf
        (…, S, nk), ``kernels`` of :meth:`_kernels` -> (the previous substep's sbar, the
        forcing cotangent k̄1 + k̄2 + k̄3 + k̄4) (…, S, n_low) each."""
        _, lo, _, _, _, adj_in, adj_out = kernels
        h = self.map._h
        k1b = lo["h6ceE"] * sbar
        k23b = lo["h3ceE2"] * sbar
        k4b = (h / 6.0) * sbar
        w4b = adj_out(adj_in(gs[3], k4b, buf))
        sb = lo["ceE"] * sbar + lo["ceE"] * w4b
        k3b = k23b + lo["hceE2"] * w4b
        w3b = adj_out(adj_in(gs[2], k3b, buf))
        sb = sb + lo["ceE2"] * w3b
        k2b = k23b + (0.5 * h) * w3b
        w2b = adj_out(adj_in(gs[1], k2b, buf))
        sb = sb + lo["ceE2"] * w2b
        k1b = k1b + lo["h2ceE2"] * w2b
        sb = sb + adj_out(adj_in(gs[0], k1b, buf))
        return sb, k1b + k2b + k3b + k4b

    def _adjoint_stages_high(self, sbar: np.ndarray, hi: dict) -> tuple[np.ndarray, np.ndarray]:
        """The reverse substep above n_low (no flux: the stages' cotangents pass through
        the linear part only), sbar (…, S, nk − n_low), ``hi`` the constants there ->
        (previous sbar, k̄1 + k̄2 + k̄3 + k̄4)."""
        k23b = hi["h3ceE2"] * sbar
        return hi["ceE"] * sbar, hi["h6ceE"] * sbar + k23b + k23b + (self.map._h / 6.0) * sbar

    @staticmethod
    def _adjoint_prefix(nonzero: np.ndarray) -> np.ndarray | None:
        """For a batch whose non-zero cotangents ``nonzero`` (N, B) are ordered by their last
        non-zero step, descending: the number of members still non-zero at each step (N,)
        (an adjoint is zero after its cotangent's last step, so the reverse sweep takes only
        those); else (or unbatched) None."""
        if nonzero.ndim != 2:
            return None
        n_steps = nonzero.shape[0]
        last = np.where(nonzero.any(axis=0), n_steps - 1 - nonzero[::-1].argmax(axis=0), -1)
        if not np.all(np.diff(last) <= 0):
            return None
        return np.array([int(np.sum(last >= i)) for i in range(n_steps)])
