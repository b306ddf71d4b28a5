"""Stage ``smpc``: the PINN-PCE chance-constrained SMPC in closed loop with the high-fidelity plant.

params: ``{pde, pce, smpc, seed}`` (``smpc`` without ``smpc.actuators``: the actuator
sweep is the ``actuator_sweep`` stage's; this stage's loops use the paper's uniform input);
inputs ``fields`` (``results/<case>/pce/fields.h5``,
kind ``pce_fields``), ``reference`` (``results/<case>/reference/reference.h5``, kind
``reference_fields``: the solver at the same Gauss nodes, read for ε_P when
``smpc.chance.epsilon_p: measured``, the default, and for σ_m when
``smpc.measurement.model_error_std: measured``) and optionally ``budget``
(``validation.h5``, read for ε_P when ``smpc.chance.epsilon_p: budget``; then a rule
input too, :func:`pinnpce.config.conditional_inputs`); outputs ``closed_loop``
(``results/<case>/smpc/closed_loop.h5``, kind ``closed_loop``) and ``metrics``.

One experiment (:func:`pinnpce.smpc.experiments.experiment.run_experiment`; metrics
:func:`pinnpce.smpc.experiments.metrics.experiment_metrics`, the artifact
:func:`pinnpce.smpc.experiments.closed_loop_artifact.closed_loop_datasets`) with the one closed
loop (:func:`pinnpce.smpc.loops.loop.run_loop`). ``smpc.feedback: measured`` (the default): one
measured-state loop per plant, with online learning of ξ (metrics ``<case>.smpc.*`` and
``<case>.smpc_learning.*``). ``smpc.feedback: none``: the paper-verification loop, the same
loop without feedback (the layout below). Either way, with
``smpc.verification`` (default true) also ``<case>.smpc_verification.*``: the
paper-verification loop with the node states replaced by the closed-form solution at
the nodes, the paper's "independent PCE-SMPC verification calculation" (NS and Burgers).

``closed_loop.h5`` layout of ``feedback: none`` (float64; t_k = kΔt, k = 0..K; "E" = Gauss
quadrature over the plant simulated at the N_s PCE nodes):

* all cases: ``t (K+1,)``, ``control (K,)`` (``(K, m)`` for m actuators) applied input on
  [t_k, t_{k+1}), ``control_t (K,)`` its start times, ``update_steps (U,)`` k of every update,
  ``solve_seconds (U,)``, ``update_cost (U,)``,
  ``update_fallback``/``update_optimal``/``update_slack (U,)`` the solver events of each
  update (suffix ``_tightened``/``_untightened``: the constrained runs),
  ``xi_true (B,)`` the true draws,
  ``predicted_mean``/``predicted_std (K+1, n)`` the controller's PINN-PCE moments,
  ``open_loop_control (K,)`` the best open-loop sequence;
* Burgers/KdV: ``x (nx,)``, ``mean (K+1, nx)`` the closed-loop PINN-PCE mean (what the
  controller predicts, the paper's plotted mean), ``plant_mean (K+1, nx)`` E[u] of the
  controlled plant (what the metrics use), ``plant_std``, ``plant_sample_mean`` (mean over
  the true draws),
  ``reference (K+1, nx)``, ``uncontrolled_mean (K+1, nx)``;
* NS: ``x (nx,)``, ``y (ny,)`` (the fields' grid), ``amplitude_reference``, ``amplitude_mean``,
  ``amplitude_std``,
  ``amplitude_uncontrolled``, ``amplitude_uncontrolled_std``, ``tracking_error``,
  ``tracking_error_uncontrolled`` (each (K+1,); tracking_error = E[(A − A_ref)²](t_k)),
  ``amplitude_true (B, K+1)``;
* with a chance constraint: ``constraint_rows (q, n)``, ``constraint_bounds (q,)``,
  ``epsilon_p (q,)`` the ε_{P,j} of the tightening (:func:`resolve_epsilon`),
  and for the tightened run, the nominal one (suffix ``_untightened``) and, where
  ε_P > 0, the one tightened with ε_P = 0 (suffix ``_eps0``):
  ``constrained_control (K,)``, ``constrained_rows_true (B, K+1, q)`` C z of every true
  draw, ``constrained_rows_mean (K+1, q)`` E[C z].

* with a chance constraint and a δ sweep (``smpc.chance.delta_sweep``, default
  [0.01, 0.05, 0.1, 0.2]; ``[]`` for none): ``deltas (n_δ,)`` sorted, ``violation_rate
  (n_δ,)`` of the closed loop tightened at each δ (a real closed loop per δ; the one at
  ``smpc.chance.delta`` is reused), ``violation_rate_untightened (n_δ,)`` (the nominal
  constraint C μ ≤ b does not depend on δ: its one run, repeated), ``violation_rate_pooled
  (n_δ,)``, ``delta_sweep_solve_ms_median (n_δ,)``
  (:func:`pinnpce.smpc.experiments.metrics.delta_sweep_table`; the whole layout:
  :func:`pinnpce.smpc.experiments.closed_loop_artifact.closed_loop_datasets`).

attrs: ``case, dt, n_steps, update_every, horizon, n_plant_samples, solve_ms_median,
settings`` (the resolved smpc section), and with constraints ``delta``,
``constraint_labels``, ``violation_rate``, ``violation_rate_untightened``
(``violation_rate_eps0`` where ε_P > 0), ``epsilon_p`` (list, per row),
``epsilon_p_source`` (``measured``, ``conformal``, ``budget`` or ``config``); for
``conformal`` ``calibration_draws``, ``model_risk_fraction`` and ``epsilon_p_measured``
(the ``measured`` bound beside it; metrics ``<case>.smpc.epsilon_p_measured``,
``calibration_draws``, ``model_risk_fraction``); for ``measured``,
``epsilon_p_untranslated`` (the bound without the shift map's translations; metrics
``<case>.smpc.epsilon_p_untranslated``).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.config import fill_section, global_param
from pinnpce.io import Artifact, read_artifact, write_artifact, write_json
from pinnpce.pdes import PDECase, get_case
from pinnpce.smpc.experiments.builders import build_setup, node_states
from pinnpce.smpc.experiments.closed_loop_artifact import closed_loop_datasets
from pinnpce.smpc.experiments.conformal_margin import ConformalMargin, calibration_scores
from pinnpce.smpc.experiments.experiment import EpsilonP, run_experiment, verification_fields
from pinnpce.smpc.experiments.feedback import make_sensors
from pinnpce.smpc.experiments.metrics import experiment_metrics
from pinnpce.smpc.experiments.model_error import measured_epsilon, measured_model_error
from pinnpce.smpc.experiments.settings import SMPCSettings

__all__ = [
    "run",
    "smpc_settings",
    "FIELDS_REQUIRED",
    "resolve_epsilon",
    "stage_logging",
    "close_stage_logging",
    "read_case_fields",
    "aligned_reference",
    "resolve_model_error",
]

FIELDS_REQUIRED = ("t", "x", "nodes", "weights", "multi_indices", "node_fields")


def stage_logging(log: Path | None) -> logging.Handler | None:
    """Send pinnpce.smpc log records to ``log`` (None: leave logging alone)."""
    if log is None:
        return None
    root = logging.getLogger("pinnpce")
    target = str(Path(log).resolve())
    if any(getattr(h, "baseFilename", None) == target for h in root.handlers):
        return None  # the CLI already logs there
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(log)
    handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    return handler


def close_stage_logging(handler: logging.Handler | None) -> None:
    """Detach and close a handler returned by :func:`stage_logging` (None: nothing)."""
    if handler is not None:
        logging.getLogger("pinnpce").removeHandler(handler)
        handler.close()


def read_case_fields(stage: str, case: str, params: dict[str, Any], inputs: dict[str, Path],
                     outputs: dict[str, Path], output_keys: tuple[str, ...]
                     ) -> tuple[Artifact, PDECase]:
    """Check that ``outputs`` has ``output_keys`` and ``inputs`` has ``fields``; read the
    ``pce_fields`` artifact (checked to belong to ``case``) and build the PDE case from
    ``params["pde"]``. Raises ValueError naming the missing key or the foreign case."""
    for key in output_keys:
        if key not in outputs:
            raise ValueError(f"{stage} stage: outputs lack {key!r} "
                             f"(need {', '.join(output_keys)})")
    if "fields" not in inputs:
        raise ValueError(f"{stage} stage: inputs lack 'fields' (results/<case>/pce/fields.h5)")
    art = read_artifact(inputs["fields"], "pce_fields", required=FIELDS_REQUIRED)
    if art.attrs.get("case", case) != case:
        raise ValueError(f"{inputs['fields']}: fields of case {art.attrs.get('case')!r}, "
                         f"not {case!r}")
    return art, get_case(case, **dict(params.get("pde") or {}))


def aligned_reference(fields: Artifact, reference: Artifact) -> dict[str, np.ndarray]:
    """The reference datasets on the fields' grid and nodes.

    Every axis of the fields (``t``, ``x``[, ``y``]) must appear in the reference's axis
    of the same name point for point (equal grids, or a reference grid that contains
    the fields' points, e.g. a finer one sharing them; |Δ| ≤ 1e-9 max(1, |axis|));
    the reference's ``node_fields`` are then taken at exactly those points (no
    interpolation). The Gauss nodes must agree. Raises ValueError naming the axis and
    the fix otherwise.

    Returns:
        The reference datasets, ``node_fields`` ``(N_s, n_comp, nt, *space)`` and the axes
        ``t`` ``(nt,)``, ``x`` ``(nx,)``[, ``y`` ``(ny,)``] on the fields' grid.
    """
    ref = {key: np.asarray(value) for key, value in reference.datasets.items()}
    if "node_fields" not in ref or "nodes" not in ref:
        raise ValueError(f"{reference.path}: reference artifact lacks node_fields/nodes; "
                         "rerun the reference rule")
    nodes_f, nodes_r = np.asarray(fields["nodes"]), ref["nodes"]
    if nodes_f.shape != nodes_r.shape or not np.allclose(nodes_f, nodes_r, rtol=0, atol=1e-12):
        raise ValueError(f"smpc.chance.epsilon_p: measured: {reference.path} is at other "
                         f"quadrature nodes ({nodes_r.shape[0]}) than {fields.path} "
                         f"({nodes_f.shape[0]}); give <case>.quadrature and <case>.pce the "
                         "same n_nodes and rerun the reference rule")
    field = ref["node_fields"]
    axes = [name for name in ("t", "x", "y") if name in fields.datasets]
    for axis_pos, name in enumerate(axes, start=2):
        want = np.asarray(fields[name], dtype=np.float64)
        if name not in ref:
            raise ValueError(f"smpc.chance.epsilon_p: measured: {reference.path} has no "
                             f"{name!r} axis; rerun the reference rule")
        have = np.asarray(ref[name], dtype=np.float64)
        tol = 1e-9 * max(1.0, float(np.max(np.abs(have))) if have.size else 1.0)
        idx = np.searchsorted(have, want).clip(0, max(have.size - 1, 0))
        lower = (idx - 1).clip(0)
        idx = np.where(np.abs(have[lower] - want) < np.abs(have[idx] - want), lower, idx)
        if have.size == 0 or np.any(np.abs(have[idx] - want) > tol):
            raise ValueError(
                f"smpc.chance.epsilon_p: measured: the {name!r} grid of {reference.path} "
                f"({have.size} points on [{have.min() if have.size else 'nan'}, "
                f"{have.max() if have.size else 'nan'}]) does not contain every point of "
                f"the fields' grid ({want.size} points on [{want.min()}, {want.max()}]); "
                "both rules read <case>.grid: rerun the reference and project rules with "
                "one grid, or set a number for smpc.chance.epsilon_p")
        field = np.take(field, idx, axis=axis_pos)
        ref[name] = have[idx]
    ref["node_fields"] = field
    return ref


def smpc_settings(case: str, params: dict[str, Any]) -> SMPCSettings:
    """The stage's :class:`~pinnpce.smpc.experiments.settings.SMPCSettings`: ``params["smpc"]``
    validated and filled with the schema's defaults (:func:`pinnpce.config.fill_section`)."""
    return SMPCSettings.from_section(
        fill_section("smpc", params.get("smpc"), where=f"{case}.smpc"), f"{case}.smpc")


