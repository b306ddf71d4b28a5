"""The ``closed_loop`` artifact (``results/<case>/smpc/closed_loop.h5``): its datasets and attrs.

:func:`closed_loop_datasets` lays an :class:`~pinnpce.smpc.experiments.experiment.Experiment`
out (the layout is documented in :mod:`pinnpce.stages.smpc` and docs/INTERFACES.md). Float64
over t_k = kΔt, k = 0..K unless said; P = B + N_s plants of the main loop (the B true draws,
then the N_s Gauss nodes), U updates per loop; "E" the Gauss quadrature over the node plants:

* ``t (K+1,)``, ``control_t (K,)``, ``update_steps (U,)``, ``solve_seconds``,
  ``update_fallback``/``update_optimal``/``update_slack`` (every update of the main loop,
  loop-major: :func:`update_events`), ``xi_true (B,)``, ``predicted_mean``/``predicted_std
  (K+1, n)``, ``open_loop_control (K[, m])``;
* with feedback (``smpc.feedback: measured``): ``control (K[, m])`` the E-mean input over the
  node plants, ``control_plants (P, K[, m])``, ``solve_seconds_plants``,
  ``update_seconds_plants``, ``bayes_seconds_plants (P, U)``, ``xi_nodes (N_s,)``,
  ``nan_measurement (P, U)`` (1 where the measurement had a non-finite value and the previous
  estimate was kept), ``estimate_error (P, U)`` (‖ẑ − z‖₂/√n of the estimate used),
  ``predicted_mean``/``predicted_std`` the E-mean of the plants' corrected predictions; with
  learning ``posterior_mean``, ``posterior_std``, ``posterior_ess``, ``posterior_event (P, U)``
  (event 0 updated, 1 skipped (non-finite measurement), 2 fallback);
* without feedback: ``control (K[, m])`` the one loop's input, ``update_cost (U,)``, the
  controller's ``predicted_mean``/``predicted_std``;
* Burgers/KdV: ``x``, ``mean`` (= predicted_mean), ``plant_mean``, ``plant_std (K+1, nx)`` (E
  over the node plants), ``plant_sample_mean`` (mean over the true plants), ``reference``,
  ``uncontrolled_mean``; with feedback ``plant_mean_no_learning`` (with learning),
  ``open_loop_mean`` (E of the node plants driven by the open-loop optimum);
* NS: ``x``, ``y``, ``amplitude_reference``, ``amplitude_mean``, ``amplitude_std``,
  ``amplitude_uncontrolled``, ``amplitude_uncontrolled_std``, ``tracking_error``,
  ``tracking_error_uncontrolled`` (E[(A − A_ref)²](t_k)), ``amplitude_true (B, K+1)``; with
  learning ``amplitude_mean_no_learning``, ``tracking_error_no_learning``;
* a chance constraint: ``constraint_rows (q, n)``, ``constraint_bounds``, ``epsilon_p (q,)``,
  per constrained loop (suffix :data:`~pinnpce.smpc.experiments.plant_batch.CONSTRAINED_SUFFIX`)
  ``constrained_control`` (with feedback ``(B, K[, m])``), ``constrained_rows_true (B, K+1, q)``,
  ``constrained_rows_mean (K+1, q)`` (with feedback the mean over the B true plants: the
  constrained loops run no node plants; without, E over the nodes), the update events
  (suffix ``_tightened`` for the tightened loop) and, with feedback, ``backoff_quantile`` /
  ``backoff_quantile_first`` / ``backoff_noise (B, U, q)`` (the tightened loops' back-off
  terms: :class:`~pinnpce.smpc.loops.loop.LoopRun`); the δ sweep
  (:func:`~pinnpce.smpc.experiments.metrics.delta_sweep_table`).

attrs: ``case, dt, n_steps, update_every, horizon, n_plant_samples (B), solve_ms_median,
settings, mean_definition``; with feedback also ``n_plants (P), update_ms_median, feedback =
"measured", learning, sensors, estimate, noise_std, output_noise_std, model_error_std``; with
a constraint ``delta, constraint_labels, violation_rate[_untightened, _eps0], epsilon_p``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pinnpce.pdes.base import AmplitudeMode
from pinnpce.smpc.experiments.experiment import BatchRun, Experiment
from pinnpce.smpc.experiments.metrics import (
    delta_sweep_table,
    integrated_expected_error,
    violation_rates,
)
from pinnpce.smpc.experiments.plant_batch import CONSTRAINED_SUFFIX
from pinnpce.smpc.loops.loop import LoopRun

__all__ = ["closed_loop_datasets", "update_events"]


def _squeeze(inputs: np.ndarray) -> np.ndarray:
    """(..., m) inputs as (...) for one input."""
    return inputs[..., 0] if inputs.shape[-1] == 1 else inputs


def update_events(result: LoopRun) -> dict[str, np.ndarray]:
    """Per-update solver events of one closed loop, each ``(U,)`` (every failed solve is recorded).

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


