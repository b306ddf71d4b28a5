"""The closed loop: a controller against a plant, update by update (Algorithm alg:pinn_pce_smpc).

Algorithm alg:pinn_pce_smpc, lines 5–11, ends every update with "Measure or estimate the new
state and repeat". At every update k = 0, r, 2r, … (r = ``update_every``) :func:`run_loop`

1. measures (with a :class:`Feedback`): y = h(z_k) + e, e ~ N(0, σ_y² I), from the plant's
   own seeded generator (:class:`~pinnpce.smpc.estimation.measurement.MeasurementModel`);
2. learns (``learning``): p(ξ | y_0:k) ∝ p(ξ) Π_j N(y_j; C w_P(t_j, ξ), (σ_y² + σ_m²) I)
   (:func:`~pinnpce.smpc.estimation.xi_posterior.update_posterior`) with C w_P(t_j, ξ) the
   sensor outputs of the *model map* (the surrogate at the prior nodes, advanced open loop
   with the inputs applied to this plant,
   :attr:`~pinnpce.smpc.estimation.posterior_maps.MapAtNodes.likelihood_map` or the prior
   map); the controller's map is then rebuilt at the posterior's N_s Gauss nodes, its
   moments taken in the posterior's orthonormal basis
   (:mod:`pinnpce.smpc.estimation.posterior_maps`);
3. estimates ẑ_k from y and the prediction μ_k
   (:func:`~pinnpce.smpc.estimation.measurement.estimate_state`) and corrects the
   prediction by it (eq. smpc_initial): an offset d = ẑ_k − μ_k on every predicted state
   of the horizon (surrogate maps; the controller tracks r − d and the chance constraint
   uses b − C d) or the node states re-anchored to mean ẑ_k (discretized map);
4. tightens the chance constraint by the estimate's own noise Φ⁻¹(1 − δ_j) √(C_j Var(ẑ) C_jᵀ)
   on top of its back-off and ‖C_j‖ ε_P (a conformal time profile ε_P(t): its max over the
   horizon's times, :meth:`~pinnpce.smpc.control.problem.ChanceConstraints.epsilon_window`);
5. solves and applies the first r inputs to the plant, the model map and the controller's map;
   the next update is warm-started from the plan shifted by r steps.

The paper-verification loop (``smpc.feedback: none``) is the special case without a
:class:`Feedback`: the state estimate is the controller's own node states advanced by the
surrogate with the applied inputs (the paper's line 10; exact with respect to the model, no
noise, no learning), so d = 0, nothing is re-estimated and the plant can be a whole batch
(the B true draws and the N_s nodes driven by one input sequence).

What one update solves with is an immutable :class:`UpdateView` (the control map and its
moments, the state estimate, the posterior), made anew each update from the previous one;
the problem of the whole loop is a :class:`LoopProblem`. The controller reads its problem
data from its ``predictor`` and ``constraints``: :func:`solve_update` points them at the
view for that solve, and the loop points them back at the :class:`LoopProblem`'s when it ends.

A measurement with a non-finite value keeps the previous estimate (the offset d, or the
controller's node states advanced from the last anchoring) and the previous posterior; it is
counted (``nan_measurement``). Times per update: ``update_seconds`` from the measurement to
the solved plan, ``bayes_seconds`` the Bayesian update itself, ``solve_seconds`` the solve.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.stats import norm

from pinnpce.progress import Progress
from pinnpce.smpc.control.chance_quantile import quantile_rule
from pinnpce.smpc.control.controller import SolveResult
from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.control.problem import ChanceConstraints
from pinnpce.smpc.control.qp_controller import QPController
from pinnpce.smpc.estimation.measurement import MeasurementModel
from pinnpce.smpc.estimation.posterior_maps import MapAtNodes, posterior_moments
from pinnpce.smpc.estimation.xi_posterior import XiPosterior, prior_posterior, update_posterior
from pinnpce.smpc.loops.loop_record import POSTERIOR_EVENTS, LoopRecord, LoopRun
from pinnpce.smpc.loops.plant import Plant
from pinnpce.smpc.prediction.predictor import MomentPredictor, OneStepMap
from pinnpce.smpc.prediction.reprojection import anchor_node_states

__all__ = ["Controller", "Feedback", "LoopProblem", "LoopRun", "POSTERIOR_EVENTS", "ReferenceFn",
           "UpdateView", "run_loop", "solve_update"]

ReferenceFn = Callable[[np.ndarray], np.ndarray]
Controller = QPController | GradientController


@dataclass(frozen=True)
class LoopProblem:
    """What one closed loop solves, fixed over the loop.

    Attributes:
        controller: the update solver (its caches persist from update to update and loop to loop).
        predictor: the node-state map at the prior nodes and its moments.
        constraints: the chance constraints before the estimate's correction (None: none).
        reference: k (N,) integer step indices -> r (N, n), the target at t_k.
        n_steps: K control steps; update_every: r steps between re-solves.
    """

    controller: Controller
    predictor: MomentPredictor
    constraints: ChanceConstraints | None
    reference: ReferenceFn
    n_steps: int
    update_every: int

    def __post_init__(self) -> None:
        if int(self.update_every) < 1:
            raise ValueError(f"smpc.update_every must be >= 1, got {self.update_every}")


@dataclass(frozen=True)
class Feedback:
    """How one plant is measured: the model, the plant's noise generator
    (:func:`~pinnpce.smpc.estimation.measurement.plant_rng`) and, with learning, the map
    builder at posterior nodes."""

    measurement: MeasurementModel
    rng: np.random.Generator
    at_nodes: MapAtNodes | None = None

    def __post_init__(self) -> None:
        if self.measurement.learning and self.at_nodes is None:
            raise ValueError("at_nodes: the learning loop needs the map builder at "
                             "posterior nodes")


@dataclass(frozen=True)
class UpdateView:
    """What one update predicts and solves with (made anew every update).

    Attributes:
        predictor: the control map (prior nodes, or rebuilt at the posterior's) and its moments.
        offset: (n,) d = ẑ − μ added to the prediction (zero for an anchored map; None
            without feedback: the prediction is the state).
        estimate, variance: (n,) ẑ and Var ẑ of the last finite measurement (None without
            feedback).
        posterior: p(ξ | y_0:k) after this update's measurement (None: no learning).
        finite: whether this update's measurement was finite; bayes_seconds: its Bayesian update.
    """

    predictor: MomentPredictor
    offset: np.ndarray | None
    estimate: np.ndarray | None
    variance: np.ndarray | None
    posterior: XiPosterior | None = None
    finite: bool = True
    bayes_seconds: float = 0.0


@dataclass(frozen=True)
class _PlantMaps:
    """The maps one loop advances besides the controller's: the prior map of the problem and
    the model map of the likelihood (the prior one without learning), and how an estimate
    corrects the prediction (``offset`` or ``anchor``)."""

    prior: OneStepMap
    model: OneStepMap
    correction: str = field(default="offset")

    @staticmethod
    def of(problem: LoopProblem, feedback: Feedback | None) -> _PlantMaps:
        prior = problem.predictor.map
        at_nodes = None if feedback is None else feedback.at_nodes
        if at_nodes is not None:
            model = prior if at_nodes.likelihood_map is None else at_nodes.likelihood_map
            return _PlantMaps(prior, model, at_nodes.correction)
        return _PlantMaps(prior, prior, "anchor" if hasattr(prior, "set_current") else "offset")

    def advance(self, control_map: OneStepMap, v: np.ndarray) -> None:
        """Advance the control map, the prior map and the model map (each once) by v (r, m)."""
        control_map.advance(v)
        for other in {id(self.prior): self.prior, id(self.model): self.model}.values():
            if other is not control_map:
                other.advance(v)

    def reset(self) -> None:
        self.prior.reset()
        self.model.reset()


def solve_update(controller: Controller, view: UpdateView,
                 constraints: ChanceConstraints | None, reference: np.ndarray,
                 warm: np.ndarray | None) -> SolveResult:
    """One solve of ``controller`` with the view's predictor and ``constraints``;
    ``reference`` (N, n) at t_{k+1..k+N}, ``warm`` (N', m) the previous plan or None."""
    _bind(controller, view.predictor, constraints)
    return controller.solve(reference, warm)


def _bind(controller: Controller, predictor: MomentPredictor,
          constraints: ChanceConstraints | None) -> None:
    """Point the controller's problem data at ``predictor`` and ``constraints``."""
    controller.predictor, controller.constraints = predictor, constraints


def run_loop(problem: LoopProblem, plant: Plant, feedback: Feedback | None = None,
             bar: Progress | None = None) -> LoopRun:
    """Run the closed loop (module docstring) for ``problem.n_steps`` steps from k = 0.

    Args:
        problem: the controller, the prior predictor, the constraints, the reference.
        plant: ``states() -> (B, n)``, ``advance(v (r, m)) -> (r, B, n)``; B = 1 with feedback.
        feedback: the plant's measurement; None: the paper-verification special case.
        bar: progress over the steps (None: none).

    Returns:
        The :class:`~pinnpce.smpc.loops.loop_record.LoopRun`.
    """
    maps = _PlantMaps.of(problem, feedback)
    maps.reset()
    z0 = plant.states()
    if feedback is not None and z0.shape[0] != 1:
        raise ValueError(f"plant: the measured loop controls ONE plant, got {z0.shape[0]}")
    view = _first_view(problem, feedback, z0)
    record = LoopRecord(problem.n_steps, int(maps.prior.n_inputs), z0, problem.predictor.current(),
                        problem.constraints, feedback is not None)
    plan: np.ndarray | None = None
    k = 0
    try:
        while k < problem.n_steps:
            start = time.perf_counter()
            if feedback is not None:
                view = _measured_view(problem, feedback, maps, view, record, k)
            constraints, noise_margin = _update_constraints(problem, view, k)
            result = solve_update(problem.controller, view, constraints,
                                  _reference_window(problem, view, k), plan)
            record.solved(view, result, time.perf_counter() - start, constraints, noise_margin)
            plan, n_applied = _apply(problem, maps, plant, view, result, record, k)
            k += n_applied
            if bar is not None:
                bar.update(n_applied)
    finally:
        _bind(problem.controller, problem.predictor, problem.constraints)
        maps.reset()
    return record.result(view.posterior)


def _first_view(problem: LoopProblem, feedback: Feedback | None, z0: np.ndarray) -> UpdateView:
    """The view before the first measurement: the prior predictor, d = 0, ẑ = z_0 (one
    plant), Var ẑ = 0; without feedback no offset (None) and no estimate."""
    if feedback is None:
        return UpdateView(problem.predictor, None, None, None)
    n = z0.shape[1]
    posterior = None
    if feedback.measurement.posterior is not None:
        posterior = prior_posterior(feedback.measurement.posterior)
    return UpdateView(problem.predictor, np.zeros(n), z0[0].copy(), np.zeros(n), posterior)


def _horizon(problem: LoopProblem, view: UpdateView) -> int:
    """N_p, shortened to the steps the view's map still covers (as the controller's
    ``horizon_now`` reads it once the view is bound)."""
    available = view.predictor.map.steps_available()
    horizon = int(problem.controller.horizon)
    return horizon if available is None else min(horizon, int(available))


def _reference_window(problem: LoopProblem, view: UpdateView, k: int) -> np.ndarray:
    """r − d (N, n) at t_{k+1..k+N}, N the horizon the view's map still covers."""
    horizon = _horizon(problem, view)
    if horizon < 1:
        raise ValueError(
            f"the prediction map covers no step beyond k = {k}; the closed loop needs "
            f"{problem.n_steps} steps (extend the surrogate's time grid)")
    window = problem.reference(k + 1 + np.arange(horizon))
    return window if view.offset is None else window - view.offset


def _measured_view(problem: LoopProblem, feedback: Feedback, maps: _PlantMaps,
                   previous: UpdateView, record: LoopRecord, k: int) -> UpdateView:
    """Steps 1–3 of the module docstring: measure, learn, estimate; the next view."""
    meas = feedback.measurement
    y = meas.sensors.measure(record.last_state(), meas.noise_std, feedback.rng)
    finite = bool(np.all(np.isfinite(y)))
    view = replace(previous, finite=finite, bayes_seconds=0.0)
    anchored_by_learning = False
    if meas.learning:
        view = _learn(problem, feedback, maps, view, y, record.inputs[:k])
        anchored_by_learning = maps.correction == "anchor"
    now = view.predictor.current()
    estimate, variance, offset = view.estimate, view.variance, view.offset
    if finite and not anchored_by_learning:
        estimate, variance = meas.estimate_state(y, now.mean[0], now.variance()[0])
        if maps.correction == "anchor":
            control_map = view.predictor.map
            control_map.set_current(anchor_node_states(
                control_map.current(), view.predictor.moments.weights, estimate))
        else:
            offset = estimate - now.mean[0]
    if maps.correction == "anchor":
        offset = np.zeros(offset.shape)
    return replace(view, offset=offset, estimate=estimate, variance=variance)


def _learn(problem: LoopProblem, feedback: Feedback, maps: _PlantMaps, view: UpdateView,
           y: np.ndarray, applied: np.ndarray) -> UpdateView:
    """Step 2: the posterior after y and (finite y) the control map at its nodes, anchored to
    the estimate where the map is; ``applied`` (k, m) the inputs so far."""
    at_nodes = feedback.at_nodes
    assert at_nodes is not None
    start = time.perf_counter()
    sensors = feedback.measurement.sensors
    model = sensors.output_coefficients(at_nodes.model_coefficients(maps.model))
    posterior = update_posterior(view.posterior, y, model)
    view = replace(view, posterior=posterior, bayes_seconds=time.perf_counter() - start)
    if not view.finite:
        return view
    available = maps.prior.steps_available()
    horizon = int(problem.controller.horizon) if available is None else min(
        int(problem.controller.horizon), int(available))
    moments = posterior_moments(posterior)
    anchor_to = None
    if maps.correction == "anchor":
        raw = at_nodes.node_states(posterior, maps.prior)[None]         # (1, N_s, n)
        dev = moments.deviations(raw)[0]
        estimate, variance = feedback.measurement.estimate_state(
            y, moments.mean(raw)[0], np.einsum("an,an->n", dev, dev))
        view = replace(view, estimate=estimate, variance=variance)
        anchor_to = estimate
    control_map = at_nodes.build(posterior, maps.prior, applied, horizon, anchor_to)
    return replace(view, predictor=MomentPredictor(control_map, moments))


def _update_constraints(problem: LoopProblem, view: UpdateView, k: int
                        ) -> tuple[ChanceConstraints | None, np.ndarray]:
    """Step 4: the constraints of this update (b − C d − the estimate-noise margin, the
    conformal ε_P window, the posterior's quantile rule) and the noise margin (q,)."""
    base = problem.constraints
    if base is None:
        return None, np.zeros(0)
    rows = np.atleast_2d(base.rows)
    noise_margin = np.zeros(rows.shape[0])
    if view.offset is None:
        return base, noise_margin  # no feedback: the constraints as built
    if base.tightened:
        noise_margin = norm.ppf(1.0 - base.delta_rows) * np.sqrt((rows**2) @ view.variance)
    constraints = base.with_bounds(base.bounds - rows @ view.offset - noise_margin)
    if base.tightened and base.epsilon_profile is not None:
        # the per-step conformal bound over the times this horizon predicts
        constraints = constraints.with_epsilon(
            base.epsilon_window(k + 1, _horizon(problem, view)))
    if view.posterior is not None and constraints.quantile_kind == "pce":
        constraints = constraints.with_rule(quantile_rule(view.posterior, view.posterior.basis))
    return constraints, noise_margin


def _apply(problem: LoopProblem, maps: _PlantMaps, plant: Plant, view: UpdateView,
           result: SolveResult, record: LoopRecord, k: int) -> tuple[np.ndarray, int]:
    """Step 5: apply the first r inputs of the plan to the maps and the plant and record them.
    Returns (the rest of the plan, the number applied)."""
    apply = result.v[: min(int(problem.update_every), problem.n_steps - k)]
    record.predicted(view.predictor.predict(apply), view.offset)
    maps.advance(view.predictor.map, apply)
    record.applied(k, apply, plant.advance(apply), view)
    return result.v[len(apply):], len(apply)
