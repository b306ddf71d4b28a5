"""Stage ``smpc``: the PINN-PCE chance-constrained SMPC in closed loop with the high-fidelity plant.

params: ``{pde, pce, smpc, seed}``; inputs ``fields`` (``results/<case>/pce/fields.h5``,
kind ``pce_fields``) and optionally ``budget`` (``validation.h5``, read for ε_P when
``smpc.chance.epsilon_p: budget``); outputs ``closed_loop``
(``results/<case>/smpc/closed_loop.h5``, kind ``closed_loop``) and ``metrics``
(``<case>.smpc.*``, definitions in :func:`pinnpce.smpc.experiment.closed_loop_metrics`;
with ``smpc.verification`` (default true) also ``<case>.smpc_verification.*``: the same
metrics with the node states replaced by the closed-form solution at the nodes, the
paper's "independent PCE-SMPC verification calculation", NS and Burgers only; with
``smpc.feedback: measured`` also ``<case>.smpc_feedback.*``: one closed loop per true draw
with measured-state offset-free feedback, :func:`pinnpce.smpc.experiment.run_feedback_experiment`).

``closed_loop.h5`` layout (float64; t_k = kΔt, k = 0..K; "E" = Gauss quadrature
over the plant simulated at the N_s PCE nodes):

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
  and for the tightened run and the nominal one (suffix ``_untightened``):
  ``constrained_control (K,)``, ``constrained_rows_true (B, K+1, q)`` C z of every true
  draw, ``constrained_rows_mean (K+1, q)`` E[C z].

* with a chance constraint and a δ sweep (``smpc.chance.delta_sweep``, default
  [0.01, 0.05, 0.1, 0.2]; ``[]`` for none): ``deltas (n_δ,)`` sorted, ``violation_rate
  (n_δ,)`` of the closed loop tightened at each δ (a real closed loop per δ; the one at
  ``smpc.chance.delta`` is reused), ``violation_rate_untightened (n_δ,)`` (the nominal
  constraint C μ ≤ b does not depend on δ: its one run, repeated), ``violation_rate_pooled
  (n_δ,)``, ``delta_sweep_solve_ms_median (n_δ,)``
  (:func:`pinnpce.smpc.experiment.delta_sweep_arrays`).

attrs: ``case, dt, n_steps, update_every, horizon, n_plant_samples, solve_ms_median,
settings`` (the resolved smpc section), and with constraints ``delta``,
``constraint_labels``, ``violation_rate``, ``violation_rate_untightened``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from pinnpce.io import Artifact, read_artifact, write_artifact, write_json
from pinnpce.pdes import PDECase, get_case
from pinnpce.smpc.experiment import (
    closed_loop_datasets,
    closed_loop_metrics,
    run_experiment,
    run_feedback_experiment,
    verification_fields,
)

__all__ = [
    "run",
    "FIELDS_REQUIRED",
    "resolve_epsilon",
    "stage_logging",
    "close_stage_logging",
    "read_case_fields",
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


def resolve_epsilon(smpc: dict[str, Any], inputs: dict[str, Path]) -> float | None:
    """ε_P of eq. smpc_chance_tightened, in state units.

    A number from ``smpc.chance.epsilon_p``, or ``budget``: the validation artifact's
    ``epsilon_P_rms`` (the error-budget bound divided by √|D|, the root-mean-square
    error per grid point; a pointwise row C_j = e_iᵀ has ‖C_j‖ = 1), else ``epsilon_P``.
    """
    value = (smpc.get("chance") or {}).get("epsilon_p")
    if value is None or not isinstance(value, str):
        return None if value is None else float(value)
    if value != "budget":
        raise ValueError(f"smpc.chance.epsilon_p must be a number >= 0 or 'budget', got {value!r}")
    if "budget" not in inputs:
        raise ValueError("smpc.chance.epsilon_p: 'budget' needs the input budget=validation.h5 "
                         "(results/<case>/validation/validation.h5)")
    art = read_artifact(inputs["budget"], "validation")
    for key in ("epsilon_P_rms", "epsilon_P"):
        if key in art.attrs:
            return float(art.attrs[key])
    raise ValueError(f"{inputs['budget']}: validation artifact has no attribute epsilon_P_rms "
                     "or epsilon_P; rerun the validate rule")


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Run the closed loops of ``case``; write ``closed_loop`` and ``metrics``."""
    art, pde_case = read_case_fields("smpc", case, params, inputs, outputs,
                                     ("closed_loop", "metrics"))
    handler = stage_logging(log)
    try:
        smpc = dict(params.get("smpc") or {})
        experiment = run_experiment(pde_case, art.datasets, smpc, seed=int(params.get("seed", 0)),
                                    epsilon_p=resolve_epsilon(smpc, inputs))
        datasets, attrs = closed_loop_datasets(experiment)
        write_artifact(outputs["closed_loop"], "closed_loop", datasets, attrs=attrs,
                       provenance={"config": params, "seed": int(params.get("seed", 0))})
        metrics = closed_loop_metrics(experiment)
        exact = verification_fields(pde_case, art.datasets)
        if smpc.get("verification", True) and exact is not None:
            check = run_experiment(pde_case, exact, {**smpc, "chance": {"enabled": False}},
                                   seed=int(params.get("seed", 0)))
            metrics.update({key.replace(f"{case}.smpc.", f"{case}.smpc_verification.", 1): value
                            for key, value in closed_loop_metrics(check).items()})
        if smpc.get("feedback", "none") == "measured":
            metrics.update(run_feedback_experiment(pde_case, art.datasets, smpc,
                                                   seed=int(params.get("seed", 0)),
                                                   epsilon_p=resolve_epsilon(smpc, inputs)))
        write_json(outputs["metrics"], metrics)
        return metrics
    finally:
        close_stage_logging(handler)
