"""Stage ``actuator_sweep``: the measured-state SMPC with each actuator set of ``smpc.actuators``.

params: ``{pde, pce, smpc, seed}`` with ``smpc`` lacking ``chance`` and ``verification``
(the sweep runs neither), so an edit of ``smpc.actuators`` reruns this stage and what draws
it, not the ``smpc`` rule; inputs ``fields`` (``results/<case>/pce/fields.h5``) and
``reference`` (``results/<case>/reference/reference.h5``, read for σ_m when
``smpc.measurement.model_error_std: measured``); outputs ``sweep``
(``results/<case>/actuators/actuator_sweep.h5``, kind ``actuator_sweep``, layout
:func:`pinnpce.smpc.experiments.actuator_sweep.sweep_datasets`) and ``metrics``
(``<case>.actuators.m<count>.*``, :func:`pinnpce.smpc.experiments.actuator_sweep.sweep_metrics`).

The workflow runs this stage only for a case with actuator shapes and a non-empty
``smpc.actuators.sweep`` (the spec's ``applies_to``, :func:`pinnpce.config.applicable_stages`);
called directly for another case (NS, an empty sweep) it writes an artifact with no actuator
sets (its attr ``note`` says why) and no metrics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pinnpce.config import global_param
from pinnpce.io import write_artifact, write_json
from pinnpce.pdes.base import ActuatorShapes
from pinnpce.smpc.experiments.actuator_sweep import (
    run_actuator_sweep,
    sweep_datasets,
    sweep_metrics,
)
from pinnpce.stages.smpc import (
    close_stage_logging,
    read_case_fields,
    resolve_model_error,
    smpc_settings,
    stage_logging,
)

__all__ = ["run"]


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Sweep the actuator sets of ``case``; write ``sweep`` and ``metrics``; ``threads`` > 1
    splits each set's plants over that many worker processes (the same results bitwise)."""
    art, pde_case = read_case_fields("actuator_sweep", case, params, inputs, outputs,
                                     ("sweep", "metrics"))
    handler = stage_logging(log)
    try:
        smpc = smpc_settings(case, params).with_chance(enabled=False)
        seed = int(global_param(params, "seed"))
        sigma_m = None
        if smpc.actuators.sweep and isinstance(pde_case, ActuatorShapes):
            sigma_m = resolve_model_error(smpc, inputs, pde_case, art)
        sweep = run_actuator_sweep(pde_case, art.datasets, smpc, seed=seed,
                                   model_error_std=sigma_m, processes=max(1, int(threads)))
        datasets, attrs = sweep_datasets(sweep)
        write_artifact(outputs["sweep"], "actuator_sweep", datasets, attrs=attrs,
                       provenance={"config": params, "seed": seed})
        metrics = sweep_metrics(sweep)
        write_json(outputs["metrics"], metrics)
        return metrics
    finally:
        close_stage_logging(handler)
