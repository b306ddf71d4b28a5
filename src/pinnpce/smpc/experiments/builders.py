"""Assemble an SMPC problem for a case from the PINN-PCE fields and its :class:`SMPCSettings`.

The settings are the validated ``<case>.smpc`` section (:mod:`pinnpce.smpc.experiments.settings`;
defaults in its schema, the paper's per-case values in ``config/config.yaml``:
Burgers (sec:case2) Δt = 0.02, 250 steps, re-solve every 4, N = 100, λ = 0.01, no input
bound; KdV (sec:case1) Δt = 0.02, 100 steps, every 5, N = 20, λ = 0.01, |U| ≤ 5;
Navier–Stokes (sec:case3) Δt_c = 0.1, N_p = 15, N_c = 5, ρ = 0.2, λ_a = 0.005,
|a| ≤ 0.1, every step, cost eq. NS_SMPC_cost).

The control step is the spacing of the fields' time grid (``grid.nt``), so the
paper's Δt needs nt = 251 (Burgers), 101 (KdV), 51 (NS). What the state is and how
it is predicted is the case's capability (:mod:`pinnpce.pdes.base`), never its name:

* :class:`~pinnpce.pdes.base.AmplitudeMode` (Taylor–Green): the state is the mode
  amplitude (eq. NS_spatial_amp_equiv makes amplitude tracking equivalent to field
  tracking), predicted by :class:`TaylorGreenAmplitudeMap` (``surrogate``) or
  :class:`AmplitudeODEMap` (``discretized``; :func:`amplitude_map_kind`), plant
  :class:`AmplitudePlant`;
* :class:`~pinnpce.pdes.base.ActuatorShapes` (Burgers, KdV): the state is the field
  ``components[0]`` on the fields' x grid, the input enters through the case's
  actuator shapes; the ``surrogate`` map is the shift map (needs a
  :class:`~pinnpce.pdes.base.GalileanShift` and the uniform actuator), the
  ``discretized`` map and the plant step the case's
  :class:`~pinnpce.pdes.base.SpectralModel`.

Chance constraint (``smpc.chance``), P[C z ≤ b] ≥ 1 − δ at every predicted step: for an
amplitude a bound on A (``lower``/``upper``); for a field pointwise bounds at the sensor
points ``sensors`` (nearest grid points).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce.pdes.base import (
    ActuatorShapes,
    AmplitudeMode,
    CapabilityError,
    GalileanShift,
    PDECase,
    require,
    uncertain_parameters,
)
from pinnpce.smpc.control.chance_quantile import quantile_rule
from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.control.problem import ChanceConstraints, InputSet, MoveBlocking, TrackingCost
from pinnpce.smpc.control.qp_controller import QPController
from pinnpce.smpc.experiments.settings import ActuatorSettings, SMPCSettings
from pinnpce.smpc.loops.loop import LoopProblem
from pinnpce.smpc.loops.plant import AmplitudePlant, Plant, SpectralPlant
from pinnpce.smpc.prediction.amplitude_map import AmplitudeODEMap, TaylorGreenAmplitudeMap
from pinnpce.smpc.prediction.moments import PCEMoments
from pinnpce.smpc.prediction.predictor import AffineMap, MomentPredictor, OneStepMap
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap

__all__ = ["SMPCSetup", "build_setup", "node_states", "mode_indices", "amplitude_map_kind",
           "amplitude_plant", "surrogate_model_map"]


def mode_indices(case: AmplitudeMode) -> list[int]:
    """Positions of the case's ``mode_components`` in its ``components``."""
    components = list(case.components)  # type: ignore[attr-defined]
    return [components.index(name) for name in case.mode_components]


def amplitude_map_kind(settings: SMPCSettings) -> str:
    """The prediction map of an amplitude state: ``surrogate`` (the PINN-PCE amplitude plus
    the forced response, :class:`TaylorGreenAmplitudeMap`) or ``discretized`` (the node states
    stepped by eq. NS_amplitude, :class:`AmplitudeODEMap`; re-anchored to the state estimate
    in the measured loop). ``auto``: discretized for ``feedback: measured``, surrogate for the
    paper's ``feedback: none``."""
    if settings.map != "auto":
        return settings.map
    return "discretized" if settings.feedback == "measured" else "surrogate"


