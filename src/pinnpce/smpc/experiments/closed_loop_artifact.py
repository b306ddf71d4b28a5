"""The ``closed_loop`` artifact (``results/<case>/smpc/closed_loop.h5``): its datasets and attrs.

:func:`closed_loop_datasets` lays an :class:`~pinnpce.smpc.experiments.experiment.Experiment` out as
the artifact the ``smpc`` stage writes (the layout is documented in
:mod:`pinnpce.stages.smpc` and docs/INTERFACES.md): grid, applied inputs, per-update
solver events (:func:`update_events`), the controller's moments, the plant's quadrature
moments (a field state: ``mean``, ``plant_mean``, ...; an amplitude state:
``amplitude_*``), the constrained runs (suffix
:data:`~pinnpce.smpc.experiments.plant_batch.CONSTRAINED_SUFFIX`) and the δ sweep
(:func:`~pinnpce.smpc.experiments.experiment.delta_sweep_arrays`). Arrays float64 over
t_k = kΔt, k = 0..K, unless said.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pinnpce.pdes.base import AmplitudeMode
from pinnpce.smpc.experiments.experiment import Experiment, delta_sweep_arrays
from pinnpce.smpc.experiments.metrics import integrated_expected_error, violation_rates
from pinnpce.smpc.experiments.plant_batch import CONSTRAINED_SUFFIX

__all__ = ["closed_loop_datasets", "update_events"]


def _squeeze_inputs(inputs: np.ndarray) -> np.ndarray:
    """(K, m) inputs as (K,) for a single input, else unchanged."""
    return inputs[:, 0] if inputs.shape[1] == 1 else inputs


def closed_loop_datasets(exp: Experiment) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(datasets, attrs) of the ``closed_loop`` artifact of an experiment (module docstring)."""
    cl = exp.controlled
    setup = exp.setup
    k = np.arange(setup.n_steps + 1)
    t = k * setup.dt
    ref = exp.reference_series()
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
    if isinstance(exp.case, AmplitudeMode):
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
        "update_every": setup.update_every, "horizon": int(setup.settings.horizon),
        "n_plant_samples": exp.n_true, "solve_ms_median": 1e3 * float(np.median(cl.solve_seconds)),
        "settings": setup.settings.as_dict(),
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


def update_events(result: Any) -> dict[str, np.ndarray]:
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
