"""The moment predictor of Algorithm alg:pinn_pce_smpc: node states → PCE coefficients → μ, Σ.

A :class:`OneStepMap` holds the current node states z^(j)_k, j = 1..N_s, and
predicts them over a horizon for a candidate input sequence
(eq. controlled_discrete_dynamics applied at every node,
z^(j)_{k+i+1} = F(z^(j)_{k+i}, v_{k+i}, ξ^(j))). A :class:`MomentMap` turns
the predicted node states into mean and covariance factors
(eqs. smpc_coeff_dyn–smpc_cov_dyn). :class:`MomentPredictor` composes the two
and back-propagates cost gradients through both, exactly: the moment maps
are linear, and each one-step map provides the vector–Jacobian product of its
own prediction (hand-derived or by torch autograd in float64).

Maps implemented (one interface, the SMPC does not assume either):

* :class:`pinnpce.smpc.prediction.shift_map.GalileanShiftMap` — the ``surrogate`` map for a
  uniform input (Burgers, KdV): the uncontrolled PINN-PCE node fields,
  translated and offset; no time stepping.
* :class:`pinnpce.smpc.prediction.amplitude_map.TaylorGreenAmplitudeMap` — the ``surrogate``
  map for Taylor–Green: PINN-PCE amplitude plus the forced response of
  eq. NS_amplitude (affine in the inputs).
* :class:`pinnpce.smpc.prediction.discretized_map.SpectralStepMap` — the ``discretized``
  map: the PDE stepped at each node (spectral IF-RK4 or the paper's forward
  Euler), with m actuators of any shape.

Shapes: inputs ``v (N, m)``; node states ``(N, N_s, n)`` at t_{k+1..k+N};
means ``(N, n)``; deviations ``(N, n_dev, n)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from pinnpce.smpc.prediction.moments import MomentMap

__all__ = [
    "OneStepMap", "AffineMap", "AffineOffsetMap", "RowsJacobianMap", "FusedObjectiveMap",
    "GaussNewtonHessianMap", "LinearizableMap", "NewtonObjectiveMap", "MomentPredictor",
    "PredictedMoments",
]


@runtime_checkable
class OneStepMap(Protocol):
    """Node states advanced by the controlled one-step map F (eq. controlled_discrete_dynamics).

    Attributes:
        n_inputs: m, inputs per step.
        n_members: ensemble size (N_s quadrature nodes, or Monte Carlo samples).
        n_state: n, length of the flattened state vector z.
        dt: control step Δt (the input is held constant over a step).
        time_index: k of the current state (t_k = k·dt).
    """

    n_inputs: int
    n_members: int
    n_state: int
    dt: float
    time_index: int

    def steps_available(self) -> int | None:
        """How many steps ahead of ``time_index`` can be predicted (``None``: unlimited)."""
        ...

    def current(self) -> np.ndarray:
        """Node states now, (n_members, n)."""
        ...

    def predict(self, v: np.ndarray) -> np.ndarray:
        """v (N, m) -> node states (N, n_members, n) at t_{k+1..k+N}."""
        ...

    def vjp(self, v: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Exact (∂ predict / ∂v)ᵀ g: g (N, n_members, n) -> (N, m)."""
        ...

    def advance(self, v: np.ndarray) -> None:
        """Apply v (n_steps, m) to the node states and move ``time_index`` on."""
        ...

    def reset(self) -> None:
        """Back to the initial node states at k = 0."""
        ...


