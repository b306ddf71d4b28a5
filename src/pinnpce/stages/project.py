"""Stage ``project``: PINN at the Gauss nodes on the output grid → PCE fields (eq. projection).

params: ``{pde, pce, grid}`` (``pce`` = ``{order, family, n_nodes}``); input
``model``; outputs ``fields`` (``results/<case>/pce/fields.h5``, kind
``pce_fields``) and ``metrics`` with ``<case>.pce.project_seconds`` (wall time
of evaluation + projection + write).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import torch

from pinnpce.io import write_json
from pinnpce.pdes import output_grid
from pinnpce.pinn.surrogate import load_surrogate, project_to_fields

__all__ = ["run"]


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Project the trained PINN of ``case``; write the ``fields`` and ``metrics`` outputs."""
    torch.set_num_threads(max(1, int(threads)))
    if "model" not in inputs:
        raise ValueError("project stage: inputs lack 'model' (results/<case>/pinn/model.pt)")
    for key in ("fields", "metrics"):
        if key not in outputs:
            raise ValueError(f"project stage: outputs lack {key!r} (need fields, metrics)")
    start = time.perf_counter()
    surrogate = load_surrogate(inputs["model"])
    if surrogate.case.name != case:
        raise ValueError(f"{inputs['model']}: model was trained for case "
                         f"{surrogate.case.name!r}, not {case!r}; retrain it")
    pde = dict(params.get("pde") or {})
    if _normalise(pde) != _normalise(surrogate.pde_overrides):
        raise ValueError(f"{inputs['model']}: trained with pde {surrogate.pde_overrides}, but "
                         f"{case}.pde is {pde}; rerun the train stage")
    grid = output_grid(surrogate.case, params.get("grid"))
    project_to_fields(surrogate, params["pce"], grid, outputs["fields"],
                      provenance={"config": params, "seed": None})
    metrics = {f"{case}.pce.project_seconds": time.perf_counter() - start}
    write_json(outputs["metrics"], metrics)
    return metrics


def _normalise(pde: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, list | tuple) else v for k, v in pde.items()}
