"""The closed-loop experiment of one case: controlled, uncontrolled, open-loop optimum, risk.

:func:`run_experiment` runs, from the PINN-PCE fields,

1. the uncontrolled plant (all inputs 0);
2. the PINN-PCE SMPC closed loop without state constraints (the paper's set-up):
   tracking metrics and update times;
3. the best open-loop input sequence over the whole horizon for the same
   model and cost (:func:`pinnpce.smpc.closed_loop.best_open_loop`), and the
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

:func:`closed_loop_datasets` lays the results out as the ``closed_loop``
artifact (documented in :mod:`pinnpce.stages.smpc`) and
:func:`closed_loop_metrics` as flat metrics.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.pdes.base import PDECase
from pinnpce.smpc.builders import SMPCSetup, build_setup, node_states
from pinnpce.smpc.closed_loop import (
    ClosedLoopResult,
    best_open_loop,
    closed_loop_cost,
    run_closed_loop,
    run_feedback_loop,
)
from pinnpce.smpc.metrics import (
    amplitude_rmse,
    integrated_expected_error,
    mean_squared_error_at,
    pointwise_relative_max,
    relative_l2_at,
    violation_rates,
)
from pinnpce.smpc.problem import measured_output_error
from pinnpce.smpc.shift_map import GalileanShiftMap

__all__ = ["Experiment", "run_experiment", "closed_loop_datasets", "closed_loop_metrics",
           "true_parameter_batch", "verification_fields", "run_feedback_experiment",
           "sweep_deltas", "delta_sweep_arrays", "measured_epsilon", "CONSTRAINED_SUFFIX"]

#: closed-loop label -> suffix of its metrics and closed_loop.h5 datasets
CONSTRAINED_SUFFIX = {"tightened": "", "untightened": "_untightened", "tightened_eps0": "_eps0"}

logger = logging.getLogger(__name__)


def verification_fields(case: PDECase, datasets: Mapping[str, np.ndarray]
                        ) -> dict[str, np.ndarray] | None:
    """The fields with the node states replaced by the closed-form solution at the nodes.

    The paper's "independent PCE-SMPC verification calculation": the same SMPC with
    a surrogate-error-free prediction (Taylor–Green A = e^{−2νt} on the mode, eqs.
    ns_u–ns_v; Burgers Cole–Hopf, eq. burgers_analytical). ``None`` for cases without
    a closed form (KdV).
    """
    nu = case.parameter.from_standard(np.asarray(datasets["nodes"])[:, 0])
    t = np.asarray(datasets["t"], dtype=np.float64)
    out = dict(datasets)
    if case.name == "ns":
        xx, yy = np.meshgrid(datasets["x"], datasets["y"], indexing="ij")
        amp = np.exp(-2.0 * nu[:, None] * t[None])[:, :, None, None]
        u = -amp * np.sin(yy) * np.cos(xx)
        v = amp * np.sin(xx) * np.cos(yy)
        out["node_fields"] = np.stack([u, v, np.zeros_like(u)], axis=1)
        return out
    if case.name == "burgers" and hasattr(case, "exact_solution"):
        x = np.asarray(datasets["x"], dtype=np.float64)
        field = case.exact_solution(x[None, None, :], t[None, :, None], nu[:, None, None])
        out["node_fields"] = field[:, None]
        return out
    return None


def measured_epsilon(case: PDECase, datasets: Mapping[str, np.ndarray],
                     reference: Mapping[str, np.ndarray], smpc: Mapping[str, Any] | None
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
    (:func:`~pinnpce.smpc.problem.measured_output_error`, ``translations=True``):
    for a pointwise row, max over x, nodes and times of |u_PINN − u_ref|. The NS
    amplitude map adds the forced response to the PINN amplitude, so its error does
    not depend on the input. For the ``discretized`` map z_PINN is that map's own
    zero-input rollout from the PINN node states at t = 0.

    Returns ``{"epsilon_p": (q,), "epsilon_p_untranslated": (q,)}`` (the second without
    the translations; equal to the first for maps that do not translate); empty arrays
    when no chance constraint is configured.
    """
    settings_smpc = {**dict(smpc or {}),
                     "chance": {**dict((smpc or {}).get("chance") or {}), "epsilon_p": 0.0}}
    setup = build_setup(case, datasets, settings_smpc, epsilon_p=0.0)
    if setup.constraints is None:
        return {"epsilon_p": np.zeros(0), "epsilon_p_untranslated": np.zeros(0)}
    step_map = setup.predictor.map
    step_map.reset()
    n_times = np.asarray(datasets["t"]).size
    available = step_map.steps_available()
    n_ahead = n_times - 1 if available is None else min(int(available), n_times - 1)
    rollout = [step_map.current()[None]]
    if n_ahead > 0:
        rollout.append(step_map.predict(np.zeros((n_ahead, step_map.n_inputs))))
    predicted = np.concatenate(rollout).transpose(1, 0, 2)  # (N_s, nt, n)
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