def surrogate_model_map(case: PDECase, datasets: Mapping[str, np.ndarray], setup: SMPCSetup
                        ) -> Any:
    """The map whose zero-input rollout is the surrogate's own prediction at the prior nodes.

    The setup's map, except for :class:`AmplitudeODEMap` (whose rollout from A(0) is the
    exact amplitude ODE): then the PINN-PCE amplitude map, :class:`TaylorGreenAmplitudeMap`.
    It is the model of the learning loop's likelihood and what ε_P and σ_m are measured on.

    ``datasets``: the ``pce_fields`` datasets (``nodes (N_s, 1)``, ``node_fields
    (N_s, n_comp, nt, *space)`` and the grid axes; :func:`build_setup`).
    """
    step_map = setup.predictor.map
    if not isinstance(step_map, AmplitudeODEMap):
        return step_map
    nu = case.parameter.from_standard(np.asarray(datasets["nodes"])[:, 0])
    return TaylorGreenAmplitudeMap(node_states(case, datasets), nu, setup.dt,
                                   setup.settings.amplitude_scheme)


def node_states(case: PDECase, datasets: Mapping[str, np.ndarray]) -> np.ndarray:
    """Uncontrolled node states of ``node_fields (N_s, n_comp, nt, *space)``: the field
    ``components[0]`` (N_s, nt, nx) of an :class:`~pinnpce.pdes.base.ActuatorShapes` case,
    or the mode amplitude (N_s, nt) of an :class:`~pinnpce.pdes.base.AmplitudeMode` case.

    ``datasets``: the ``pce_fields`` datasets, ``node_fields (N_s, n_comp, nt, *space)`` and
    (amplitude) the space axes ``x (nx,)``, ``y (ny,)``.
    """
    fields = np.asarray(datasets["node_fields"], dtype=np.float64)
    if isinstance(case, AmplitudeMode):
        grid = {name: np.asarray(datasets[name]) for name in case.space_names}
        return case.mode_amplitude(fields[:, mode_indices(case)], grid)
    if isinstance(case, ActuatorShapes):
        return fields[:, 0]
    raise CapabilityError(
        f"case {case.name!r} has neither an AmplitudeMode nor ActuatorShapes (needed by the "
        "SMPC: what its state is and how the input enters): its module in pinnpce/pdes must "
        "provide mode_components, mode_amplitude, reference_amplitude (an amplitude state) "
        "or actuator_shapes (a field state) (pinnpce.pdes.base)")


@dataclass
class SMPCSetup:
    """Everything one closed loop needs.

    Attributes:
        predictor: node-state map + PCE moments.
        controller: the update solver.
        reference: k (N,) -> r (N, n) target at t_k = k Δt.
        n_steps: K, closed-loop steps.
        update_every: steps between updates.
        dt: control step.
        make_plant: ν (B,) (or, M > 1, the M values (B, M)) -> plant at those parameters.
        settings: the ``smpc`` settings it was built from.
        constraints: the chance constraints (also held by the controller, or None there
            when switched off).
        state_grid: x (nx,) for a field state, None for an amplitude.
    """

    predictor: MomentPredictor
    controller: QPController | GradientController
    reference: Callable[[np.ndarray], np.ndarray]
    n_steps: int
    update_every: int
    dt: float
    make_plant: Callable[[np.ndarray], Plant]
    settings: SMPCSettings
    constraints: ChanceConstraints | None
    state_grid: np.ndarray | None

    def loop_problem(self) -> LoopProblem:
        """The :class:`~pinnpce.smpc.loops.loop.LoopProblem` of this setup: its controller, the
        predictor at the prior nodes, the constraints the controller holds (None where they are
        switched off), the reference, K and r."""
        return LoopProblem(self.controller, self.predictor, self.controller.constraints,
                           self.reference, int(self.n_steps), int(self.update_every))