def resolve_epsilon(smpc: SMPCSettings, inputs: dict[str, Path], pde_case: PDECase | None = None,
                    fields: Artifact | None = None, *, seed: int | None = None
                    ) -> tuple[float | np.ndarray | ConformalMargin | None, dict[str, Any]]:
    """ε_P of eq. smpc_chance_tightened, in state units, and what it came from.

    ``smpc.chance.epsilon_p``:

    * a number: that bound for every row (source ``config``);
    * ``conformal``: a :class:`~pinnpce.smpc.experiments.conformal_margin.ConformalMargin` (the
      calibration scores of ``smpc.chance.calibration_draws`` plants simulated at prior
      draws of ξ, seeded by ``seed``; ε_j of each δ is their split-conformal
      (1 − model_risk_fraction · δ) quantile,
      :func:`pinnpce.smpc.experiments.conformal_margin.tightening_at`);
      needs ``pde_case``, ``fields`` and ``seed``; info also holds ``epsilon_p_measured``
      (q,), the ``measured`` bound beside it, when the input ``reference`` is given;
    * ``budget``: the validation artifact's ``epsilon_P_rms`` (the error-budget bound
      divided by √|D|, the root-mean-square error per grid point; a pointwise row
      C_j = e_iᵀ has ‖C_j‖ = 1), else ``epsilon_P`` (needs the input ``budget``);
    * ``measured``: one value per constraint row j,
      ε_{P,j} = max over the N_s Gauss nodes and every time t_k of the fields' grid of
      |C_j (z_PINN − z_ref)| / ‖C_j‖₂ (sup norm; the Burgers/KdV shift map also over
      every grid translation, since its prediction is a translate of the uncontrolled
      field), z_PINN the predictor's node states from ``fields`` and z_ref the
      reference solver's node states from the input ``reference``
      (:func:`aligned_reference`, :func:`pinnpce.smpc.experiments.model_error.measured_epsilon`).

    Returns (ε_P: None for unset, a float, (q,), or a ``ConformalMargin``; info:
    ``{"epsilon_p_source": ...}``
    plus, for ``measured``, ``epsilon_p_untranslated`` (q,)).
    """
    value = smpc.chance.epsilon_p
    if value is None or not isinstance(value, str):
        return (None if value is None else float(value)), {"epsilon_p_source": "config"}
    if value == "conformal":
        if pde_case is None or fields is None or seed is None:
            raise ValueError("resolve_epsilon: 'conformal' needs pde_case=, fields= and seed=")
        margin = calibration_scores(pde_case, fields.datasets, smpc, int(seed))
        info: dict[str, Any] = {"epsilon_p_source": "conformal"}
        if "reference" in inputs and margin.scores.shape[1] > 0:
            measured, _ = resolve_epsilon(smpc.with_chance(epsilon_p="measured"), inputs,
                                          pde_case, fields)
            info["epsilon_p_measured"] = np.asarray(measured, dtype=np.float64)
        return margin, info
    if value == "measured":
        return _measured_epsilon(smpc, inputs, pde_case, fields)
    if value != "budget":
        raise ValueError("smpc.chance.epsilon_p must be a number >= 0, 'measured', 'conformal' "
                         f"or 'budget', got {value!r}")
    return _budget_epsilon(inputs), {"epsilon_p_source": "budget"}


