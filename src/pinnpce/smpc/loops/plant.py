"""The high-fidelity plant of the closed loop: the true system at a batch of ξ values.

The SMPC never sees ξ; the plant is simulated at (i) a batch of true ξ draws
(closed-loop statistics, chance-constraint violation rates) and (ii) the
Gauss nodes of the PCE (the quadrature expectation of the plant response,
which is what the paper's mean-trajectory metrics are computed from). Both
sets advance together, with the same inputs, held constant over each control
step Δt (zero-order hold).

* :class:`AmplitudePlant` — the forced Taylor–Green vortex, whose velocity is
  A(t)·(−sin y cos x, sin x cos y) with A' = −2ν(ξ)A + a exactly
  (eq. NS_amplitude); the state is the amplitude, stepped exactly by
  :func:`pinnpce.solvers.closed_forms.amplitude_step` from A(0) (with M = 2, ν and the
  initial amplitude A_0 uncertain, each plant from its own A_0).
* :class:`SpectralPlant` — Burgers or KdV with a uniform input U(t) or m
  actuators Σ_k v_k b_k(x), stepped by the Fourier pseudo-spectral solver
  (:class:`pinnpce.solvers.spectral1d.SpectralSolver1D`, ETDRK4) with
  ``substeps`` solver steps per control step.

Shapes: ``states()`` (B, n) with B the batch size; ``advance(v)`` takes
v (n_steps, m) and returns the states after each step, (n_steps, B, n).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from pinnpce.pdes.base import PDECase, uncertain_parameters
from pinnpce.solvers.closed_forms import amplitude_step
from pinnpce.solvers.spectral1d import SpectralSolver1D

__all__ = ["Plant", "AmplitudePlant", "SpectralPlant"]


@runtime_checkable
class Plant(Protocol):
    """A batch of B plants driven by one input sequence (zero-order hold per step)."""

    n_inputs: int

    def states(self) -> np.ndarray:
        """The states now, (B, n) (a copy)."""
        ...

    def advance(self, v: np.ndarray) -> np.ndarray:
        """Apply v (n_steps, m); returns the states (n_steps, B, n) after each step."""
        ...


class AmplitudePlant:
    """Exact forced Taylor–Green amplitudes at a batch of viscosities (and initial amplitudes).

    Each plant b starts at its own A_b(0) and takes the exact zero-order-hold step of
    eq. NS_amplitude, A_b(t + Δt) = A_b e^{−2ν_b Δt} + a (1 − e^{−2ν_b Δt})/(2ν_b).

    Args:
        nu: (B,) viscosities ν(ξ_b), or (B, 2) the M = 2 parameters (ν_b, A_{0,b}) of
            :class:`~pinnpce.pdes.navier_stokes.TaylorGreen` (``uncertain_fields`` order):
            then plant b starts at its own initial amplitude A_{0,b}.
        dt: control step Δt_c.
        initial: A(0) of every plant, or (B,) one per plant (the paper's initial condition
            has A = 1); with ``nu`` (B, 2) its second column is A(0) and ``initial`` is unused.
    """

    n_inputs = 1
    n_state = 1

    def __init__(self, nu: np.ndarray, dt: float, initial: float | np.ndarray = 1.0) -> None:
        values = np.asarray(nu, dtype=np.float64)
        if values.ndim == 2 and values.shape[1] != 2:
            raise ValueError(f"AmplitudePlant: nu must be (B,) or (B, 2) = (nu, A_0), got "
                             f"{values.shape}")
        self.nu = values[:, 0].copy() if values.ndim == 2 else values.reshape(-1)
        self.dt = float(dt)
        start = values[:, 1] if values.ndim == 2 else np.asarray(initial, dtype=np.float64)
        if start.ndim == 0:
            self.initial: float | np.ndarray = float(start)
        elif start.shape == self.nu.shape:
            self.initial = start.copy()
        else:
            raise ValueError(f"AmplitudePlant: initial must be a number or one per plant "
                             f"({self.nu.size},), got {start.shape}")
        self.reset()

    def reset(self) -> None:
        """Back to A(0): every plant at its initial amplitude."""
        self.amplitude = np.full(self.nu.shape, self.initial)

    def states(self) -> np.ndarray:
        """The amplitudes now, (B, 1) (a copy)."""
        return self.amplitude[:, None].copy()

    def advance(self, v: np.ndarray) -> np.ndarray:
        """Apply v (n_steps, 1); returns the amplitudes (n_steps, B, 1) after each step."""
        v = np.asarray(v, dtype=np.float64).reshape(-1, 1)
        out = np.empty((len(v), self.nu.size, 1))
        for i, a in enumerate(v[:, 0]):
            self.amplitude = amplitude_step(self.amplitude, self.nu, a, self.dt)
            out[i, :, 0] = self.amplitude
        return out


class SpectralPlant:
    """Burgers/KdV at a batch of parameters, stepped spectrally with the inputs held per step.

    Args:
        case: the 1D case (its initial condition and operator).
        nu: (B,) physical parameters ν(ξ_b), or (B, M) all M uncertain parameters (the
            first the operator's; the others, e.g. Burgers' a, enter the initial condition).
        x: (nx,) periodic grid (the surrogate's output grid).
        dt: control step Δt.
        substeps: solver steps per control step (solver dt = Δt/substeps).
        shapes: (m, nx) actuator shape functions b_k(x); ``None`` for the uniform input.
    """

    def __init__(
        self,
        case: PDECase,
        nu: np.ndarray,
        x: np.ndarray,
        dt: float,
        substeps: int = 4,
        shapes: np.ndarray | None = None,
    ) -> None:
        self.case = case
        values = np.asarray(nu, dtype=np.float64)
        names = [p.name for p in uncertain_parameters(case)] if values.ndim == 2 else []
        self.further = {name: values[:, k] for k, name in enumerate(names[1:], start=1)}
        self.nu = values[:, 0] if values.ndim == 2 else values.reshape(-1)
        self.x = np.asarray(x, dtype=np.float64)
        if int(substeps) < 1:
            raise ValueError(f"smpc.plant_substeps must be >= 1, got {substeps}")
        self.substeps = int(substeps)
        self.dt = float(dt)
        self.solver = SpectralSolver1D(case, self.x.size, self.dt / self.substeps)
        self._step = self.solver.stepper(self.nu)  # ν checked once, not per control step
        self.shapes = None if shapes is None else np.asarray(shapes, dtype=np.float64)
        self.n_inputs = 1 if self.shapes is None else self.shapes.shape[0]
        self.n_state = self.x.size
        self.reset()

    def reset(self) -> None:
        u0 = [self.case.initial_condition(
            self.x, nu=nu, **{k: v[b] for k, v in self.further.items()})[self.case.components[0]]
            for b, nu in enumerate(self.nu)]
        self.u = np.asarray(u0, dtype=np.float64)

    def states(self) -> np.ndarray:
        """The fields now, (B, nx) (a copy)."""
        return self.u.copy()

    def _forcing(self, v: np.ndarray) -> float | np.ndarray:
        if self.shapes is None:
            return float(v[0])
        return (v @ self.shapes)[None, :]

    def advance(self, v: np.ndarray) -> np.ndarray:
        """Apply v (n_steps, m), held per step; returns the fields (n_steps, B, nx) after each."""
        v = np.asarray(v, dtype=np.float64).reshape(-1, self.n_inputs)
        out = np.empty((len(v), *self.u.shape))
        for i, vi in enumerate(v):
            self.u = self._step(self.u, self._forcing(vi), self.substeps)
            out[i] = self.u
        return out