def _chance_constraints(case: PDECase, settings: SMPCSettings, x: np.ndarray | None,
                        epsilon_p: float | np.ndarray) -> ChanceConstraints | None:
    chance = settings.chance
    if not chance.enabled:
        return None
    if chance.upper is None and chance.lower is None:
        raise ValueError(f"{case.name}.smpc.chance: enabled but neither upper nor lower is set; "
                         "set a bound or chance.enabled: false")
    if x is not None and not chance.sensors:
        raise ValueError(f"{case.name}.smpc.chance.sensors: the state of case {case.name!r} is "
                         "a field over x: give the x positions of the bound (or "
                         "chance.enabled: false)")
    rows, bounds, labels = [], [], []
    n = 1 if x is None else x.size
    points = [None] if x is None else list(chance.sensors)
    for point in points:
        row = np.zeros(n)
        if point is None:
            row[0] = 1.0
        else:
            idx = int(np.argmin(np.abs(x - float(point))))
            row[idx] = 1.0
        if chance.upper is not None:
            rows.append(row)
            bounds.append(float(chance.upper))
            labels.append(f"z({point}) <= {chance.upper}")
        if chance.lower is not None:
            rows.append(-row)
            bounds.append(-float(chance.lower))
            labels.append(f"z({point}) >= {chance.lower}")
    q = len(rows)
    return ChanceConstraints(np.array(rows), np.array(bounds), np.full(q, float(chance.delta)),
                             epsilon_p=epsilon_p, tightened=True, labels=tuple(labels),
                             quantile_kind=str(chance.quantile))


def _time_grid(datasets: Mapping[str, np.ndarray]) -> tuple[np.ndarray, float]:
    """(t (nt,), Δt) of the fields, checked uniform."""
    t = np.asarray(datasets["t"], dtype=np.float64)
    dt = float(t[1] - t[0])
    if not np.allclose(np.diff(t), dt, rtol=1e-9, atol=1e-12):
        raise ValueError("fields.h5: the time grid must be uniform (t = linspace(0, T, nt))")
    return t, dt


@dataclass(frozen=True)
class _StateModel:
    """How the state of a case is predicted, tracked and simulated: the node-state map, the
    reference r(k) (N, n), the plant factory, the state weights Q (n,) and x (nx,) (None for
    an amplitude state)."""

    step_map: OneStepMap
    reference: Callable[[np.ndarray], np.ndarray]
    make_plant: Callable[[np.ndarray], Plant]
    state_weight: np.ndarray
    x: np.ndarray | None


def _amplitude_model(case: AmplitudeMode, settings: SMPCSettings, states: np.ndarray,
                     nu_nodes: np.ndarray, dt: float, n_times: int) -> _StateModel:
    """The Taylor–Green amplitude state: its map (``exact`` forced response or the
    ``discretized`` ODE), the reference amplitude and the exact amplitude plant."""
    if amplitude_map_kind(settings) == "discretized":
        step_map: OneStepMap = AmplitudeODEMap(states[:, 0], nu_nodes, dt,
                                               settings.amplitude_scheme, n_times=n_times)
    else:
        step_map = TaylorGreenAmplitudeMap(states, nu_nodes, dt, settings.amplitude_scheme)

    def reference(k: np.ndarray) -> np.ndarray:
        return case.reference_amplitude(np.asarray(k) * dt)[:, None]

    def make_plant(nu: np.ndarray) -> Plant:
        return amplitude_plant(case, nu, dt)

    return _StateModel(step_map, reference, make_plant, np.ones(1), None)


def amplitude_plant(case: AmplitudeMode, parameters: np.ndarray, dt: float) -> AmplitudePlant:
    """The exact amplitude plants at ``parameters``: ν (B,), every plant starting at the case's
    fixed A_0 (``pde.amplitude``, the paper's 1), or the M = 2 values (B, 2) = (ν, A_0) in
    :func:`~pinnpce.pdes.base.uncertain_parameters` order, each plant starting at its own A_0
    (eq. NS_amplitude from A(0) = A_0)."""
    values = np.asarray(parameters, dtype=np.float64)
    if values.ndim == 1:
        return AmplitudePlant(values, dt, float(getattr(case, "amplitude", 1.0)))
    names = tuple(p.name for p in uncertain_parameters(case))
    if names != ("nu", "amplitude") or values.shape[1] != 2:
        raise ValueError(f"{case.name}.pde: the amplitude plant takes the uncertain parameters "
                         f"(nu, amplitude), got {names} with values {values.shape}; leave the "
                         "other ranges unset")
    return AmplitudePlant(values, dt)