def _events(run: BatchRun) -> dict[str, np.ndarray]:
    """:func:`update_events` of every loop of ``run``, concatenated (L·U,)."""
    merged: dict[str, list[np.ndarray]] = {}
    for loop in run.loops:
        for key, value in update_events(loop).items():
            merged.setdefault(key, []).append(value)
    return {key: np.concatenate(values) for key, values in merged.items()}


def closed_loop_datasets(exp: Experiment) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(datasets, attrs) of the ``closed_loop`` artifact (module docstring)."""
    setup, main = exp.setup, exp.main
    t = np.arange(setup.n_steps + 1) * setup.dt
    ds: dict[str, np.ndarray] = {
        "t": t, "control_t": t[:-1], "update_steps": main.loops[0].update_steps,
        "solve_seconds": main.stacked("solve_seconds").reshape(-1), **_events(main),
        "xi_true": exp.xi_true,
    }
    ds.update(_verification_datasets(exp) if exp.verification else _feedback_datasets(exp))
    if exp.open_loop_inputs is not None:
        ds["open_loop_control"] = _squeeze(exp.open_loop_inputs)
    ds.update(_state_datasets(exp, ds["predicted_mean"]))
    attrs = _attrs(exp, ds)
    if setup.constraints is not None and exp.constrained:
        _add_constrained(exp, ds, attrs)
    return ds, attrs


def _verification_datasets(exp: Experiment) -> dict[str, np.ndarray]:
    """The datasets of the one loop without feedback: its input, costs and the controller's
    predicted moments."""
    loop = exp.main.loops[0]
    return {"control": _squeeze(loop.inputs), "update_cost": loop.costs,
            "predicted_mean": loop.predicted_mean, "predicted_std": loop.predicted_std}


def _feedback_datasets(exp: Experiment) -> dict[str, np.ndarray]:
    """The per-plant datasets of the measured loops (inputs, times, estimates, posterior)."""
    main = exp.main
    inputs = main.inputs()                                             # (K, P, m)
    predicted = np.stack([loop.predicted_mean for loop in main.loops], axis=1)
    predicted_std = np.stack([loop.predicted_std for loop in main.loops], axis=1)
    ds = {
        "control": _squeeze(np.einsum("kjm,j->km", inputs[:, exp.n_true:], exp.weights)),
        "control_plants": _squeeze(np.moveaxis(inputs, 1, 0)),
        "solve_seconds_plants": main.stacked("solve_seconds"),
        "update_seconds_plants": main.stacked("update_seconds"),
        "bayes_seconds_plants": main.stacked("bayes_seconds"),
        "xi_nodes": exp.xi_nodes,
        "nan_measurement": main.stacked("nan_measurement").astype(np.int64),
        "estimate_error": main.stacked("estimate_error"),
        "predicted_mean": exp.quadrature_mean(predicted),
        "predicted_std": exp.quadrature_mean(predicted_std),
    }
    if exp.learning:
        for name in ("posterior_mean", "posterior_std", "posterior_ess", "posterior_event"):
            ds[name] = main.stacked(name)
    return ds


def _state_datasets(exp: Experiment, predicted_mean: np.ndarray) -> dict[str, np.ndarray]:
    """The plant's quadrature moments against the reference: NS the amplitude series,
    Burgers/KdV the fields (and, with feedback, the no-learning and open-loop means)."""
    states, ref, dt = exp.main.states(), exp.reference_series(), exp.setup.dt
    uncontrolled = exp.uncontrolled_states
    if not isinstance(exp.case, AmplitudeMode):
        ds = {"x": np.asarray(exp.setup.state_grid), "mean": predicted_mean,
              "plant_mean": exp.quadrature_mean(states), "plant_std": exp.quadrature_std(states),
              "plant_sample_mean": exp.true_states(states).mean(axis=1), "reference": ref,
              "uncontrolled_mean": exp.quadrature_mean(uncontrolled)}
        if exp.no_learning is not None:
            ds["plant_mean_no_learning"] = exp.quadrature_mean(exp.no_learning.states())
        if exp.open_loop_states is not None and not exp.verification:
            ds["open_loop_mean"] = exp.quadrature_mean(exp.open_loop_states)
        return ds
    _, err_c = integrated_expected_error(exp.node_states(states)[..., 0], exp.weights,
                                         ref[:, 0], dt)
    _, err_u = integrated_expected_error(exp.node_states(uncontrolled)[..., 0], exp.weights,
                                         ref[:, 0], dt)
    ds = {**exp.space,  # x, y of the fields (the velocity is A × the Taylor–Green mode)
          "amplitude_reference": ref[:, 0],
          "amplitude_mean": exp.quadrature_mean(states)[:, 0],
          "amplitude_std": exp.quadrature_std(states)[:, 0],
          "amplitude_uncontrolled": exp.quadrature_mean(uncontrolled)[:, 0],
          "amplitude_uncontrolled_std": exp.quadrature_std(uncontrolled)[:, 0],
          "amplitude_true": exp.true_states(states)[..., 0].T,
          "tracking_error": err_c, "tracking_error_uncontrolled": err_u}
    if exp.no_learning is not None:
        plain = exp.no_learning.states()
        ds["amplitude_mean_no_learning"] = exp.quadrature_mean(plain)[:, 0]
        ds["tracking_error_no_learning"] = integrated_expected_error(
            exp.node_states(plain)[..., 0], exp.weights, ref[:, 0], dt)[1]
    return ds


def _attrs(exp: Experiment, ds: dict[str, np.ndarray]) -> dict[str, Any]:
    """The artifact's attrs (module docstring) but the constraint's."""
    setup = exp.setup
    attrs: dict[str, Any] = {
        "case": exp.case.name, "dt": setup.dt, "n_steps": setup.n_steps,
        "update_every": setup.update_every, "horizon": int(setup.settings.horizon),
        "n_plant_samples": exp.n_true,
        "solve_ms_median": 1e3 * float(np.median(ds["solve_seconds"])),
        "settings": setup.settings.as_dict(),
        "mean_definition": "Gauss quadrature over the plant simulated at the N_s PCE nodes",
    }
    meas = exp.measurement
    if meas is None:
        return attrs
    attrs.update({
        "n_plants": len(exp.main.loops),
        "update_ms_median": 1e3 * float(np.median(ds["update_seconds_plants"])),
        "feedback": "measured", "learning": bool(exp.learning),
        "sensors": type(meas.sensors).__name__, "estimate": meas.estimate,
        "noise_std": meas.noise_std, "output_noise_std": meas.output_noise_std,
        "model_error_std": meas.model_error_std,
        "mean_definition": "Gauss quadrature over the N_s node plants, each under its own "
                           "measured-state loop",
    })
    return attrs


def _add_constrained(exp: Experiment, ds: dict[str, np.ndarray], attrs: dict[str, Any]) -> None:
    """The chance constraint and, per constrained loop, its datasets and violation rate."""
    constraints = exp.setup.constraints
    rows = np.atleast_2d(constraints.rows)
    ds["constraint_rows"] = rows
    ds["constraint_bounds"] = np.asarray(constraints.bounds)
    ds["epsilon_p"] = constraints.epsilon_rows()
    attrs["delta"] = float(np.max(constraints.delta))
    attrs["constraint_labels"] = list(constraints.labels)
    attrs["epsilon_p"] = [float(v) for v in constraints.epsilon_rows()]
    for label, run in exp.constrained.items():
        suffix = CONSTRAINED_SUFFIX[label]
        states = run.states()                                          # (K+1, B', n)
        true = exp.true_states(states)
        if exp.verification:
            ds[f"constrained_control{suffix}"] = _squeeze(run.loops[0].inputs)
            ds[f"constrained_rows_mean{suffix}"] = exp.quadrature_mean(states) @ rows.T
        else:
            ds[f"constrained_control{suffix}"] = _squeeze(np.moveaxis(run.inputs(), 1, 0))
            ds[f"constrained_rows_mean{suffix}"] = states.mean(axis=1) @ rows.T
        ds[f"constrained_rows_true{suffix}"] = np.einsum("qn,kbn->bkq", rows, true)
        ds.update({f"{key}{suffix or '_tightened'}": value for key, value in _events(run).items()})
        if label != "untightened" and not exp.verification:
            ds[f"backoff_quantile{suffix}"] = run.stacked("backoff_mean")
            ds[f"backoff_quantile_first{suffix}"] = run.stacked("backoff_first")
            ds[f"backoff_noise{suffix}"] = run.stacked("backoff_noise")
        attrs[f"violation_rate{suffix}"] = violation_rates(rows, constraints.bounds,
                                                           true[1:])["max_step"]
    if exp.delta_sweep:
        ds.update(delta_sweep_table(exp))