def true_parameter_batch(case: PDECase, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(ξ (n,), ν(ξ) (n,)): seeded true draws of the standard variable from its family's
    sampler (U[−1, 1]: ``rng.uniform(-1, 1, n)``; N(0, 1): ``rng.standard_normal(n)``)."""
    rng = np.random.default_rng(seed)
    xi = pce.get_family(case.parameter.pce_family).sampler(rng, (int(n),))
    return xi, case.parameter.from_standard(xi)


@dataclass
class Experiment:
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

    @property
    def n_true(self) -> int:
        return int(self.xi_true.size)

    def node_states(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, N_s, n) plant states at the Gauss nodes (the last N_s of the batch)."""
        return states[:, self.n_true:]

    def true_states(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, B, n) plant states at the true draws."""
        return states[:, : self.n_true]

    def quadrature_mean(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, n) E over the nodes."""
        return np.einsum("kjn,j->kn", self.node_states(states), self.weights)

    def quadrature_std(self, states: np.ndarray) -> np.ndarray:
        mean = self.quadrature_mean(states)
        var = np.einsum("kjn,j->kn", (self.node_states(states) - mean[:, None]) ** 2,
                        self.weights)
        return np.sqrt(np.maximum(var, 0.0))


def run_experiment(
    case: PDECase,
    datasets: Mapping[str, np.ndarray],
    smpc: Mapping[str, Any] | None,
    seed: int = 0,
    epsilon_p: float | np.ndarray | None = None,
    progress: bool = False,
) -> Experiment:
    """Run the closed loops of one case (see module docstring)."""
    setup = build_setup(case, datasets, smpc, epsilon_p=epsilon_p)
    settings = setup.settings
    xi_true, nu_true = true_parameter_batch(case, int(settings["n_true"]), seed)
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
    if settings["open_loop"]:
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
        for label, tightened in (("tightened", True), ("untightened", False)):
            constrained_setup = build_setup(case, datasets, smpc, epsilon_p=epsilon_p,
                                            with_constraints=True, tightened=tightened)
            logger.info("%s: closed loop with the %s chance constraint", case.name, label)
            experiment.constrained[label] = run_closed_loop(
                constrained_setup.controller, constrained_setup.make_plant(batch),
                constrained_setup.reference, constrained_setup.n_steps,
                constrained_setup.update_every, progress=progress)
        if np.any(setup.constraints.epsilon_rows() > 0):
            eps0_setup = build_setup(case, datasets, smpc, epsilon_p=0.0, with_constraints=True,
                                     tightened=True)
            logger.info("%s: closed loop with the tightened chance constraint, ε_P = 0",
                        case.name)
            experiment.constrained["tightened_eps0"] = run_closed_loop(
                eps0_setup.controller, eps0_setup.make_plant(batch), eps0_setup.reference,
                eps0_setup.n_steps, eps0_setup.update_every, progress=progress)
        experiment.delta_sweep = _run_delta_sweep(case, datasets, smpc, settings, batch,
                                                  epsilon_p, experiment.constrained["tightened"],
                                                  progress)
    return experiment


def sweep_deltas(settings: Mapping[str, Any]) -> list[float]:
    """The sorted distinct δ of ``smpc.chance.delta_sweep`` (each in (0, 1)); [] = no sweep."""
    values = settings["chance"].get("delta_sweep") or []
    out = sorted({float(d) for d in values})
    bad = [d for d in out if not 0.0 < d < 1.0]
    if bad:
        raise ValueError(f"smpc.chance.delta_sweep: every δ must lie in (0, 1), got {bad}; "
                         "e.g. delta_sweep: [0.01, 0.05, 0.1, 0.2]")
    return out


def _run_delta_sweep(case: PDECase, datasets: Mapping[str, np.ndarray],
                     smpc: Mapping[str, Any] | None, settings: Mapping[str, Any],
                     batch: np.ndarray, epsilon_p: float | np.ndarray | None,
                     configured: ClosedLoopResult,
                     progress: bool) -> dict[float, ClosedLoopResult]:
    """Tightened closed loops at every δ of the sweep (step 5 of the module docstring)."""
    deltas = sweep_deltas(settings)
    delta0 = float(settings["chance"]["delta"])
    out: dict[float, ClosedLoopResult] = {}
    for delta in deltas:
        if np.isclose(delta, delta0, rtol=1e-12, atol=0.0):
            out[delta] = configured
            continue
        chance = {**dict((smpc or {}).get("chance") or {}), "delta": delta}
        sweep_setup = build_setup(case, datasets, {**dict(smpc or {}), "chance": chance},
                                  epsilon_p=epsilon_p, with_constraints=True, tightened=True)
        logger.info("%s: δ sweep, closed loop tightened at δ = %g", case.name, delta)
        out[delta] = run_closed_loop(sweep_setup.controller, sweep_setup.make_plant(batch),
                                     sweep_setup.reference, sweep_setup.n_steps,
                                     sweep_setup.update_every, progress=progress)
    return out


def _reference_series(exp: Experiment) -> np.ndarray:
    return exp.setup.reference(np.arange(exp.setup.n_steps + 1))


def closed_loop_metrics(exp: Experiment) -> dict[str, float]:
    """Flat ``<case>.smpc.*`` metrics (definitions in the docstrings of :mod:`metrics`).

    All cases: ``solve_ms_median``/``solve_ms_max`` (wall time of one update,
    measured in this process), ``closed_loop_cost``, ``open_loop_cost`` and
    ``cost_ratio`` (closed/open, both the whole-run cost of
    :func:`~pinnpce.smpc.closed_loop.closed_loop_cost` on the PINN-PCE model),
    ``control_min``/``control_max``, ``n_updates`` (of the controlled loop), ``n_fallback``
    (failed solves replaced by the shifted previous plan, over every closed loop of the
    experiment, δ sweep included) with ``n_fallback_controlled``/``_tightened``/``_untightened``
    (and ``n_fallback_delta_sweep``: the sweep's own loops); with a δ sweep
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
    name = exp.case.name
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
    }
    if np.isfinite(exp.open_loop_cost):
        out["open_loop_cost"] = exp.open_loop_cost
        out["cost_ratio"] = exp.closed_loop_cost / exp.open_loop_cost
    ref = _reference_series(exp)
    dt = exp.setup.dt
    if exp.case.control == "taylor_green_amplitude":
        mean_c = exp.quadrature_mean(cl.plant_states)[:, 0]
        mean_u = exp.quadrature_mean(exp.uncontrolled_states)[:, 0]
        err_c, _ = integrated_expected_error(exp.node_states(cl.plant_states)[..., 0],
                                             exp.weights, ref[:, 0], dt)
        err_u, _ = integrated_expected_error(exp.node_states(exp.uncontrolled_states)[..., 0],
                                             exp.weights, ref[:, 0], dt)
        out.update(
            rmse_uncontrolled=amplitude_rmse(mean_u, ref[:, 0]),
            rmse_controlled=amplitude_rmse(mean_c, ref[:, 0]),
            rmse_controlled_predicted=amplitude_rmse(cl.predicted_mean[:, 0], ref[:, 0]),
            tracking_error=err_c,
            tracking_error_uncontrolled=err_u,
            tracking_reduction_pct=100.0 * (1.0 - err_c / err_u),
        )
    else:
        mean_c = exp.quadrature_mean(cl.plant_states)
        rel_l2, rel_pt, mse, best_l2 = [], [], [], []
        for tau in exp.setup.settings["report_times"]:
            k = int(round(float(tau) / dt))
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
    sweep_runs = [r for d, r in exp.delta_sweep.items()
                  if all(r is not c for c in exp.constrained.values())]
    out["n_fallback"] = out["n_fallback_controlled"] + float(sum(
        fallback_count(result) for result in [*exp.constrained.values(), *sweep_runs]))
    if exp.delta_sweep:
        out["n_fallback_delta_sweep"] = float(sum(fallback_count(r) for r in sweep_runs))
        sweep = delta_sweep_arrays(exp)
        out["delta_sweep_max_excess"] = float(np.max(sweep["violation_rate"] - sweep["deltas"]))
    for label, result in exp.constrained.items():
        out[f"n_fallback_{label}"] = float(fallback_count(result))
    constraints = exp.setup.constraints
    if constraints is not None and exp.constrained:
        out["delta"] = float(np.max(constraints.delta))
        eps = constraints.epsilon_rows()
        out["epsilon_p"] = float(eps.max())
        out.update({f"epsilon_p_row{j}": float(value) for j, value in enumerate(eps)})
        for label, result in exp.constrained.items():
            rates = violation_rates(constraints.rows, constraints.bounds,
                                    exp.true_states(result.plant_states)[1:])
            suffix = CONSTRAINED_SUFFIX[label]
            out[f"violation_rate{suffix}"] = rates["max_step"]
            out[f"violation_rate_pooled{suffix}"] = rates["pooled"]
            out[f"violation_rate_any{suffix}"] = rates["any"]
            out[f"constrained_solve_ms_median{suffix}"] = 1e3 * float(
                np.median(result.solve_seconds))
    return {f"{name}.smpc.{key}": float(value) for key, value in out.items()}


def _squeeze_inputs(inputs: np.ndarray) -> np.ndarray:
    """(K, m) inputs as (K,) for a single input, else unchanged."""
    return inputs[:, 0] if inputs.shape[1] == 1 else inputs


def closed_loop_datasets(exp: Experiment) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(datasets, attrs) of the ``closed_loop`` artifact (layout in :mod:`pinnpce.stages.smpc`)."""
    cl = exp.controlled
    setup = exp.setup
    k = np.arange(setup.n_steps + 1)
    t = k * setup.dt
    ref = _reference_series(exp)
    ds: dict[str, np.ndarray] = {
        "t": t,
        "control": _squeeze_inputs(cl.inputs),
        "control_t": t[:-1],
        "update_steps": cl.update_steps,
        "solve_seconds": cl.solve_seconds,
        "update_cost": cl.costs,
        **update_events(cl),
        "xi_true": exp.xi_true,
        "predicted_mean": cl.predicted_mean,
        "predicted_std": cl.predicted_std,
    }
    if exp.open_loop_inputs is not None:
        ds["open_loop_control"] = _squeeze_inputs(exp.open_loop_inputs)
    if exp.case.control == "taylor_green_amplitude":
        _, err_c = integrated_expected_error(exp.node_states(cl.plant_states)[..., 0],
                                             exp.weights, ref[:, 0], setup.dt)
        _, err_u = integrated_expected_error(exp.node_states(exp.uncontrolled_states)[..., 0],
                                             exp.weights, ref[:, 0], setup.dt)
        ds.update(exp.space)  # x, y of the fields (the velocity is A × the Taylor–Green mode)
        ds.update(
            amplitude_reference=ref[:, 0],
            amplitude_mean=exp.quadrature_mean(cl.plant_states)[:, 0],
            amplitude_std=exp.quadrature_std(cl.plant_states)[:, 0],
            amplitude_uncontrolled=exp.quadrature_mean(exp.uncontrolled_states)[:, 0],
            amplitude_uncontrolled_std=exp.quadrature_std(exp.uncontrolled_states)[:, 0],
            amplitude_true=exp.true_states(cl.plant_states)[..., 0].T,
            tracking_error=err_c,
            tracking_error_uncontrolled=err_u,
        )
    else:
        ds.update(
            x=np.asarray(setup.state_grid),
            mean=cl.predicted_mean,
            plant_mean=exp.quadrature_mean(cl.plant_states),
            plant_std=exp.quadrature_std(cl.plant_states),
            plant_sample_mean=exp.true_states(cl.plant_states).mean(axis=1),
            reference=ref,
            uncontrolled_mean=exp.quadrature_mean(exp.uncontrolled_states),
        )
    attrs: dict[str, Any] = {
        "case": exp.case.name, "dt": setup.dt, "n_steps": setup.n_steps,
        "update_every": setup.update_every, "horizon": int(setup.settings["horizon"]),
        "n_plant_samples": exp.n_true, "solve_ms_median": 1e3 * float(np.median(cl.solve_seconds)),
        "settings": setup.settings,
        "mean_definition": "Gauss quadrature over the plant simulated at the N_s PCE nodes",
    }
    constraints = setup.constraints
    if constraints is not None and exp.constrained:
        rows = np.atleast_2d(constraints.rows)
        ds["constraint_rows"] = rows
        ds["constraint_bounds"] = np.asarray(constraints.bounds)
        attrs["delta"] = float(np.max(constraints.delta))
        attrs["constraint_labels"] = list(constraints.labels)
        ds["epsilon_p"] = constraints.epsilon_rows()
        attrs["epsilon_p"] = [float(v) for v in constraints.epsilon_rows()]
        for label, result in exp.constrained.items():
            suffix = CONSTRAINED_SUFFIX[label]
            true = exp.true_states(result.plant_states)
            ds[f"constrained_control{suffix}"] = _squeeze_inputs(result.inputs)
            ds.update({f"{name}{suffix or '_tightened'}": value
                       for name, value in update_events(result).items()})
            ds[f"constrained_rows_true{suffix}"] = np.einsum("qn,kbn->bkq", rows, true)
            ds[f"constrained_rows_mean{suffix}"] = exp.quadrature_mean(result.plant_states) @ rows.T
            rates = violation_rates(rows, constraints.bounds, true[1:])
            attrs[f"violation_rate{suffix}"] = rates["max_step"]
        if exp.delta_sweep:
            ds.update(delta_sweep_arrays(exp))
    return ds, attrs


def fallback_count(result: Any) -> int:
    """Number of updates of one closed loop whose solve failed (status ``"fallback"``)."""
    return sum(status == "fallback" for status in result.statuses)


def update_events(result: Any) -> dict[str, np.ndarray]:
    """Per-update solver events of one closed loop (every failed solve is recorded).

    ``update_fallback (U,)``: 1 where the update's solve failed or was infeasible and the
    previous plan, shifted, was applied (status ``"fallback"``), else 0;
    ``update_optimal (U,)``: 1 where the solver reported ``"optimal"``;
    ``update_slack (U,)``: the largest chance-constraint excess g_ij > 0 of the applied
    plan (0 where the constraints hold or there are none).
    """
    statuses = list(result.statuses)
    return {
        "update_fallback": np.array([s == "fallback" for s in statuses], dtype=np.int64),
        "update_optimal": np.array([s == "optimal" for s in statuses], dtype=np.int64),
        "update_slack": np.asarray(result.slack, dtype=np.float64).reshape(-1),
    }


def delta_sweep_arrays(exp: Experiment) -> dict[str, np.ndarray]:
    """``deltas (n_δ,)``, ``violation_rate (n_δ,)``, ``violation_rate_untightened (n_δ,)``,
    ``violation_rate_pooled (n_δ,)``, ``delta_sweep_solve_ms_median (n_δ,)`` and
    ``delta_sweep_n_fallback (n_δ,)`` (failed solves of each δ's closed loop).

    violation_rate[i]: max over steps t_1..t_K and rows j of the fraction of the B true
    draws with C_j z_k > b_j (:func:`~pinnpce.smpc.metrics.violation_rates`, ``max_step``)
    in the closed loop tightened at δ_i; violation_rate_untightened[i]: the same for the
    nominal constraint C μ ≤ b, which does not depend on δ (one run, repeated).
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


def run_feedback_experiment(
    case: PDECase,
    datasets: Mapping[str, np.ndarray],
    smpc: Mapping[str, Any] | None,
    seed: int = 0,
    epsilon_p: float | np.ndarray | None = None,
) -> dict[str, float]:
    """Per-realisation closed loops with measured-state feedback; ``<case>.smpc_feedback.*``.

    For each of the ``n_true`` seeded draws ξ_b (the same draws as
    :func:`run_experiment`) the plant at ξ_b is controlled by
    :func:`~pinnpce.smpc.closed_loop.run_feedback_loop` (offset-free estimate
    d = z_meas − μ), once without state constraints and, with a chance constraint,
    once tightened and once nominal. Metrics:

    * ``tracking_rms``: √(mean over draws b and t_k, k = 0..K, of ‖z_b(t_k) − r(t_k)‖²/n)
      (NS: of (A_b − A_ref)²), the root of the sample expected squared tracking error;
    * Burgers/KdV ``tracking_rel_l2_<t>``: mean over draws of ‖z_b − r‖₂/‖r‖₂ at each
      report time, and ``tracking_rel_l2_max`` over the times;
    * ``violation_rate`` (tightened), ``violation_rate_untightened``: as in
      :func:`closed_loop_metrics` (max over steps and rows of the violating fraction
      of draws); ``solve_ms_median`` over all updates of the unconstrained loops.
    """
    settings_setup = build_setup(case, datasets, smpc, epsilon_p=epsilon_p)
    _, nu_true = true_parameter_batch(case, int(settings_setup.settings["n_true"]), seed)
    runs: dict[str, list[ClosedLoopResult]] = {"free": []}
    variants = [("free", False, True)]
    if settings_setup.constraints is not None:
        variants += [("tightened", True, True), ("untightened", True, False)]
        runs.update(tightened=[], untightened=[])
    for label, with_constraints, tightened in variants:
        setup = build_setup(case, datasets, smpc, epsilon_p=epsilon_p,
                            with_constraints=with_constraints, tightened=tightened)
        for nu in nu_true:
            runs[label].append(run_feedback_loop(setup.controller, setup.make_plant(np.array([nu])),
                                                 setup.reference, setup.n_steps,
                                                 setup.update_every))
    name = case.name
    ref = settings_setup.reference(np.arange(settings_setup.n_steps + 1))  # (K+1, n)
    free = np.stack([r.plant_states[:, 0] for r in runs["free"]])  # (B, K+1, n)
    out: dict[str, float] = {
        "tracking_rms": float(np.sqrt(np.mean((free - ref[None]) ** 2))),
        "solve_ms_median": 1e3 * float(np.median(np.concatenate(
            [r.solve_seconds for r in runs["free"]]))),
        "n_draws": float(len(nu_true)),
    }
    if case.control != "taylor_green_amplitude":
        rel = []
        for tau in settings_setup.settings["report_times"]:
            k = int(round(float(tau) / settings_setup.dt))
            if k > settings_setup.n_steps:
                continue
            tag = f"t{float(tau):g}".replace(".", "p")
            value = float(np.mean(np.linalg.norm(free[:, k] - ref[k], axis=-1)
                                  / np.linalg.norm(ref[k])))
            out[f"tracking_rel_l2_{tag}"] = value
            rel.append(value)
        if rel:
            out["tracking_rel_l2_max"] = max(rel)
    constraints = settings_setup.constraints
    if constraints is not None:
        for label in ("tightened", "untightened"):
            samples = np.stack([r.plant_states[1:, 0] for r in runs[label]], axis=1)  # (K, B, n)
            rates = violation_rates(constraints.rows, constraints.bounds, samples)
            suffix = "" if label == "tightened" else "_untightened"
            out[f"violation_rate{suffix}"] = rates["max_step"]
            out[f"violation_rate_pooled{suffix}"] = rates["pooled"]
    return {f"{name}.smpc_feedback.{key}": value for key, value in out.items()}
