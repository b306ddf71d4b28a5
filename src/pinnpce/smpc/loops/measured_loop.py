"""The measured-state closed loop of one plant, with online Bayesian learning of ξ.

Algorithm alg:pinn_pce_smpc ends every update with "Measure or estimate the new state and
repeat". Here each plant (one true ξ, unknown to the controller) has its own loop; at every
update k = 0, r, 2r, … (r = ``update_every``):

1. measure: y = h(z_k) + e, e ~ N(0, σ_y² I), from the plant's own seeded generator
   (:class:`MeasurementModel`, :mod:`pinnpce.smpc.estimation.measurement`);
2. learn (``learning``): p(ξ | y_0:k) ∝ p(ξ) Π_j N(y_j; C w_P(t_j, ξ), (σ_y² + σ_m²) I)
   (:func:`~pinnpce.smpc.estimation.xi_posterior.update_posterior`) with C w_P(t_j, ξ) the sensor
   outputs of the *model map* (the surrogate at the prior nodes, advanced open loop with
   the inputs applied to this plant,
   :attr:`~pinnpce.smpc.estimation.posterior_maps.MapAtNodes.likelihood_map`
   or the prior map) as a prior-basis PCE; then the controller's map is
   rebuilt at the posterior's N_s Gauss nodes and its moments are taken in the posterior's
   orthonormal basis (:mod:`pinnpce.smpc.estimation.posterior_maps`);
3. estimate: ẑ_k from y and the prediction μ_k
   (:func:`~pinnpce.smpc.estimation.measurement.estimate_state`);
   the prediction is corrected by it (eq. smpc_initial): an offset d = ẑ_k − μ_k on every
   predicted state of the horizon (surrogate maps; the controller tracks r − d and the
   chance constraint uses b − C d) or the node states re-anchored to mean ẑ_k (discretized
   map);
4. tighten: the chance constraint's back-off (``pce``: the quantile under the posterior)
   plus ‖C_j‖ ε_P (with a conformal time profile ε_P(t), its max over the horizon's times,
   :meth:`~pinnpce.smpc.control.problem.ChanceConstraints.epsilon_window`), plus the estimate's
   own noise, Φ⁻¹(1 − δ_j) √(C_j Var(ẑ) C_jᵀ)
   (Var(ẑ) the per-value variance of the estimate; the rows here are pointwise);
5. solve and apply the first r inputs to the plant, the model map and the controller's map.

A measurement with a non-finite value keeps the previous estimate (the offset d, or the
controller's node states advanced from the last anchoring) and the previous posterior; it
is counted (``nan_measurement``). A posterior update that cannot be represented falls back
to the previous posterior (logged, counted in ``posterior_event``).

Times per update: ``update_seconds`` from the measurement to the solved plan (everything
above but applying the inputs), ``bayes_seconds`` the Bayesian update itself,
``solve_seconds`` the controller's solve.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import norm

from pinnpce.smpc.control.chance_quantile import quantile_rule
from pinnpce.smpc.estimation.measurement import estimate_state
from pinnpce.smpc.estimation.posterior_maps import MapAtNodes, posterior_moments
from pinnpce.smpc.estimation.xi_posterior import (
    PosteriorSettings,
    XiPosterior,
    prior_posterior,
    update_posterior,
)
from pinnpce.smpc.prediction.reprojection import anchor_node_states

__all__ = ["MeasurementModel", "PlantLoop", "run_plant_loop", "POSTERIOR_EVENTS"]

#: posterior_event codes per update
POSTERIOR_EVENTS = {"updated": 0, "skipped": 1, "fallback": 2, "none": -1}


@dataclass(frozen=True)
class MeasurementModel:
    """How a plant is measured and its state estimated (``smpc.measurement``).

    Attributes:
        sensors: :class:`~pinnpce.smpc.estimation.measurement.FullStateSensors`, ``PointSensors`` or
            ``TaylorGreenSensors`` (``measure``, ``output_coefficients``).
        noise_std: σ_y on every measured value (state units; NS: each velocity value).
        output_noise_std: σ of each output (``sensors.output_noise_std(σ_y)``).
        estimate: ``measured``, ``blend`` or ``offset``.
        correction: (n, r) the offset estimate's correction fields B (None: a constant).
        model_error_std: σ_m of the likelihood (the surrogate's error at the outputs).
        posterior: settings of the posterior of ξ; None: no learning.
    """

    sensors: Any
    noise_std: float
    output_noise_std: float
    estimate: str
    correction: np.ndarray | None
    model_error_std: float
    posterior: PosteriorSettings | None

    @property
    def learning(self) -> bool:
        return self.posterior is not None

    def estimate_state(self, y: np.ndarray, mean: np.ndarray, var: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """(ẑ (n,), Var ẑ (n,)) from a finite measurement y and the prediction's mean/var (n,)."""
        return estimate_state(self.estimate, y, mean, noise_std=self.output_noise_std,
                              prediction_var=var + self.model_error_std**2,
                              sensors=self.sensors, correction=self.correction)


@dataclass
class PlantLoop:
    """One plant's measured-state closed loop over K steps (U updates).

    Attributes:
        inputs: (K, m) applied inputs; states: (K + 1, n) plant states at t_0..t_K.
        predicted_mean, predicted_std: (K + 1, n) the controller's corrected prediction
            μ + d (anchored maps: μ) and √diag Σ at t_0..t_K.
        update_steps: (U,) k of every update.
        update_seconds, solve_seconds, bayes_seconds: (U,) the update's wall times (module
            docstring; bayes 0 without learning).
        costs, slack: (U,) J of the plan and its predicted constraint excess.
        statuses: solver status word per update; routes: the code path of each update's
            solve (:attr:`~pinnpce.smpc.control.controller.SolveResult.route`).
        nan_measurement: (U,) True where the measurement had a non-finite value.
        estimate_error: (U,) ‖ẑ − z‖₂/√n of the estimate used (the previous one after NaN).
        posterior_mean, posterior_std, posterior_ess: (U,) after each update (NaN: no learning).
        posterior_event: (U,) :data:`POSTERIOR_EVENTS` code of each update.
        backoff_first, backoff_mean: (U, q) the back-off m_j of the solved plan (quantile
            term, without ε_P) at the first predicted step, and its mean over the horizon.
        backoff_noise: (U, q) the estimate-noise term Φ⁻¹(1 − δ_j) √(C_j Var ẑ C_jᵀ).
        backoff_epsilon: (U, q) the error margin ‖C_j‖ ε_{P,j} the update used (with a
            conformal time profile, the max over its horizon's times).
        wall_seconds: the whole loop.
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
    backoff_epsilon: np.ndarray | None = None
    wall_seconds: float = 0.0
    final_posterior: XiPosterior | None = field(default=None, repr=False)
    routes: list[str] = field(default_factory=list)


def _event_code(event: str) -> int:
    for name in ("updated", "skipped", "fallback"):
        if event.startswith(name):
            return POSTERIOR_EVENTS[name]
    return POSTERIOR_EVENTS["none"]


def run_plant_loop(setup: Any, plant: Any, measurement: MeasurementModel,
                   rng: np.random.Generator, at_nodes: MapAtNodes | None = None) -> PlantLoop:
    """Run one plant's measured-state loop (module docstring) with a setup's controller.

    Args:
        setup: the :class:`~pinnpce.smpc.experiments.builders.SMPCSetup` (its predictor's map
            and moments at the prior nodes; restored afterwards, so one setup serves every plant).
        plant: a batch of ONE plant (``states()`` (1, n), ``advance(v (r, m))``).
        measurement: sensors, noise, estimate and the posterior settings.
        rng: the plant's noise generator (:func:`~pinnpce.smpc.estimation.measurement.plant_rng`).
        at_nodes: the map builder at posterior nodes (needed with learning).

    Returns:
        The :class:`PlantLoop`.
    """
    controller, predictor = setup.controller, setup.predictor
    prior_map, prior_moments = predictor.map, predictor.moments
    base_constraints = controller.constraints
    learning = measurement.learning
    if learning and at_nodes is None:
        raise ValueError("at_nodes: the learning loop needs the map builder at posterior nodes")
    correction = at_nodes.correction if at_nodes is not None else (
        "anchor" if hasattr(prior_map, "set_current") else "offset")
    n_steps, every = int(setup.n_steps), int(setup.update_every)
    if every < 1:
        raise ValueError(f"smpc.update_every must be >= 1, got {every}")
    model_map = at_nodes.likelihood_map if at_nodes is not None else None
    model_map = prior_map if model_map is None else model_map
    prior_map.reset()
    model_map.reset()
    z0 = plant.states()
    if z0.shape[0] != 1:
        raise ValueError(f"plant: the measured loop controls ONE plant, got {z0.shape[0]}")
    n = z0.shape[1]
    m = int(prior_map.n_inputs)
    posterior = prior_posterior(measurement.posterior) if learning else None
    rows = None if base_constraints is None else np.atleast_2d(base_constraints.rows)
    q = 0 if rows is None else rows.shape[0]
    rec: dict[str, list] = {key: [] for key in (
        "update_steps", "update_seconds", "solve_seconds", "bayes_seconds", "costs", "slack",
        "statuses", "routes", "nan", "est_err", "post_mean", "post_std", "post_ess", "post_event",
        "back_first", "back_mean", "back_noise", "back_eps")}
    inputs = np.zeros((n_steps, m))
    states = [z0[0].copy()]
    now = predictor.current()
    means, stds = [now.mean[0].copy()], [np.sqrt(now.variance()[0])]
    offset = np.zeros(n)
    estimate = z0[0].copy()
    estimate_var = np.zeros(n)
    plan: np.ndarray | None = None
    control_map = prior_map
    start = time.perf_counter()
    k = 0
    try:
        while k < n_steps:
            t_update = time.perf_counter()
            y = measurement.sensors.measure(states[-1], measurement.noise_std, rng)
            finite = bool(np.all(np.isfinite(y)))
            bayes = 0.0
            if learning:
                t_bayes = time.perf_counter()
                model = measurement.sensors.output_coefficients(
                    at_nodes.model_coefficients(model_map))
                posterior = update_posterior(posterior, y, model)
                bayes = time.perf_counter() - t_bayes
                if finite:
                    available = prior_map.steps_available()
                    horizon = int(controller.horizon) if available is None else min(
                        int(controller.horizon), int(available))
                    moments = posterior_moments(posterior)
                    anchor_to = None
                    if correction == "anchor":
                        raw = at_nodes.node_states(posterior, prior_map)[None]    # (1, N_s, n)
                        dev = moments.deviations(raw)[0]
                        estimate, estimate_var = measurement.estimate_state(
                            y, moments.mean(raw)[0], np.einsum("an,an->n", dev, dev))
                        anchor_to = estimate
                    control_map = at_nodes.build(posterior, prior_map, inputs[:k], horizon,
                                                 anchor_to)
                    predictor.map, predictor.moments = control_map, moments
            now = predictor.current()
            mu = now.mean[0]
            if finite and not (learning and correction == "anchor"):
                estimate, estimate_var = measurement.estimate_state(y, mu, now.variance()[0])
                if correction == "anchor":
                    control_map.set_current(anchor_node_states(
                        control_map.current(), predictor.moments.weights, estimate))
                else:
                    offset = estimate - mu
            if correction == "anchor":
                offset = np.zeros(n)
            noise_margin = np.zeros(q)
            if base_constraints is not None:
                constraints = base_constraints
                if base_constraints.tightened:
                    kappa = norm.ppf(1.0 - base_constraints.delta_rows)
                    noise_margin = kappa * np.sqrt((rows**2) @ estimate_var)
                constraints = constraints.with_bounds(base_constraints.bounds - rows @ offset
                                                      - noise_margin)
                if base_constraints.tightened and base_constraints.epsilon_profile is not None:
                    # the per-step conformal bound over the times this horizon predicts
                    constraints = constraints.with_epsilon(
                        base_constraints.epsilon_window(k + 1, controller.horizon_now()))
                if learning and constraints.quantile_kind == "pce":
                    constraints = constraints.with_rule(quantile_rule(posterior, posterior.basis))
                controller.constraints = constraints
            horizon = controller.horizon_now()
            result = controller.solve(setup.reference(k + 1 + np.arange(horizon)) - offset, plan)
            seconds = time.perf_counter() - t_update
            if base_constraints is not None:
                planned = predictor.predict(result.v)
                back = controller.constraints.backoff(planned.deviations @ rows.T)
                rec["back_first"].append(back.margin[0])
                rec["back_mean"].append(back.margin.mean(axis=0))
                rec["back_noise"].append(noise_margin)
                rec["back_eps"].append(controller.constraints.error_margin())
            apply = result.v[: min(every, n_steps - k)]
            applied = predictor.predict(apply)
            means.extend(applied.mean + offset)
            stds.extend(np.sqrt(applied.variance()))
            control_map.advance(apply)
            for other in {id(prior_map): prior_map, id(model_map): model_map}.values():
                if other is not control_map:
                    other.advance(apply)
            states.extend(plant.advance(apply)[:, 0])
            inputs[k : k + len(apply)] = apply
            rec["update_steps"].append(k)
            rec["update_seconds"].append(seconds)
            rec["solve_seconds"].append(result.solve_seconds)
            rec["bayes_seconds"].append(bayes)
            rec["costs"].append(result.cost)
            rec["slack"].append(result.slack_max)
            rec["statuses"].append(result.status)
            rec["routes"].append(result.route)
            rec["nan"].append(not finite)
            rec["est_err"].append(float(np.linalg.norm(estimate - states[-1 - len(apply)])
                                        / np.sqrt(n)))
            if posterior is not None:
                rec["post_mean"].append(posterior.mean)
                rec["post_std"].append(posterior.std)
                rec["post_ess"].append(posterior.ess)
                rec["post_event"].append(_event_code(posterior.last_event))
            else:
                rec["post_mean"].append(np.nan)
                rec["post_std"].append(np.nan)
                rec["post_ess"].append(np.nan)
                rec["post_event"].append(POSTERIOR_EVENTS["none"])
            plan = result.v[len(apply):]
            k += len(apply)
    finally:
        predictor.map, predictor.moments = prior_map, prior_moments
        controller.constraints = base_constraints
        prior_map.reset()
        model_map.reset()

    def arr(key: str, width: int | None = None) -> np.ndarray:
        values = rec[key]
        if width is not None and not values:
            return np.zeros((len(rec["update_steps"]), width))
        return np.asarray(values, dtype=np.float64)

    return PlantLoop(
        inputs=inputs, states=np.asarray(states), predicted_mean=np.asarray(means),
        predicted_std=np.asarray(stds), update_steps=np.asarray(rec["update_steps"]),
        update_seconds=arr("update_seconds"), solve_seconds=arr("solve_seconds"),
        bayes_seconds=arr("bayes_seconds"), costs=arr("costs"), slack=arr("slack"),
        statuses=list(rec["statuses"]), nan_measurement=np.asarray(rec["nan"], dtype=bool),
        estimate_error=arr("est_err"), posterior_mean=arr("post_mean"),
        posterior_std=arr("post_std"), posterior_ess=arr("post_ess"),
        posterior_event=np.asarray(rec["post_event"], dtype=np.int64),
        backoff_first=arr("back_first", q), backoff_mean=arr("back_mean", q),
        backoff_noise=arr("back_noise", q), backoff_epsilon=arr("back_eps", q),
        wall_seconds=time.perf_counter() - start,
        final_posterior=posterior, routes=list(rec["routes"]),
    )
