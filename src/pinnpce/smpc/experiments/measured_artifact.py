"""The ``closed_loop`` artifact of the measured-state experiment (``smpc.feedback: measured``).

:func:`measured_datasets` lays a
:class:`~pinnpce.smpc.experiments.measured_experiment.MeasuredExperiment`
out with the names the paper-verification artifact uses where they mean the same
(:mod:`pinnpce.smpc.experiments.closed_loop_artifact`), so the figures read either. Float64 over
t_k = kΔt, k = 0..K unless said; P = B + N_s plants of the main loop (the B true draws,
then the N_s Gauss nodes), U updates per plant; "E" the Gauss quadrature over the node
plants (each under its own measured loop):

* ``t (K+1,)``, ``control (K[, m])`` the E-mean input over the node plants,
  ``control_plants (P, K[, m])`` every plant's input, ``control_t (K,)``, ``update_steps (U,)``,
  ``solve_seconds (P·U,)`` (every update of the main loop, plant-major),
  ``solve_seconds_plants``, ``update_seconds_plants``, ``bayes_seconds_plants (P, U)``,
  ``update_fallback``/``update_optimal``/``update_slack (P·U,)``,
  ``xi_true (B,)``, ``xi_nodes (N_s,)``, ``nan_measurement (P, U)`` (1 where the measurement
  had a non-finite value and the previous estimate was kept), ``estimate_error (P, U)``
  (‖ẑ − z‖₂/√n of the estimate used), ``predicted_mean``/``predicted_std (K+1, n)`` the
  E-mean of the plants' corrected predictions, ``open_loop_control (K[, m])``;
* learning: ``posterior_mean``, ``posterior_std``, ``posterior_ess``, ``posterior_event``
  ``(P, U)`` (after each update; event 0 updated, 1 skipped (non-finite measurement),
  2 fallback);
* Burgers/KdV: ``x``, ``mean`` (= predicted_mean), ``plant_mean``, ``plant_std (K+1, nx)``
  (E over the node plants), ``plant_sample_mean`` (mean over the true plants),
  ``reference``, ``uncontrolled_mean``, ``plant_mean_no_learning`` (with learning),
  ``open_loop_mean`` (E of the node plants driven by the open-loop optimum);
* NS: ``x``, ``y``, ``amplitude_reference``, ``amplitude_mean``, ``amplitude_std``,
  ``amplitude_uncontrolled``, ``amplitude_uncontrolled_std``, ``tracking_error``,
  ``tracking_error_uncontrolled`` (E[(A − A_ref)²](t_k)), ``amplitude_true (B, K+1)``,
  ``amplitude_mean_no_learning``, ``tracking_error_no_learning`` (with learning);
* a chance constraint: ``constraint_rows (q, n)``, ``constraint_bounds``, ``epsilon_p (q,)``,
  per constrained loop (suffix ``""`` tightened at δ, ``_untightened``, ``_eps0``)
  ``constrained_control (B, K[, m])``, ``constrained_rows_true (B, K+1, q)``,
  ``constrained_rows_mean (K+1, q)`` (the mean over the B true plants: the constrained
  loops run no node plants), ``backoff_quantile`` / ``backoff_quantile_first`` /
  ``backoff_noise (B, U, q)`` (the tightened loops' back-off terms:
  :class:`~pinnpce.smpc.loops.measured_loop.PlantLoop`); the δ sweep
  (:func:`~pinnpce.smpc.experiments.measured_metrics.delta_sweep_table`).

attrs: ``case, dt, n_steps, update_every, horizon, n_plant_samples (B), n_plants (P),
solve_ms_median, update_ms_median, settings, feedback = "measured", learning, sensors,
estimate, noise_std, output_noise_std, model_error_std``, with a constraint ``delta,
constraint_labels, violation_rate[_untightened, _eps0], epsilon_p``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pinnpce.pdes.base import AmplitudeMode
from pinnpce.smpc.experiments.closed_loop_artifact import update_events
from pinnpce.smpc.experiments.measured_experiment import BatchRun, MeasuredExperiment
from pinnpce.smpc.experiments.measured_metrics import delta_sweep_table
from pinnpce.smpc.experiments.metrics import integrated_expected_error, violation_rates
from pinnpce.smpc.experiments.plant_batch import CONSTRAINED_SUFFIX

__all__ = ["measured_datasets"]


def _squeeze(inputs: np.ndarray) -> np.ndarray:
    """(..., m) inputs as (...) for one input."""
    return inputs[..., 0] if inputs.shape[-1] == 1 else inputs


def _events(run: BatchRun) -> dict[str, np.ndarray]:
    merged: dict[str, list[np.ndarray]] = {}
    for loop in run.loops:
        for key, value in update_events(loop).items():
            merged.setdefault(key, []).append(value)
    return {key: np.concatenate(values) for key, values in merged.items()}


def measured_datasets(exp: MeasuredExperiment) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(datasets, attrs) of the ``closed_loop`` artifact (module docstring)."""
    setup, main = exp.setup, exp.main
    t = np.arange(setup.n_steps + 1) * setup.dt
    ref = exp.reference_series()
    states = main.states()
    inputs = main.inputs()                                             # (K, P, m)
    node_inputs = np.einsum("kjm,j->km", inputs[:, exp.n_true:], exp.weights)
    predicted = np.stack([loop.predicted_mean for loop in main.loops], axis=1)
    predicted_std = np.stack([loop.predicted_std for loop in main.loops], axis=1)
    ds: dict[str, np.ndarray] = {
        "t": t, "control": _squeeze(node_inputs),
        "control_plants": _squeeze(np.moveaxis(inputs, 1, 0)), "control_t": t[:-1],
        "update_steps": main.loops[0].update_steps,
        "solve_seconds": main.stacked("solve_seconds").reshape(-1),
        "solve_seconds_plants": main.stacked("solve_seconds"),
        "update_seconds_plants": main.stacked("update_seconds"),
        "bayes_seconds_plants": main.stacked("bayes_seconds"),
        **_events(main),
        "xi_true": exp.xi_true, "xi_nodes": exp.xi_nodes,
        "nan_measurement": main.stacked("nan_measurement").astype(np.int64),
        "estimate_error": main.stacked("estimate_error"),
        "predicted_mean": exp.quadrature_mean(predicted),
        "predicted_std": exp.quadrature_mean(predicted_std),
    }
    if exp.open_loop_inputs is not None:
        ds["open_loop_control"] = _squeeze(exp.open_loop_inputs)
    if exp.learning:
        for name in ("posterior_mean", "posterior_std", "posterior_ess", "posterior_event"):
            ds[name] = main.stacked(name)
    if isinstance(exp.case, AmplitudeMode):
        node = exp.node_states(states)[..., 0]
        _, err_c = integrated_expected_error(node, exp.weights, ref[:, 0], setup.dt)
        _, err_u = integrated_expected_error(exp.node_states(exp.uncontrolled_states)[..., 0],
                                             exp.weights, ref[:, 0], setup.dt)
        ds.update(exp.space)
        ds.update(amplitude_reference=ref[:, 0],
                  amplitude_mean=exp.quadrature_mean(states)[:, 0],
                  amplitude_std=exp.quadrature_std(states)[:, 0],
                  amplitude_uncontrolled=exp.quadrature_mean(exp.uncontrolled_states)[:, 0],
                  amplitude_uncontrolled_std=exp.quadrature_std(exp.uncontrolled_states)[:, 0],
                  amplitude_true=exp.true_states(states)[..., 0].T,
                  tracking_error=err_c, tracking_error_uncontrolled=err_u)
        if exp.no_learning is not None:
            plain = exp.no_learning.states()
            ds["amplitude_mean_no_learning"] = exp.quadrature_mean(plain)[:, 0]
            ds["tracking_error_no_learning"] = integrated_expected_error(
                exp.node_states(plain)[..., 0], exp.weights, ref[:, 0], setup.dt)[1]
    else:
        ds.update(x=np.asarray(setup.state_grid), mean=ds["predicted_mean"],
                  plant_mean=exp.quadrature_mean(states), plant_std=exp.quadrature_std(states),
                  plant_sample_mean=exp.true_states(states).mean(axis=1), reference=ref,
                  uncontrolled_mean=exp.quadrature_mean(exp.uncontrolled_states))
        if exp.no_learning is not None:
            ds["plant_mean_no_learning"] = exp.quadrature_mean(exp.no_learning.states())
        if exp.open_loop_states is not None:
            ds["open_loop_mean"] = exp.quadrature_mean(exp.open_loop_states)
    attrs: dict[str, Any] = {
        "case": exp.case.name, "dt": setup.dt, "n_steps": setup.n_steps,
        "update_every": setup.update_every, "horizon": int(setup.settings.horizon),
        "n_plant_samples": exp.n_true, "n_plants": len(main.loops),
        "solve_ms_median": 1e3 * float(np.median(ds["solve_seconds"])),
        "update_ms_median": 1e3 * float(np.median(ds["update_seconds_plants"])),
        "settings": setup.settings.as_dict(), "feedback": "measured",
        "learning": bool(exp.learning), "sensors": type(exp.measurement.sensors).__name__,
        "estimate": exp.measurement.estimate, "noise_std": exp.measurement.noise_std,
        "output_noise_std": exp.measurement.output_noise_std,
        "model_error_std": exp.measurement.model_error_std,
        "mean_definition": "Gauss quadrature over the N_s node plants, each under its own "
                           "measured-state loop",
    }
    constraints = setup.constraints
    if constraints is not None and exp.constrained:
        rows = np.atleast_2d(constraints.rows)
        ds["constraint_rows"] = rows
        ds["constraint_bounds"] = np.asarray(constraints.bounds)
        ds["epsilon_p"] = constraints.epsilon_rows()
        attrs["delta"] = float(np.max(constraints.delta))
        attrs["constraint_labels"] = list(constraints.labels)
        attrs["epsilon_p"] = [float(v) for v in constraints.epsilon_rows()]
        for label, run in exp.constrained.items():
            suffix = CONSTRAINED_SUFFIX[label]
            run_states = run.states()                                   # (K+1, B, n)
            ds[f"constrained_control{suffix}"] = _squeeze(np.moveaxis(run.inputs(), 1, 0))
            ds[f"constrained_rows_true{suffix}"] = np.einsum("qn,kbn->bkq", rows, run_states)
            ds[f"constrained_rows_mean{suffix}"] = run_states.mean(axis=1) @ rows.T
            ds.update({f"{key}{suffix or '_tightened'}": value
                       for key, value in _events(run).items()})
            if label != "untightened":
                ds[f"backoff_quantile{suffix}"] = run.stacked("backoff_mean")
                ds[f"backoff_quantile_first{suffix}"] = run.stacked("backoff_first")
                ds[f"backoff_noise{suffix}"] = run.stacked("backoff_noise")
            attrs[f"violation_rate{suffix}"] = violation_rates(
                rows, constraints.bounds, run_states[1:])["max_step"]
        if exp.delta_sweep:
            ds.update(delta_sweep_table(exp))
    return ds, attrs
