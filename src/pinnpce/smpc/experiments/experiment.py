"""The paper-verification experiment of one case: controlled, uncontrolled, open-loop optimum, risk.

``smpc.feedback: none`` (the measured-state default is
:mod:`pinnpce.smpc.experiments.measured_experiment`):
:func:`run_experiment` runs, from the PINN-PCE fields,

1. the uncontrolled plant (all inputs 0);
2. the PINN-PCE SMPC closed loop without state constraints (the paper's set-up):
   tracking metrics and update times;
3. the best open-loop input sequence over the whole horizon for the same
   model and cost (:func:`pinnpce.smpc.loops.closed_loop.best_open_loop`), and the
   closed-loop cost relative to it;
4. where a chance constraint is configured, the closed loop with it, once
   tightened (eq. smpc_chance_tightened) and once nominal (C μ ≤ b), and the
   empirical violation rates over the true-ξ plant batch; where ε_P > 0 also a third
   closed loop with the paper's tightening but ε_P = 0 (label ``tightened_eps0``), so
   the rate is reported with the full tightening, with Φ⁻¹(1 − δ)σ alone, and without;
5. the risk sweep ``smpc.chance.delta_sweep``: for every δ listed, a real closed loop
   with the constraint tightened at that δ (the run of step 4 is reused where δ equals
   ``smpc.chance.delta``). The nominal constraint C μ ≤ b does not depend on δ, so the
   untightened rate of every δ is that of the one nominal run of step 4.

:func:`closed_loop_metrics` turns the results into flat metrics;
:func:`pinnpce.smpc.experiments.closed_loop_artifact.closed_loop_datasets` lays them out as the
``closed_loop`` artifact. What the state is and which closed form verifies it are the
case's capabilities (:class:`~pinnpce.pdes.base.AmplitudeMode`,
:class:`~pinnpce.pdes.base.ClosedForm`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pinnpce.pdes.base import AmplitudeMode, ClosedForm, PDECase, exact_fields
from pinnpce.smpc.control.controller import route_counts
from pinnpce.smpc.control.problem import measured_output_error
from pinnpce.smpc.experiments.builders import (
    SMPCSetup,
    build_setup,
    node_states,
    surrogate_model_map,
)
from pinnpce.smpc.experiments.conformal_margin import ConformalMargin, epsilon_at, tightening_at
from pinnpce.smpc.experiments.metrics import (
    amplitude_rmse,
    chance_setting_metrics,
    integrated_expected_error,
    mean_squared_error_at,
    pointwise_relative_max,
    relative_l2_at,
    violation_rates,
)
from pinnpce.smpc.experiments.plant_batch import (
    CONSTRAINED_SUFFIX,
    PlantBatchViews,
    sweep_deltas,
    true_parameter_batch,
)
from pinnpce.smpc.experiments.settings import ActuatorSettings, SMPCSettings
from pinnpce.smpc.loops.closed_loop import (
    ClosedLoopResult,
    best_open_loop,
    closed_loop_cost,
    fallback_count,
    run_closed_loop,
    softened_count,
)
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap

__all__ = ["Experiment", "run_experiment", "closed_loop_metrics", "delta_sweep_arrays",
           "verification_fields", "measured_epsilon"]


logger = logging.getLogger(__name__)


def verification_fields(case: PDECase, datasets: Mapping[str, np.ndarray]
                        ) -> dict[str, np.ndarray] | None:
    """The fields with the node states replaced by the closed-form solution at the nodes.

    The paper's "independent PCE-SMPC verification calculation": the same SMPC with
    a surrogate-error-free prediction, for a case with a
    :class:`~pinnpce.pdes.base.ClosedForm` (Taylor–Green A = e^{−2νt} on the mode, eqs.
    ns_u–ns_v; Burgers Cole–Hopf, eq. burgers_analytical): ``node_fields`` =
    :func:`~pinnpce.pdes.base.exact_fields` on the fields' grid at ν(ξ_j), (N_s, n_comp,
    nt, *space). ``None`` for cases without a closed form (KdV).

    Args:
        datasets: the ``pce_fields`` datasets (``nodes (N_s, 1)``, the grid axes ``t (nt,)``,
            ``x (nx,)``[, ``y (ny,)``], ``node_fields (N_s, n_comp, nt, *space)``, ...).

    Returns:
        ``datasets`` with ``node_fields`` ``(N_s, n_comp, nt, *space)`` replaced, or None.
    """
    if not isinstance(case, ClosedForm):
        return None
    nu = case.parameter.from_standard(np.asarray(datasets["nodes"])[:, 0])
    grid = {name: np.asarray(datasets[name], dtype=np.float64)
            for name in ("t", *case.space_names)}
    return {**datasets, "node_fields": exact_fields(case, grid, nu)}


def measured_epsilon(case: PDECase, datasets: Mapping[str, np.ndarray],
                     reference: Mapping[str, np.ndarray], settings: SMPCSettings
                     ) -> dict[str, np.ndarray]:
    """ε_{P,j} of ``smpc.chance.epsilon_p: measured``: the surrogate's error at each
    constrained output against the reference solver, at the quadrature nodes.

    With the chance constraint rows C_j (q, n) of :func:`build_setup`, the predictor's
    node states with zero input z_PINN^(i)(t_k) (i = 1..N_s the Gauss nodes of
    ``datasets``, k = 0..nt−1 every time of the fields' grid, i.e. every time a
    prediction can reach) and the reference node states z_ref^(i)(t_k) (``reference``:
    the ``reference_fields`` datasets at the same nodes on the same t/x[/y] grid; the NS
    state is the Taylor–Green amplitude of both, eq. NS_spatial_amp_equiv):

        ε_{P,j} = max_{i, k} |C_j (z_PINN^(i)(t_k) − z_ref^(i)(t_k))| / ‖C_j‖₂

    (the sup norm over nodes and times of the error at the output; ‖C_j‖₂ = 1 for the
    configured pointwise rows). For the Galilean shift map (uniform input on
    Burgers/KdV) the controlled prediction is the uncontrolled node field translated by
    an input-dependent X(t) (plus a common offset that cancels in the error), so the
    maximum is also taken over every circular grid translation of the error field
    (:func:`~pinnpce.smpc.control.problem.measured_output_error`, ``translations=True``):
    for a pointwise row, max over x, nodes and times of |u_PINN − u_ref|. The NS
    amplitude map adds the forced response to the PINN amplitude, so its error does
    not depend on the input. For the ``discretized`` map of a field z_PINN is that map's
    own zero-input rollout from the PINN node states at t = 0; for the ``discretized``
    amplitude map (the exact ODE from the node states) it is the PINN-PCE amplitude, the
    surrogate its parameter is learned through
    (:func:`~pinnpce.smpc.experiments.builders.surrogate_model_map`).

    ``datasets``: the ``pce_fields`` datasets (``t (nt,)``, ``nodes (N_s, 1)``, ``node_fields
    (N_s, n_comp, nt, *space)``, ...); ``reference``: the ``reference_fields`` datasets,
    ``node_fields`` ``(N_s, n_comp, nt, *space)`` on the same grid.

    Returns ``{"epsilon_p": (q,), "epsilon_p_untranslated": (q,)}`` (the second without
    the translations; equal to the first for maps that do not translate); empty arrays
    when no chance constraint is configured.
    """
    setup = build_setup(case, datasets, settings.with_chance(epsilon_p=0.0), epsilon_p=0.0)
    if setup.constraints is None:
        return {"epsilon_p": np.zeros(0), "epsilon_p_untranslated": np.zeros(0)}
    step_map = surrogate_model_map(case, datasets, setup)
    predicted = _zero_input_rollout(step_map, np.asarray(datasets["t"]).size)  # (N_s, nt, n)
    ref_states = node_states(case, reference)
    ref_states = ref_states[..., None] if ref_states.ndim == 2 else ref_states
    ref_states = ref_states[:, : predicted.shape[1]]
    rows = np.atleast_2d(setup.constraints.rows)
    fixed = measured_output_error(rows, predicted, ref_states)
    if isinstance(step_map, GalileanShiftMap):
        moving = measured_output_error(rows, predicted, ref_states, translations=True)
    else:
        moving = fixed
    return {"epsilon_p": moving, "epsilon_p_untranslated": fixed}


def _zero_input_rollout(step_map: Any, n_times: int) -> np.ndarray:
    """The node states ``(N_s, n_t, n)`` of ``step_map`` (reset) with zero input from its
    current state over the first ``n_t`` ≤ ``n_times`` grid times (fewer where the map has
    fewer steps available)."""
    step_map.reset()
    available = step_map.steps_available()
    n_ahead = n_times - 1 if available is None else min(int(available), n_times - 1)
    rollout = [step_map.current()[None]]
    if n_ahead > 0:
        rollout.append(step_map.predict(np.zeros((n_ahead, step_map.n_inputs))))
    return np.concatenate(rollout).transpose(1, 0, 2)


@dataclass
class Experiment(PlantBatchViews):
    """Everything :func:`run_experiment` computed (arrays over t_0..t_K unless said)."""

    case: PDECase
    setup: SMPCSetup
    weights: np.ndarray
    xi_true: np.ndarray
    controlled: ClosedLoopResult
    uncontrolled_states: np.ndarray
    open_loop_inputs: np.ndarray | None
    closed_loop_cost: float
    open_loop_cost: float
    constrained: dict[str, ClosedLoopResult] = field(default_factory=dict)
    open_loop_states: np.ndarray | None = None
    #: δ of ``smpc.chance.delta_sweep`` -> the tightened closed loop at that δ
    delta_sweep: dict[float, ClosedLoopResult] = field(default_factory=dict)
    space: dict[str, np.ndarray] = field(default_factory=dict)


def run_experiment(
    case: PDECase,
    datasets: Mapping[str, np.ndarray],
    settings: SMPCSettings,
    *,
    seed: int,
    epsilon_p: float | np.ndarray | ConformalMargin | None = None,
    actuators: ActuatorSettings | None = None,
    progress: bool = False,
) -> Experiment:
    """Run the closed loops of one case (see module docstring) with ``settings`` (the
    validated ``smpc`` section, :class:`~pinnpce.smpc.experiments.settings.SMPCSettings`), as
    ``smpc.feedback: none`` whatever ``settings.feedback`` says: this is the paper's loop, node
    states advanced by the surrogate (``map: auto`` is then the surrogate map). ``actuators``:
    how the input enters a field state, in place of ``settings.loop_actuators`` (the paper's
    uniform input unless the config names a set; ``benchmarks/smpc_bench.py --actuators``).

    ``datasets``: the ``pce_fields`` datasets (``nodes (N_s, 1)``, ``weights (N_s,)``,
    ``node_fields (N_s, n_comp, nt, *space)``, ...; :func:`build_setup`); ``epsilon_p``: ε_P,
    one number ``()`` or one per constraint row ``(q,)``, or a
    :class:`~pinnpce.smpc.experiments.conformal_margin.ConformalMargin` (each loop tightened
    at δ: the
    back-off at δ_ξ and ε_P = max over the times of the conformal ε_P(t) of δ_model; this
    loop does not know the times of its horizon,
    :func:`~pinnpce.smpc.experiments.conformal_margin.tightening_at`).
    """
    settings = replace(SMPCSettings.from_section(settings, f"{case.name}.smpc"), feedback="none")
    if actuators is not None:
        settings = replace(settings, loop_actuators=actuators)
    setup = build_setup(case, datasets, settings,
                        epsilon_p=epsilon_at(epsilon_p, settings.chance.delta))
    settings = setup.settings
    xi_true, nu_true = true_parameter_batch(case, int(settings.n_true), seed)
    nu_nodes = case.parameter.from_standard(np.asarray(datasets["nodes"])[:, 0])
    batch = np.concatenate([nu_true, nu_nodes])
    weights = np.asarray(datasets["weights"], dtype=np.float64)

    plant = setup.make_plant(batch)
    uncontrolled = np.concatenate(
        [plant.states()[None], plant.advance(np.zeros((setup.n_steps, plant.n_inputs)))])

    setup.predictor.map.reset()
    logger.info("%s: SMPC closed loop, %d steps, update every %d", case.name, setup.n_steps,
                setup.update_every)
    controlled = run_closed_loop(setup.controller, setup.make_plant(batch), setup.reference,
                                 setup.n_steps, setup.update_every, progress=progress)
    cl_cost = closed_loop_cost(setup.predictor, setup.controller.cost, controlled.inputs,
                               setup.reference)
    open_inputs, ol_cost = None, float("nan")
    if settings.open_loop:
        open_inputs = best_open_loop(setup.controller, setup.reference, setup.n_steps,
                                     warm=controlled.inputs)
        ol_cost = closed_loop_cost(setup.predictor, setup.controller.cost, open_inputs,
                                   setup.reference)
    experiment = Experiment(case, setup, weights, xi_true, controlled, uncontrolled,
                            open_inputs, cl_cost, ol_cost)
    experiment.space = {name: np.asarray(datasets[name], dtype=np.float64)
                        for name in case.space_names if name in datasets}
    if open_inputs is not None:
        plant = setup.make_plant(batch)
        experiment.open_loop_states = np.concatenate([plant.states()[None],
                                                      plant.advance(open_inputs)])
    if setup.constraints is not None:
        experiment.constrained = _run_constrained_loops(case, datasets, settings, setup, batch,
                                                        epsilon_p, progress)
        experiment.delta_sweep = _run_delta_sweep(case, datasets, settings, batch,
                                                  epsilon_p, experiment.constrained["tightened"],
                                                  progress)
    return experiment


def _run_constrained_loops(case: PDECase, datasets: Mapping[str, np.ndarray],
                           settings: SMPCSettings, setup: SMPCSetup, batch: np.ndarray,
                           epsilon_p: float | np.ndarray | ConformalMargin | None,
                           progress: bool) -> dict[str, ClosedLoopResult]:
    """The closed loops under the chance constraint of ``setup`` (plants at the parameters
    ``batch (B + N_s,)``): ``tightened`` (at ``smpc.chance.delta``), ``untightened`` and,
    where some ε_{P,j} > 0, ``tightened_eps0`` (tightened with ε_P = 0)."""
    constrained: dict[str, ClosedLoopResult] = {}
    for label, tightened in (("tightened", True), ("untightened", False)):
        run_settings, run_eps = tightening_at(settings, settings.chance.delta, epsilon_p)
        constrained_setup = build_setup(case, datasets,
                                        run_settings if tightened else settings,
                                        epsilon_p=run_eps, with_constraints=True,
                                        tightened=tightened)
        logger.info("%s: closed loop with the %s chance constraint", case.name, label)
        constrained[label] = run_closed_loop(
            constrained_setup.controller, constrained_setup.make_plant(batch),
            constrained_setup.reference, constrained_setup.n_steps,
            constrained_setup.update_every, progress=progress)
    if np.any(setup.constraints.epsilon_rows() > 0):
        eps0_setup = build_setup(case, datasets, settings, epsilon_p=0.0, with_constraints=True,
                                 tightened=True)
        logger.info("%s: closed loop with the tightened chance constraint, ε_P = 0",
                    case.name)
        constrained["tightened_eps0"] = run_closed_loop(
            eps0_setup.controller, eps0_setup.make_plant(batch), eps0_setup.reference,
            eps0_setup.n_steps, eps0_setup.update_every, progress=progress)
    return constrained


def _run_delta_sweep(case: PDECase, datasets: Mapping[str, np.ndarray],
                     settings: SMPCSettings, batch: np.ndarray,
                     epsilon_p: float | np.ndarray | ConformalMargin | None,
                     configured: ClosedLoopResult,
                     progress: bool) -> dict[float, ClosedLoopResult]:
    """Tightened closed loops at every δ of the sweep (step 5 of the module docstring)."""
    deltas = sweep_deltas(settings)
    delta0 = float(settings.chance.delta)
    out: dict[float, ClosedLoopResult] = {}
    for delta in deltas:
        if np.isclose(delta, delta0, rtol=1e-12, atol=0.0):
            out[delta] = configured
            continue
        run_settings, run_eps = tightening_at(settings, delta, epsilon_p)
        sweep_setup = build_setup(case, datasets, run_settings, epsilon_p=run_eps,
                                  with_constraints=True, tightened=True)
        logger.info("%s: δ sweep, closed loop tightened at δ = %g", case.name, delta)
        out[delta] = run_closed_loop(sweep_setup.controller, sweep_setup.make_plant(batch),
                                     sweep_setup.reference, sweep_setup.n_steps,
                                     sweep_setup.update_every, progress=progress)
    return out


def closed_loop_metrics(exp: Experiment) -> dict[str, float]:
    """Flat ``<case>.smpc.*`` metrics (definitions in the docstrings of :mod:`metrics`).

    All cases: ``solve_ms_median``/``solve_ms_max`` (wall time of one update,
    measured in this process), ``closed_loop_cost``, ``open_loop_cost`` and
    ``cost_ratio`` (closed/open, both the whole-run cost of
    :func:`~pinnpce.smpc.loops.closed_loop.closed_loop_cost` on the PINN-PCE model),
    ``control_min``/``control_max``, ``n_updates`` (of the controlled loop), ``n_fallback``
    (failed solves replaced by the shifted previous plan, over every closed loop of the
    experiment, δ sweep included) with ``n_fallback_controlled``/``_tightened``/``_untightened``
    (and ``n_fallback_delta_sweep``: the sweep's own loops), ``n_softened`` (updates of those
    loops whose plan is the soft exact-penalty QP's: no input met the chance rows),
    ``n_updates_route_<route>`` (the updates of every closed loop of the experiment that each
    solver route took, :data:`~pinnpce.smpc.control.controller.UPDATE_ROUTES` and ``other``),
    ``closed_loop_seconds`` and ``loop_seconds_median`` (wall time of the controlled loop,
    as the measured loop's one-plant median); with a δ sweep
    ``delta_sweep_max_excess`` = max over the swept δ_i of (violation_rate(δ_i) − δ_i)
    (≤ 0: every swept risk level held on the true draws); with a chance
    constraint ``violation_rate`` (tightened) and ``violation_rate_untightened``
    (max over steps and rows of the violating fraction of the true draws),
    ``violation_rate_pooled``, ``violation_rate_any`` and ``delta``; where ε_P > 0 the
    same with suffix ``_eps0`` for the loop tightened with ε_P = 0 (Φ⁻¹(1 − δ)σ
    alone); ``epsilon_p`` (max over rows of the ε_{P,j} the tightened loop used, state
    units) and ``epsilon_p_row<j>`` per row j (order of ``constraint_labels``).
    NS: ``rmse_uncontrolled``/``rmse_controlled`` (:func:`amplitude_rmse` of the
    quadrature mean of the plant at t_k = 0, Δt_c, …, T), ``tracking_error`` and
    ``tracking_error_uncontrolled`` (:func:`integrated_expected_error`),
    ``tracking_reduction_pct`` = 100 (1 − controlled/uncontrolled).
    Burgers/KdV at each report time τ (``smpc.report_times``; key suffix
    ``t<τ>`` with ``.`` written ``p``): ``tracking_rel_l2_<t>``
    (:func:`relative_l2_at` of the plant quadrature mean), ``tracking_rel_pointwise_<t>``
    (:func:`pointwise_relative_max`), ``tracking_mse_<t>`` (:func:`mean_squared_error_at`),
    and their summaries ``tracking_rel_l2_max``, ``tracking_rel_error_max`` (max of the
    pointwise ones), ``tracking_error`` (mean of the ``tracking_mse`` values: the
    paper's KdV "average tracking error"); with the open-loop optimum,
    ``open_loop_rel_l2_<t>`` (the plant driven by the best open-loop sequence: the best
    this actuator set achieves for this model and cost), ``open_loop_rel_l2_max`` and
    ``tracking_rel_l2_vs_best`` = tracking_rel_l2_max / open_loop_rel_l2_max.
    """
    out = _controlled_loop_metrics(exp)
    if isinstance(exp.case, AmplitudeMode):
        out.update(_amplitude_tracking_metrics(exp))
    else:
        out.update(_field_tracking_metrics(exp))
    out.update(_fallback_and_route_metrics(exp))
    if exp.setup.constraints is not None and exp.constrained:
        out.update(_constrained_loop_metrics(exp))
    return {f"{exp.case.name}.smpc.{key}": float(value) for key, value in out.items()}


def _controlled_loop_metrics(exp: Experiment) -> dict[str, float]:
    """Solve times, costs, input range, update count, fallbacks and wall time of the
    controlled loop (with the open-loop optimum also ``open_loop_cost``, ``cost_ratio``)."""
    cl = exp.controlled
    out: dict[str, float] = {
        "solve_ms_median": 1e3 * float(np.median(cl.solve_seconds)),
        "solve_ms_max": 1e3 * float(np.max(cl.solve_seconds)),
        "closed_loop_cost": exp.closed_loop_cost,
        "control_min": float(cl.inputs.min()),
        "control_max": float(cl.inputs.max()),
        "n_updates": float(len(cl.update_steps)),
        "n_fallback_controlled": float(fallback_count(cl)),
        "closed_loop_seconds": cl.wall_seconds,
        "loop_seconds_median": cl.wall_seconds,
    }
    if np.isfinite(exp.open_loop_cost):
        out["open_loop_cost"] = exp.open_loop_cost
        out["cost_ratio"] = exp.closed_loop_cost / exp.open_loop_cost
    return out


def _amplitude_tracking_metrics(exp: Experiment) -> dict[str, float]:
    """NS: RMSE of the controlled, uncontrolled and predicted quadrature-mean amplitude
    against the reference, the integrated expected tracking errors and their reduction."""
    cl = exp.controlled
    ref = exp.reference_series()
    dt = exp.setup.dt
    mean_c = exp.quadrature_mean(cl.plant_states)[:, 0]
    mean_u = exp.quadrature_mean(exp.uncontrolled_states)[:, 0]
    err_c, _ = integrated_expected_error(exp.node_states(cl.plant_states)[..., 0],
                                         exp.weights, ref[:, 0], dt)
    err_u, _ = integrated_expected_error(exp.node_states(exp.uncontrolled_states)[..., 0],
                                         exp.weights, ref[:, 0], dt)
    return {
        "rmse_uncontrolled": amplitude_rmse(mean_u, ref[:, 0]),
        "rmse_controlled": amplitude_rmse(mean_c, ref[:, 0]),
        "rmse_controlled_predicted": amplitude_rmse(cl.predicted_mean[:, 0], ref[:, 0]),
        "tracking_error": err_c,
        "tracking_error_uncontrolled": err_u,
        "tracking_reduction_pct": 100.0 * (1.0 - err_c / err_u),
    }


def _field_tracking_metrics(exp: Experiment) -> dict[str, float]:
    """Burgers/KdV: the tracking keys at each report time τ (suffix ``t<τ>``), their
    summaries and, with the open-loop optimum, its relative L2 errors and the ratio."""
    out: dict[str, float] = {}
    ref = exp.reference_series()
    mean_c = exp.quadrature_mean(exp.controlled.plant_states)
    rel_l2, rel_pt, mse, best_l2 = [], [], [], []
    for tau in exp.setup.settings.report_times or ():
        k = int(round(float(tau) / exp.setup.dt))
        if k > exp.setup.n_steps:
            continue
        tag = f"t{float(tau):g}".replace(".", "p")
        rel_l2.append(relative_l2_at(mean_c[k], ref[k]))
        rel_pt.append(pointwise_relative_max(mean_c[k], ref[k]))
        mse.append(mean_squared_error_at(mean_c[k], ref[k]))
        out[f"tracking_rel_l2_{tag}"] = rel_l2[-1]
        out[f"tracking_rel_pointwise_{tag}"] = rel_pt[-1]
        out[f"tracking_mse_{tag}"] = mse[-1]
        if exp.open_loop_states is not None:
            best = exp.quadrature_mean(exp.open_loop_states)[k]
            best_l2.append(relative_l2_at(best, ref[k]))
            out[f"open_loop_rel_l2_{tag}"] = best_l2[-1]
    if rel_l2:
        out.update(tracking_rel_l2_max=max(rel_l2), tracking_rel_error_max=max(rel_pt),
                   tracking_error=float(np.mean(mse)))
    if best_l2:
        out["open_loop_rel_l2_max"] = max(best_l2)
        out["tracking_rel_l2_vs_best"] = max(rel_l2) / max(best_l2)
    return out


def _fallback_and_route_metrics(exp: Experiment) -> dict[str, float]:
    """Fallback counts over every closed loop (total, per constrained loop, the δ sweep's
    own loops), ``delta_sweep_max_excess`` and the update count of each solver route."""
    cl = exp.controlled
    out: dict[str, float] = {}
    sweep_runs = [r for d, r in exp.delta_sweep.items()
                  if all(r is not c for c in exp.constrained.values())]
    out["n_fallback"] = float(fallback_count(cl)) + float(sum(
        fallback_count(result) for result in [*exp.constrained.values(), *sweep_runs]))
    if exp.delta_sweep:
        out["n_fallback_delta_sweep"] = float(sum(fallback_count(r) for r in sweep_runs))
        sweep = delta_sweep_arrays(exp)
        out["delta_sweep_max_excess"] = float(np.max(sweep["violation_rate"] - sweep["deltas"]))
    for label, result in exp.constrained.items():
        out[f"n_fallback_{label}"] = float(fallback_count(result))
    every_loop = [cl, *exp.constrained.values(), *sweep_runs]
    out["n_softened"] = float(sum(softened_count(result) for result in every_loop))
    for route, count in route_counts(r for loop in every_loop for r in loop.routes).items():
        out[f"n_updates_route_{route}"] = float(count)
    return out


def _constrained_loop_metrics(exp: Experiment) -> dict[str, float]:
    """The chance setting and, per constrained loop, its violation rates over the true
    draws and its median solve time."""
    constraints = exp.setup.constraints
    out = chance_setting_metrics(constraints)
    for label, result in exp.constrained.items():
        rates = violation_rates(constraints.rows, constraints.bounds,
                                exp.true_states(result.plant_states)[1:])
        suffix = CONSTRAINED_SUFFIX[label]
        out[f"violation_rate{suffix}"] = rates["max_step"]
        out[f"violation_rate_pooled{suffix}"] = rates["pooled"]
        out[f"violation_rate_any{suffix}"] = rates["any"]
        out[f"constrained_solve_ms_median{suffix}"] = 1e3 * float(
            np.median(result.solve_seconds))
    return out


def delta_sweep_arrays(exp: Experiment) -> dict[str, np.ndarray]:
    """``deltas (n_δ,)``, ``violation_rate (n_δ,)``, ``violation_rate_untightened (n_δ,)``,
    ``violation_rate_pooled (n_δ,)``, ``delta_sweep_solve_ms_median (n_δ,)`` and
    ``delta_sweep_n_fallback (n_δ,)`` (failed solves of each δ's closed loop).

    violation_rate[i]: max over steps t_1..t_K and rows j of the fraction of the B true
    draws with C_j z_k > b_j (:func:`~pinnpce.smpc.experiments.metrics.violation_rates`,
    ``max_step``) in the closed loop tightened at δ_i; violation_rate_untightened[i]: the
    same for the nominal constraint C μ ≤ b, which does not depend on δ (one run, repeated).
    """
    constraints = exp.setup.constraints
    deltas = np.array(sorted(exp.delta_sweep), dtype=np.float64)
    nominal = violation_rates(constraints.rows, constraints.bounds,
                              exp.true_states(exp.constrained["untightened"].plant_states)[1:])
    rates = [violation_rates(constraints.rows, constraints.bounds,
                             exp.true_states(exp.delta_sweep[d].plant_states)[1:])
             for d in deltas]
    return {
        "deltas": deltas,
        "violation_rate": np.array([r["max_step"] for r in rates]),
        "violation_rate_pooled": np.array([r["pooled"] for r in rates]),
        "violation_rate_untightened": np.full(deltas.size, nominal["max_step"]),
        "delta_sweep_solve_ms_median": np.array(
            [1e3 * float(np.median(exp.delta_sweep[d].solve_seconds)) for d in deltas]),
        "delta_sweep_n_fallback": np.array(
            [fallback_count(exp.delta_sweep[d]) for d in deltas], dtype=np.int64),
    }
