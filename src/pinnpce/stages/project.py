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

from pinnpce.analysis.stage_support import load_checked_surrogate
from pinnpce.config import check_stage_paths
from pinnpce.io import write_json
from pinnpce.pdes import output_grid
from pinnpce.pinn.surrogate import project_to_fields

__all__ = ["run"]


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Project the trained PINN of ``case``; write the ``fields`` and ``metrics`` outputs."""
    torch.set_num_threads(max(1, int(threads)))
    check_stage_paths("project", inputs, outputs)
    start = time.perf_counter()
    surrogate = load_checked_surrogate(inputs["model"], case, params.get("pde"), "project")
    grid = output_grid(surrogate.case, params.get("grid"))
    project_to_fields(surrogate, params["pce"], grid, outputs["fields"],
                      provenance={"config": params, "seed": None})
    metrics = {f"{case}.pce.project_seconds": time.perf_counter() - start}
    write_json(outputs["metrics"], metrics)
    return metrics