@runtime_checkable
class AffineMap(OneStepMap, Protocol):
    """A map whose prediction is affine in the inputs: predict(v) = offset + G·vec(v)."""

    def affine(self, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """(offset (N, n_members, n), G (N, n_members, n, N·m)) for the current state."""
        ...


# Optional abilities of a one-step map: the controllers ask isinstance(map, <Protocol>).


@runtime_checkable
class AffineOffsetMap(Protocol):
    """An affine map that writes its offset into a given array and hands out its gain without
    recomputing it (the amplitude map): the dense QP update then allocates nothing."""

    def affine_offset(self, n_steps: int, out: np.ndarray) -> np.ndarray:
        """The offset of ``affine(n_steps)`` written into ``out`` (N, n_members, n); returns it."""
        ...

    def input_gain(self, n_steps: int) -> np.ndarray:
        """The gain G (N, n_members, n, N·m) of ``affine(n_steps)``: the same read-only array
        while it holds."""
        ...


@runtime_checkable
class RowsJacobianMap(Protocol):
    """A map with a cheap exact Jacobian of constraint rows (the shift map); without it the
    gradient controller forms the Jacobian from one VJP per (step, member, row)."""

    def rows_jacobian(self, v: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """∂(C z_i^(j))/∂v for rows C (q, n), v (N, m): (N, n_members, q, N·m)."""
        ...


@runtime_checkable
class FusedObjectiveMap(Protocol):
    """A map that evaluates the tracking cost J and ∂J/∂v in one exact pass (Parseval form of
    the shift map, one autograd pass of the discretized map), where it applies."""

    def fused_objective_applies(self, cost: Any, moments: Any) -> bool:
        """Whether :meth:`tracking_objective` holds for this cost and moment map."""
        ...

    def tracking_objective(self, v: np.ndarray, reference: np.ndarray, cost: Any,
                           moments: Any) -> tuple[float, np.ndarray]:
        """(J(v), ∂J/∂v (N, m)) of :class:`~pinnpce.smpc.control.problem.TrackingCost`;
        reference (N, n) at t_{k+1..k+N}."""
        ...


@runtime_checkable
class GaussNewtonHessianMap(Protocol):
    """A map whose Gauss–Newton Hessian in the inputs is independent of them (the shift
    map): L-BFGS-B is preconditioned by its Cholesky factor."""

    def gauss_newton_hessian(self, n_steps: int, cost: Any, moments: Any) -> np.ndarray:
        """(N·m, N·m) Hessian of the tracking cost for a horizon of ``n_steps``."""
        ...


@runtime_checkable
class NewtonObjectiveMap(Protocol):
    """A map whose tracking cost has a cheap exact Hessian in the inputs (the shift map's
    separable form, :class:`~pinnpce.smpc.prediction.shift_map.ShiftObjective`): the
    projected Newton update of :mod:`pinnpce.smpc.control.projected_newton`, where
    ``fused_objective_applies``."""

    def fused_objective_applies(self, cost: Any, moments: Any) -> bool:
        """Whether :meth:`newton_objective` holds for this cost and moment map."""
        ...

    def newton_objective(self, reference: np.ndarray, cost: Any, moments: Any) -> Any:
        """The cost of this update for reference (N, n): ``evaluate(v (N,)) -> (J, ∇J, aux)``,
        ``hessian(aux)`` (exact), ``convex_hessian(aux)`` (positive definite)."""
        ...


@runtime_checkable
class LinearizableMap(Protocol):
    """A map with an exact linearized rollout (tangents and adjoints) and a linear part whose
    Gauss–Newton Hessian preconditions the bounded Gauss–Newton update (the discretized map,
    :mod:`pinnpce.smpc.control.gauss_newton`)."""

    def linearize(self, v: np.ndarray) -> Any:
        """The rollout of v (N, m) with ``states (N, n_members, n)``, ``jvp``, ``vjp``."""
        ...

    def linear_step(self) -> Any:
        """The linear part of one control step
        (:class:`~pinnpce.smpc.prediction.discretized_map.LinearStep`)."""
        ...


@dataclass(frozen=True)
class PredictedMoments:
    """Predicted moments: mean (N, n), deviations (N, n_dev, n), nodes (N, N_s, n)."""

    mean: np.ndarray
    deviations: np.ndarray
    nodes: np.ndarray

    def variance(self) -> np.ndarray:
        """Diagonal of Σ, (N, n)."""
        return np.einsum("...an,...an->...n", self.deviations, self.deviations)


class MomentPredictor:
    """Compose a one-step map and a moment map; exact gradients by the chain rule.

    Args:
        step_map: the node-state propagator (surrogate or discretized map).
        moments: the projection to moments (:class:`PCEMoments` at the nodes,
            :class:`SampleMoments` for a Monte Carlo ensemble).
    """

    def __init__(self, step_map: OneStepMap, moments: MomentMap) -> None:
        if moments.n_members != step_map.n_members:
            raise ValueError(
                f"moment map has {moments.n_members} members but the step map has "
                f"{step_map.n_members}: build both from the same nodes"
            )
        self.map = step_map
        self.moments = moments

    def predict(self, v: np.ndarray) -> PredictedMoments:
        """v (N, m) -> μ, d, node states at t_{k+1..k+N} (eqs. smpc_mean_dyn, smpc_cov_dyn)."""
        nodes = self.map.predict(v)
        return PredictedMoments(self.moments.mean(nodes), self.moments.deviations(nodes), nodes)

    def current(self) -> PredictedMoments:
        """Moments at the current time (eq. smpc_initial), with a leading axis of length 1."""
        nodes = self.map.current()[None]
        return PredictedMoments(self.moments.mean(nodes), self.moments.deviations(nodes), nodes)

    def vjp(self, v: np.ndarray, g_mean: np.ndarray, g_dev: np.ndarray) -> np.ndarray:
        """∂f/∂v (N, m) of a function f(μ, d) at v (N, m), given g_mean = ∂f/∂μ (N, n) and
        g_dev = ∂f/∂d (N, n_dev, n)."""
        g_nodes = self.moments.mean_adjoint(g_mean) + self.moments.deviations_adjoint(g_dev)
        return self.map.vjp(v, g_nodes)