def _measured_epsilon(smpc: SMPCSettings, inputs: dict[str, Path], pde_case: PDECase | None,
                      fields: Artifact | None) -> tuple[np.ndarray, dict[str, Any]]:
    """ε_P of ``measured`` ``(q,)`` against the input ``reference`` and its info (the
    untranslated bound ``(q,)`` beside it): :func:`resolve_epsilon`."""
    if "reference" not in inputs:
        raise ValueError("smpc.chance.epsilon_p: 'measured' needs the input "
                         "reference=reference.h5 (results/<case>/reference/reference.h5)")
    if pde_case is None or fields is None:
        raise ValueError("resolve_epsilon: 'measured' needs pde_case= and fields=")
    reference = read_artifact(inputs["reference"], "reference_fields",
                              required=("nodes", "node_fields", "t"))
    if reference.attrs.get("case", pde_case.name) != pde_case.name:
        raise ValueError(f"{inputs['reference']}: reference of case "
                         f"{reference.attrs.get('case')!r}, not {pde_case.name!r}")
    measured = measured_epsilon(pde_case, fields.datasets, aligned_reference(fields, reference),
                                smpc)
    return measured["epsilon_p"], {"epsilon_p_source": "measured",
                                   "epsilon_p_untranslated": measured["epsilon_p_untranslated"]}