def _field_map(case: PDECase, settings: SMPCSettings, act: ActuatorSettings, states: np.ndarray,
               nu_nodes: np.ndarray, shapes: np.ndarray, dt: float, n_times: int
               ) -> OneStepMap:
    """The node-state map of a field state: ``surrogate`` (the shift map of the uniform
    input) or ``discretized`` (the spectral step of the m actuators ``shapes (m, nx)``)."""
    kind_map = settings.map
    if kind_map == "auto":
        kind_map = "surrogate" if act.kind == "uniform" else "discretized"
    if kind_map == "surrogate":
        if act.kind != "uniform":
            raise ValueError("smpc.map: 'surrogate' (the shift map) needs the uniform "
                             f"actuator; use map: discretized for actuators.kind = {act.kind!r}")
        shift = require(case, GalileanShift,
                        "smpc.map: surrogate (the shift map of the uniform input; "
                        "the alternative without it: smpc.map: discretized)")
        return GalileanShiftMap(states, case.lengths[0], shift.galilean_speed, dt)
    if kind_map == "discretized":
        from pinnpce.smpc.prediction.discretized_map import SpectralStepMap  # torch: only here

        return SpectralStepMap(case, states[:, 0], nu_nodes, shapes, dt,
                               int(settings.map_substeps), n_times=n_times,
                               scheme=settings.map_scheme)
    raise ValueError(f"smpc.map must be auto, surrogate or discretized, got {kind_map!r}")


def _field_model(case: PDECase, settings: SMPCSettings, x: np.ndarray, states: np.ndarray,
                 nu_nodes: np.ndarray, dt: float, n_times: int,
                 actuators: ActuatorSettings | None) -> _StateModel:
    """A field state over ``x (nx,)``: its map, the reference trajectory, the spectral plant
    with the actuators and the state weights of ``smpc.state_norm``."""
    act = settings.loop_actuators if actuators is None else actuators
    shapes = case.actuator_shapes(act.kind, int(act.count), x, act.width)
    step_map = _field_map(case, settings, act, states, nu_nodes, shapes, dt, n_times)
    plant_shapes = None if act.kind == "uniform" else shapes

    def reference(k: np.ndarray) -> np.ndarray:
        return case.reference_trajectory(np.asarray(k)[:, None] * dt, x[None, :])

    substeps = int(settings.plant_substeps)

    def make_plant(nu: np.ndarray) -> Plant:
        return SpectralPlant(case, nu, x, dt, substeps, shapes=plant_shapes)

    norm = settings.state_norm
    if norm not in ("sum", "mean"):
        raise ValueError(f"smpc.state_norm must be 'sum' or 'mean', got {norm!r}")
    state_weight = np.full(x.size, 1.0 if norm == "sum" else 1.0 / x.size)
    return _StateModel(step_map, reference, make_plant, state_weight, x)


def _inputs_and_cost(settings: SMPCSettings, model: _StateModel
                     ) -> tuple[InputSet, TrackingCost]:
    """The input set of ``smpc.input_bounds`` and the tracking cost (eq. smpc_cost: Q the
    state weights, R = ``input_weight``, the covariance weight 1 + ρ)."""
    bounds = settings.input_bounds
    m = int(model.step_map.n_inputs)
    inputs = InputSet(np.full(m, -np.inf if bounds is None else float(bounds[0])),
                      np.full(m, np.inf if bounds is None else float(bounds[1])))
    cost = TrackingCost(model.state_weight, np.full(m, float(settings.input_weight)),
                        variance_weight=1.0 + float(settings.rho), terminal_factor=1.0)
    return inputs, cost


def _setup_constraints(case: PDECase, settings: SMPCSettings, x: np.ndarray | None,
                       epsilon_p: float | np.ndarray | None, with_constraints: bool,
                       tightened: bool, families: list, moments: PCEMoments
                       ) -> ChanceConstraints | None:
    """The chance constraints of ``smpc.chance`` with ε_P (the config's number where
    ``epsilon_p`` is None), the ``pce`` back-off under the prior of ξ (``families``: one
    family per uncertain parameter), nominal where not ``tightened``."""
    eps = settings.chance.epsilon_p if epsilon_p is None else epsilon_p
    if isinstance(eps, str):
        if with_constraints:
            raise ValueError(f"smpc.chance.epsilon_p: {eps!r} is resolved from artifacts by "
                             "pinnpce.stages.smpc.resolve_epsilon; pass epsilon_p= (a number "
                             "or one per constraint row) to build_setup/run_experiment")
        eps = 0.0  # unconstrained controller (e.g. the MC baseline): ε_P is not used
    constraints = _chance_constraints(case, settings, x, np.asarray(eps, dtype=np.float64))
    if constraints is not None and constraints.quantile_kind == "pce":
        # the back-off under the prior of ξ in the moments' basis (the learning loop puts
        # the posterior's rule into each update's constraints)
        constraints = constraints.with_rule(quantile_rule(families, moments.basis))
    if constraints is not None and not tightened:
        constraints = constraints.with_tightening(False)
    return constraints


