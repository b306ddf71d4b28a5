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
the problem of the whole loop is a :class:`LoopProblem`; what it records, update by update,
a :class:`LoopRecord`, turned into the immutable :class:`LoopRun` at the end. The
controller reads its problem data from its ``predictor`` and ``constraints``:
:func:`solve_update` points them at the view for that solve, and the loop points them back
at the :class:`LoopProblem`'s when it ends.

A measurement with a non-finite value keeps the previous estimate (the offset d, or the
controller's node states advanced from the last anchoring) and the previous posterior; it is
counted (``nan_measurement``). Times per update: ``update_seconds`` from the measurement to
the solved plan, ``bayes_seconds`` the Bayesian update itself, ``solve_seconds`` the solve.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache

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
from pinnpce.smpc.loops.plant import Plant
from pinnpce.smpc.prediction.predictor import MomentPredictor, OneStepMap, PredictedMoments
from pinnpce.smpc.prediction.reprojection import anchor_node_states

__all__ = ["Controller", "Feedback", "LoopProblem", "LoopRecord", "LoopRun", "POSTERIOR_EVENTS",
           "ReferenceFn", "UpdateView", "run_loop", "solve_update"]

ReferenceFn = Callable[[np.ndarray], np.ndarray]
Controller = QPController | GradientController

#: posterior_event codes per update
POSTERIOR_EVENTS = {"updated": 0, "skipped": 1, "fallback": 2, "none": -1}


@dataclass(frozen=True)
class LoopRun:
    """One closed loop over K steps (U updates) of a batch of B plants (B = 1 with feedback).

    Attributes:
        inputs: (K, m) applied inputs v_k on [t_k, t_{k+1}); states: (K + 1, B, n) plant states.
        predicted_mean, predicted_std: (K + 1, n) the controller's corrected prediction
            μ + d (anchored maps, no feedback: μ) and √diag Σ at t_0..t_K.
        update_steps: (U,) k of every update.
        update_seconds, solve_seconds, bayes_seconds: (U,) the update's wall times (measurement
            to solved plan; the solve; the Bayesian update, 0 without learning).
        costs, slack: (U,) J of the plan and its predicted constraint excess.
        statuses: solver status word per update; routes: the code path of each update's
            solve (:attr:`~pinnpce.smpc.control.controller.SolveResult.route`).
        nan_measurement: (U,) True where the measurement had a non-finite value.
        estimate_error: (U,) ‖ẑ − z‖₂/√n of the estimate used (NaN without feedback).
        posterior_mean, posterior_std, posterior_ess: (U,) after each update (NaN: no learning).
        posterior_event: (U,) :data:`POSTERIOR_EVENTS` code of each update.
        backoff_first, backoff_mean: (U, q) the back-off m_j of the solved plan (quantile
            term, without ε_P) at the first predicted step, and its mean over the horizon
            (zeros without feedback).
        backoff_noise: (U, q) the estimate-noise term Φ⁻¹(1 − δ_j) √(C_j Var ẑ C_jᵀ).
        backoff_epsilon: (U, q) the error margin ‖C_j‖ ε_{P,j} the update used.
        wall_seconds: the whole loop; final_posterior: p(ξ | y) at the end (None: no learning).
    """

    inputs: np.ndarray
    states: np.ndarray
    predicted_mean: np.ndarray
    predicted_std: np.ndarray
    update_steps: np.ndarray
    update_seconds: np.ndarray
    solve_seconds: np.ndarray
    bayes_seconds: np.ndarray
    costs: np.ndarray
    slack: np.ndarray
    statuses: list[str]
    nan_measurement: np.ndarray
    estimate_error: np.ndarray
    posterior_mean: np.ndarray
    posterior_std: np.ndarray
    posterior_ess: np.ndarray
    posterior_event: np.ndarray
    backoff_first: np.ndarray
    backoff_mean: np.ndarray
    backoff_noise: np.ndarray
    backoff_epsilon: np.ndarray
    wall_seconds: float = 0.0
    final_posterior: XiPosterior | None = field(default=None, repr=False)
    routes: list[str] = field(default_factory=list)

    def n_fallback(self) -> int:
        """Updates whose solve failed (status ``"fallback"``)."""
        return sum(status == "fallback" for status in self.statuses)

    def n_softened(self) -> int:
        """Updates whose plan is the soft (exact-penalty) QP's: no input met the chance rows
        (status ``"softened"``)."""
        return sum(status == "softened" for status in self.statuses)


def _event_code(event: str) -> int:
    for name in ("updated", "skipped", "fallback"):
        if event.startswith(name):
            return POSTERIOR_EVENTS[name]
    return POSTERIOR_EVENTS["none"]


_PER_UPDATE = ("update_steps", "update_seconds", "solve_seconds", "bayes_seconds", "costs",
               "slack", "statuses", "routes", "nan", "est_err", "post_mean", "post_std",
               "post_ess", "post_event", "back_first", "back_mean", "back_noise", "back_eps")


def _plan_row_deviations(predictor: MomentPredictor, v: np.ndarray, rows: np.ndarray
                         ) -> np.ndarray:
    """C d_α,i (N, P, q) of the plan v (N, m) for rows C (q, n): the predictor's deviations
    (without its mean) in the constraint rows, from what the solve already formed where the
    map keeps it (equal to C applied to the deviations of ``predict(v)`` to round-off):
    the shift map's spectral rows (``rows_linearization``: C z without a transform back to
    the grid, its phase table kept from the solve's last evaluation at v), or the node
    states of the discretized map's last linearized rollout when it was of v at this time
    index; else the full prediction."""
    step_map = predictor.map
    if hasattr(step_map, "rows_linearization"):
        return predictor.moments.deviations(step_map.rows_linearization(v, rows)[0])
    last = getattr(step_map, "_last_rollout", None)  # SpectralStepMap.linearize keeps it
    if (last is not None and last.map is step_map and last.start == step_map.time_index
            and np.array_equal(last.v, v)):
        states = last.states
    else:
        states = step_map.predict(v)
    return predictor.moments.deviations(states) @ rows.T


class LoopRecord:
    """The trajectories and per-update records of one running loop (one list per quantity).

    ``z0`` (B, n) the plant states at t_0, ``now`` the controller's moments at t_0,
    ``constraints`` the problem's (None: no back-off records), ``measured`` whether the loop
    has feedback (estimate errors and back-off terms are recorded).
    """

    def __init__(self, n_steps: int, m: int, z0: np.ndarray, now: PredictedMoments,
                 constraints: ChanceConstraints | None, measured: bool) -> None:
        self.start = time.perf_counter()
        self.inputs = np.zeros((n_steps, m))
        self.states = [z0.copy()]
        self.means, self.stds = [now.mean[0].copy()], [np.sqrt(now.variance()[0])]
        self.rows = None if constraints is None else np.atleast_2d(constraints.rows)
        self.measured = measured
        self.rec: dict[str, list] = {key: [] for key in _PER_UPDATE}

    def last_state(self) -> np.ndarray:
        """(n,) the state of the one plant now."""
        return self.states[-1][0]

    def solved(self, view: UpdateView, result: SolveResult, seconds: float,
               constraints: ChanceConstraints | None, noise_margin: np.ndarray) -> None:
        """Record one update's solve (and, with feedback and constraints, its back-off terms;
        ``noise_margin`` (q,) the estimate-noise term of its constraints)."""
        rec = self.rec
        for key, value in (("update_seconds", seconds), ("solve_seconds", result.solve_seconds),
                           ("bayes_seconds", view.bayes_seconds), ("costs", result.cost),
                           ("slack", result.slack_max), ("statuses", result.status),
                           ("routes", result.route), ("nan", not view.finite)):
            rec[key].append(value)
        if self.measured and self.rows is not None and constraints is not None:
            back = constraints.backoff(_plan_row_deviations(view.predictor, result.v,
                                                            self.rows))
            rec["back_first"].append(back.margin[0])
            rec["back_mean"].append(back.margin.mean(axis=0))
            rec["back_noise"].append(noise_margin)
            rec["back_eps"].append(constraints.error_margin())

    def predicted(self, applied: PredictedMoments, offset: np.ndarray | None) -> None:
        """Record the controller's moments at the applied steps (μ + d, √diag Σ); ``offset``
        (n,) d, None without feedback."""
        self.means.extend(applied.mean if offset is None else applied.mean + offset)
        self.stds.extend(np.sqrt(applied.variance()))

    def applied(self, k: int, apply: np.ndarray, states: np.ndarray, view: UpdateView) -> None:
        """Record the inputs ``apply`` (r, m) applied from step k, the plant states (r, B, n)
        after them, and the estimate and posterior of the update."""
        rec = self.rec
        measured_state = self.states[-1]
        self.states.extend(states)
        self.inputs[k : k + len(apply)] = apply
        rec["update_steps"].append(k)
        error = np.nan
        if self.measured:
            error = float(np.linalg.norm(view.estimate - measured_state[0])
                          / np.sqrt(measured_state.shape[1]))
        rec["est_err"].append(error)
        post = view.posterior
        rec["post_mean"].append(np.nan if post is None else post.mean)
        rec["post_std"].append(np.nan if post is None else post.std)
        rec["post_ess"].append(np.nan if post is None else post.ess)
        rec["post_event"].append(POSTERIOR_EVENTS["none"] if post is None
                                 else _event_code(post.last_event))

    def _array(self, key: str, width: int | None = None) -> np.ndarray:
        values = self.rec[key]
        if width is not None and not values:
            return np.zeros((len(self.rec["update_steps"]), width))
        return np.asarray(values, dtype=np.float64)

    def result(self, posterior: XiPosterior | None) -> LoopRun:
        """The :class:`LoopRun` of what was recorded (wall time since creation)."""
        q = 0 if self.rows is None else self.rows.shape[0]
        a, rec = self._array, self.rec
        return LoopRun(
            inputs=self.inputs, states=np.asarray(self.states),
            predicted_mean=np.asarray(self.means), predicted_std=np.asarray(self.stds),
            update_steps=np.asarray(rec["update_steps"]), update_seconds=a("update_seconds"),
            solve_seconds=a("solve_seconds"), bayes_seconds=a("bayes_seconds"),
            costs=a("costs"), slack=a("slack"), statuses=list(rec["statuses"]),
            nan_measurement=np.asarray(rec["nan"], dtype=bool), estimate_error=a("est_err"),
            posterior_mean=a("post_mean"), posterior_std=a("post_std"),
            posterior_ess=a("post_ess"),
            posterior_event=np.asarray(rec["post_event"], dtype=np.int64),
            backoff_first=a("back_first", q), backoff_mean=a("back_mean", q),
            backoff_noise=a("back_noise", q), backoff_epsilon=a("back_eps", q),
            wall_seconds=time.perf_counter() - self.start, final_posterior=posterior,
            routes=list(rec["routes"]))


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
    correction: str = "offset"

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
        The :class:`LoopRun`.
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
    control_map = at_nodes.build(posterior, maps.prior, applied, horizon, anchor_to, moments)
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
        noise_margin = _noise_quantiles(base.delta_rows.tobytes()) * np.sqrt(
            (rows**2) @ view.variance)
    constraints = base.with_bounds(base.bounds - rows @ view.offset - noise_margin)
    if base.tightened and base.epsilon_profile is not None:
        # the per-step conformal bound over the times this horizon predicts
        constraints = constraints.with_epsilon(
            base.epsilon_window(k + 1, _horizon(problem, view)))
    if view.posterior is not None and constraints.quantile_kind == "pce":
        constraints = constraints.with_rule(quantile_rule(view.posterior, view.posterior.basis))
    return constraints, noise_margin


@lru_cache(maxsize=16)
def _noise_quantiles(risk: bytes) -> np.ndarray:
    """Φ⁻¹(1 − δ_j) (q,) of the risk levels δ (q,) given as float64 bytes (fixed over a
    loop: one scipy call per constraint set, not per update); read-only."""
    quantiles = np.asarray(norm.ppf(1.0 - np.frombuffer(risk, dtype=np.float64)))
    quantiles.setflags(write=False)
    return quantiles


def _apply(problem: LoopProblem, maps: _PlantMaps, plant: Plant, view: UpdateView,
           result: SolveResult, record: LoopRecord, k: int) -> tuple[np.ndarray, int]:
    """Step 5: apply the first r inputs of the plan to the maps and the plant and record them.
    Returns (the rest of the plan, the number applied)."""
    apply = result.v[: min(int(problem.update_every), problem.n_steps - k)]
    record.predicted(view.predictor.predict(apply), view.offset)
    maps.advance(view.predictor.map, apply)
    record.applied(k, apply, plant.advance(apply), view)
    return result.v[len(apply):], len(apply)