def _budget_epsilon(inputs: dict[str, Path]) -> float:
    """ε_P of ``budget``: the validation artifact's ``epsilon_P_rms``, else ``epsilon_P``."""
    if "budget" not in inputs:
        raise ValueError("smpc.chance.epsilon_p: 'budget' needs the input budget=validation.h5 "
                         "(results/<case>/validation/validation.h5)")
    art = read_artifact(inputs["budget"], "validation")
    for key in ("epsilon_P_rms", "epsilon_P"):
        if key in art.attrs:
            return float(art.attrs[key])
    raise ValueError(f"{inputs['budget']}: validation artifact has no attribute epsilon_P_rms "
                     "or epsilon_P; rerun the validate rule")


def resolve_model_error(smpc: SMPCSettings, inputs: dict[str, Path], pde_case: PDECase,
                        fields: Artifact) -> float | None:
    """σ_m of ``smpc.measurement.model_error_std``: the number, or for ``measured`` the max
    over the Gauss nodes, the fields' times and the sensor outputs of |surrogate − reference|
    (:func:`pinnpce.smpc.experiments.model_error.measured_model_error`; needs the input
    ``reference``)."""
    value = smpc.measurement.model_error_std
    if not isinstance(value, str):
        return float(value)
    if "reference" not in inputs:
        raise ValueError("smpc.measurement.model_error_std: 'measured' needs the input "
                         "reference=reference.h5 (results/<case>/reference/reference.h5)")
    reference = read_artifact(inputs["reference"], "reference_fields",
                              required=("nodes", "node_fields", "t"))
    aligned = aligned_reference(fields, reference)
    setup = build_setup(pde_case, fields.datasets, smpc.with_chance(enabled=False))
    ref_states = node_states(pde_case, aligned)
    ref_states = ref_states[..., None] if ref_states.ndim == 2 else ref_states
    sensors = make_sensors(pde_case, fields.datasets, smpc)
    return measured_model_error(pde_case, setup, sensors, ref_states, fields.datasets)


