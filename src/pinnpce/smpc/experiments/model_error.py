"""The surrogate's error against the reference solver at the quadrature nodes: ε_P and σ_m.

Both bounds compare the surrogate's zero-input node states z_PINN^(i)(t_k) (the model map of
:func:`~pinnpce.smpc.experiments.builders.surrogate_model_map`, rolled out by
:func:`zero_input_rollout`) with the reference solver's z_ref^(i)(t_k) at the same N_s
Gauss nodes and grid times: :func:`measured_epsilon` at the chance constraint's rows (the
margin ε_P of eq. smpc_chance_tightened), :func:`measured_model_error` at the sensors (σ_m of
the likelihood of ξ).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pinnpce.pdes.base import PDECase
from pinnpce.smpc.control.problem import measured_output_error
from pinnpce.smpc.estimation.measurement import PointSensors, Sensors
from pinnpce.smpc.experiments.builders import (
    SMPCSetup,
    build_setup,
    node_states,
    surrogate_model_map,
)
from pinnpce.smpc.experiments.settings import SMPCSettings
from pinnpce.smpc.prediction.predictor import OneStepMap
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap

__all__ = ["measured_epsilon", "measured_model_error", "zero_input_rollout"]


def zero_input_rollout(step_map: OneStepMap, n_times: int) -> np.ndarray:
    """The node states ``(N_s, n_t, n)`` of ``step_map`` with zero input from t = 0 over the
    first ``n_t`` ≤ ``n_times`` grid times (fewer where the map has fewer steps available);
    the map is reset before and after."""
    step_map.reset()
    available = step_map.steps_available()
    n_ahead = n_times - 1 if available is None else min(int(available), n_times - 1)
    rollout = [step_map.current()[None]]
    if n_ahead > 0:
        rollout.append(step_map.predict(np.zeros((n_ahead, step_map.n_inputs))))
    step_map.reset()
    return np.concatenate(rollout).transpose(1, 0, 2)


def measured_epsilon(case: PDECase, datasets: Mapping[str, np.ndarray],
                     reference: Mapping[str, np.ndarray], settings: SMPCSettings
                     ) -> dict[str, np.ndarray]:
    """ε_{P,j} of ``smpc.chance.epsilon_p: measured``: the surrogate's error at each
    constrained output against the reference solver, at the quadrature nodes.

    With the chance constraint rows C_j (q, n) of :func:`build_setup`, the surrogate's node
    states with zero input z_PINN^(i)(t_k) (i = 1..N_s the Gauss nodes, k = 0..nt−1 every
    time of the fields' grid) and the reference node states z_ref^(i)(t_k) (the NS state is
    the Taylor–Green amplitude of both, eq. NS_spatial_amp_equiv):

        ε_{P,j} = max_{i, k} |C_j (z_PINN^(i)(t_k) − z_ref^(i)(t_k))| / ‖C_j‖₂

    For the Galilean shift map (uniform input on Burgers/KdV) the controlled prediction is
    the uncontrolled node field translated by an input-dependent X(t), so the maximum is also
    taken over every circular grid translation of the error field
    (:func:`~pinnpce.smpc.control.problem.measured_output_error`, ``translations=True``).
    For the ``discretized`` map z_PINN is that map's own zero-input rollout; for the
    ``discretized`` amplitude map the PINN-PCE amplitude
    (:func:`~pinnpce.smpc.experiments.builders.surrogate_model_map`).

    ``datasets``: the ``pce_fields`` datasets (``t (nt,)``, ``nodes (N_s, 1)``, ``node_fields
    (N_s, n_comp, nt, *space)``, ...); ``reference``: the ``reference_fields`` datasets,
    ``node_fields`` ``(N_s, n_comp, nt, *space)`` on the same grid.

    Returns ``{"epsilon_p": (q,), "epsilon_p_untranslated": (q,)}`` (the second without the
    translations); empty arrays when no chance constraint is configured.
    """
    setup = build_setup(case, datasets, settings.with_chance(epsilon_p=0.0), epsilon_p=0.0)
    if setup.constraints is None:
        return {"epsilon_p": np.zeros(0), "epsilon_p_untranslated": np.zeros(0)}
    step_map = surrogate_model_map(case, datasets, setup)
    predicted = zero_input_rollout(step_map, np.asarray(datasets["t"]).size)  # (N_s, nt, n)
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


def measured_model_error(case: PDECase, setup: SMPCSetup, sensors: Sensors,
                         reference_states: np.ndarray, datasets: Mapping[str, np.ndarray]
                         ) -> float:
    """σ_m of ``model_error_std: measured``: max over nodes, times and outputs of the error.

    max_{j, k, o} |h(z_PINN^(j)(t_k) − z_ref^(j)(t_k))_o| with z_PINN the surrogate's
    zero-input node states (:func:`~pinnpce.smpc.experiments.builders.surrogate_model_map`,
    every time of the fields' grid), z_ref the reference solver's node states
    ``reference_states (N_s, nt, n)`` and h the sensors (NS: the amplitude). For the
    Galilean shift map with point sensors also over every circular translation of the error
    field (as for ε_P). ``datasets``: the ``pce_fields`` datasets (``nodes (N_s, 1)``,
    ``node_fields (N_s, n_comp, nt, *space)``, ...).
    """
    step_map = surrogate_model_map(case, datasets, setup)
    predicted = zero_input_rollout(step_map, reference_states.shape[1])   # (N_s, nt', n)
    diff = predicted - reference_states[:, : predicted.shape[1]]
    if not np.all(np.isfinite(diff)):
        raise ValueError("model_error_std: measured: the node states hold NaN or inf")
    if isinstance(sensors, PointSensors):
        shifts = range(diff.shape[-1]) if isinstance(step_map, GalileanShiftMap) else range(1)
        return float(max(np.max(np.abs(sensors.observe(np.roll(diff, r, axis=-1))))
                         for r in shifts))
    return float(np.max(np.abs(diff)))