def _controller(settings: SMPCSettings, predictor: MomentPredictor, cost: TrackingCost,
                inputs: InputSet, active: ChanceConstraints | None
                ) -> QPController | GradientController:
    """The update solver of ``smpc.controller`` (``auto``: the QP for an affine map)."""
    horizon = int(settings.horizon)
    moves = settings.control_moves
    if settings.input_penalty not in ("per_step", "per_move"):
        raise ValueError("smpc.input_penalty must be 'per_step' or 'per_move', "
                         f"got {settings.input_penalty!r}")
    blocking = MoveBlocking(None if moves is None else int(moves))
    kind = settings.controller
    if kind == "auto":
        kind = "qp" if isinstance(predictor.map, AffineMap) else "gradient"
    if kind == "qp":
        return QPController(predictor, cost, inputs, horizon, blocking, active,
                            solver=settings.qp_solver,
                            slack_penalty=float(settings.slack_penalty),
                            qp_backend=str(settings.qp_backend),
                            per_move_penalty=settings.input_penalty == "per_move")
    if kind == "gradient":
        return GradientController(predictor, cost, inputs, horizon, blocking, active,
                                  max_iter=int(settings.max_iter), tol=float(settings.tol),
                                  optimizer=str(settings.optimizer),
                                  gn_max_iter=int(settings.gn_max_iter),
                                  gn_cg_iter=int(settings.gn_cg_iter),
                                  gn_tol=float(settings.gn_tol),
                                  constrained_optimizer=str(settings.constrained_optimizer),
                                  slack_penalty=float(settings.slack_penalty),
                                  qp_backend=str(settings.qp_backend),
                                  row_screening=settings.row_screening)
    raise ValueError(f"smpc.controller must be 'auto', 'qp' or 'gradient', got {kind!r}")


def build_setup(
    case: PDECase,
    datasets: Mapping[str, np.ndarray],
    settings: SMPCSettings,
    *,
    families: list[str] | None = None,
    epsilon_p: float | np.ndarray | None = None,
    with_constraints: bool = False,
    tightened: bool = True,
    actuators: ActuatorSettings | None = None,
) -> SMPCSetup:
    """Predictor, controller, reference and plant factory for ``case``.

    Args:
        case, settings: the PDE case and its validated ``smpc`` settings.
        datasets: the ``pce_fields`` datasets (``t (nt,)``, ``x (nx,)``[, ``y (ny,)``],
            ``nodes (N_s, 1)``, ``weights (N_s,)``, ``multi_indices (N_P, 1)``,
            ``node_fields (N_s, n_comp, nt, *space)``).
        families: polynomial family per ξ dimension (default the case's).
        epsilon_p: ε_P of the tightening, one number ``()`` or one per constraint row
            ``(q,)`` (default ``settings.chance.epsilon_p`` when that is a number).
        with_constraints: put the chance constraints into the controller.
        tightened: with them, use the tightened form (False: the nominal C μ ≤ b).
        actuators: how the input enters a field state (default ``settings.loop_actuators``,
            the paper's uniform input unless the config names a set; the sets of
            ``smpc.actuators.sweep`` in the actuator sweep).
    """
    settings = SMPCSettings.from_section(settings, f"{case.name}.smpc")
    t, dt = _time_grid(datasets)
    families = families or [p.pce_family for p in uncertain_parameters(case)]
    moments = PCEMoments(datasets["nodes"], datasets["weights"], datasets["multi_indices"],
                         families)
    nu_nodes = case.parameter.from_standard(np.asarray(datasets["nodes"])[:, 0])
    states = node_states(case, datasets)
    if isinstance(case, AmplitudeMode):
        model = _amplitude_model(case, settings, states, nu_nodes, dt, t.size)
    else:
        model = _field_model(case, settings, np.asarray(datasets["x"], dtype=np.float64),
                             states, nu_nodes, dt, t.size, actuators)
    predictor = MomentPredictor(model.step_map, moments)
    inputs, cost = _inputs_and_cost(settings, model)
    constraints = _setup_constraints(case, settings, model.x, epsilon_p, with_constraints,
                                     tightened, families, moments)
    controller = _controller(settings, predictor, cost, inputs,
                             constraints if with_constraints else None)
    n_steps = settings.n_steps or (t.size - 1)
    return SMPCSetup(predictor, controller, model.reference, int(n_steps),
                     int(settings.update_every), dt, model.make_plant, settings, constraints,
                     model.x)
