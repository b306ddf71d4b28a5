"""Stage ``baseline``: Monte Carlo SMPC on the same problem, timed against the PINN-PCE SMPC.

params: ``{pde, pce, smpc, baseline, seed}``; input ``fields``
(``results/<case>/pce/fields.h5``); outputs ``baseline``
(``results/<case>/baseline/mc_smpc.h5``, kind ``mc_smpc``) and ``metrics``
(``<case>.mc_smpc.*`` and the speedups ``<case>.smpc.speedup_online`` (against
variant a), ``<case>.smpc.speedup_same_predictor`` (b), ``<case>.smpc.speedup_precomputed``
(c); definitions in :meth:`pinnpce.smpc.experiments.baseline.BaselineResult.metrics`).

``mc_smpc.h5`` layout: ``n_samples (k,)`` the ascending sample counts of the sweep
(``baseline.sample_counts`` ∪ {``mc_samples``}), per variant v ``solve_ms_median_<v> (k,)``
(median per-update ms of v with that many samples, the same timed updates) and
``extrapolated_<v> (k,)`` (1 where extrapolated); ``solve_ms_median (k,)`` and
``extrapolated (k,)`` are those of variant a (attr ``variant``: the first variant run),
``pce_solve_ms (U,)`` the timed PINN-PCE updates, ``pce_nfev (U,)`` their cost
evaluations, and per variant v in a, b, c: ``solve_ms_<v> (U,)``; attrs ``case``,
``n_samples``, ``solve_ms_median`` (variant a), ``how_<v>`` (what was timed and how,
including "extrapolated"), ``speedup_<v>``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.config import fill_section, global_param
from pinnpce.io import write_artifact, write_json
from pinnpce.smpc.experiments.baseline import run_baseline
from pinnpce.smpc.experiments.settings import BaselineSettings
from pinnpce.stages.smpc import close_stage_logging, read_case_fields, smpc_settings, stage_logging

__all__ = ["run"]


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Time the MC SMPC variants for ``case``; write ``baseline`` and ``metrics``."""
    art, pde_case = read_case_fields("baseline", case, params, inputs, outputs,
                                     ("baseline", "metrics"))
    handler = stage_logging(log)
    try:
        baseline = BaselineSettings.from_section(
            fill_section("baseline", params.get("baseline"), where=f"{case}.baseline"),
            f"{case}.baseline")
        result = run_baseline(pde_case, art.datasets, smpc_settings(case, params), baseline,
                              seed=int(global_param(params, "seed")))
        metrics = result.metrics()
        first = "a" if "a" in result.variant_ms else next(iter(result.variant_ms), None)
        datasets: dict[str, np.ndarray] = {
            "pce_solve_ms": result.pce_ms, "pce_nfev": result.pce_nfev,
            **{f"solve_ms_{v}": ms for v, ms in result.variant_ms.items()},
        }
        attrs: dict[str, Any] = {"case": case, "n_samples": result.n_samples,
                                 **{f"how_{v}": how for v, how in result.how.items()}}
        if first is not None:
            sweep = result.sweep_arrays()
            datasets.update(sweep)
            datasets["solve_ms_median"] = sweep[f"solve_ms_median_{first}"]
            datasets["extrapolated"] = sweep[f"extrapolated_{first}"]
            attrs["solve_ms_median"] = float(np.median(result.variant_ms[first]))
            attrs["variant"] = first
        pce_ms = float(np.median(result.pce_ms))
        for v, ms in result.variant_ms.items():
            attrs[f"speedup_{v}"] = float(np.median(ms)) / pce_ms
        write_artifact(outputs["baseline"], "mc_smpc", datasets, attrs=attrs,
                       provenance={"config": params, "seed": int(global_param(params, "seed"))})
        write_json(outputs["metrics"], metrics)
        return metrics
    finally:
        close_stage_logging(handler)