def _add_epsilon_source(case: str, epsilon_p: EpsilonP, eps_info: dict[str, Any],
                        attrs: dict[str, Any], metrics: dict[str, float]) -> None:
    """Where ε_P came from (:func:`resolve_epsilon`), into the artifact's attrs and the
    metrics (``calibration_draws``, ``model_risk_fraction``, ``epsilon_p_measured``,
    ``epsilon_p_untranslated``)."""
    attrs["epsilon_p_source"] = eps_info["epsilon_p_source"]
    if isinstance(epsilon_p, ConformalMargin):
        attrs["calibration_draws"] = epsilon_p.n_draws
        attrs["model_risk_fraction"] = epsilon_p.model_risk_fraction
        metrics[f"{case}.smpc.calibration_draws"] = float(epsilon_p.n_draws)
        metrics[f"{case}.smpc.model_risk_fraction"] = epsilon_p.model_risk_fraction
    for key in ("epsilon_p_measured", "epsilon_p_untranslated"):
        if key in eps_info:
            attrs[key] = [float(v) for v in eps_info[key]]
            metrics[f"{case}.smpc.{key}"] = float(np.max(eps_info[key]))


def _verification_metrics(case: str, pde_case: PDECase, art: Artifact, smpc: SMPCSettings,
                          seed: int) -> dict[str, float]:
    """``<case>.smpc_verification.*`` with ``smpc.verification`` and a closed form: the loop
    without feedback (node states advanced by the surrogate map), exact node fields
    (:func:`~pinnpce.smpc.experiments.experiment.verification_fields`), no chance constraint."""
    exact = verification_fields(pde_case, art.datasets)
    if not smpc.verification or exact is None:
        return {}
    check = run_experiment(pde_case, exact,
                           replace(smpc.with_chance(enabled=False), feedback="none"), seed=seed)
    return {key.replace(f"{case}.smpc.", f"{case}.smpc_verification.", 1): value
            for key, value in experiment_metrics(check).items()}


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Run the closed loops of ``case``; write ``closed_loop`` and ``metrics``.

    ``threads`` > 1: the measured loops' plant batches are split over that many worker
    processes (the same results bitwise, :func:`pinnpce.smpc.experiments.plant_batch.map_plants`).
    """
    art, pde_case = read_case_fields("smpc", case, params, inputs, outputs,
                                     ("closed_loop", "metrics"))
    handler = stage_logging(log)
    try:
        smpc = smpc_settings(case, params)
        seed = int(global_param(params, "seed"))
        epsilon_p, eps_info = resolve_epsilon(smpc, inputs, pde_case, art, seed=seed)
        sigma_m = resolve_model_error(smpc, inputs, pde_case, art) \
            if smpc.feedback == "measured" else None
        experiment = run_experiment(pde_case, art.datasets, smpc, seed=seed,
                                    epsilon_p=epsilon_p, model_error_std=sigma_m, progress=True,
                                    processes=max(1, int(threads)))
        datasets, attrs = closed_loop_datasets(experiment)
        attrs.setdefault("feedback", "none")
        metrics = experiment_metrics(experiment)
        if experiment.constrained:
            _add_epsilon_source(case, epsilon_p, eps_info, attrs, metrics)
        metrics.update(_verification_metrics(case, pde_case, art, smpc, seed))
        write_artifact(outputs["closed_loop"], "closed_loop", datasets, attrs=attrs,
                       provenance={"config": params, "seed": seed})
        write_json(outputs["metrics"], metrics)
        return metrics
    finally:
        close_stage_logging(handler)
