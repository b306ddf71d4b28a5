"""Stage ``train``: fit the parametric PINN of one case and write the model, its log and metrics.

params: ``{pde, pinn, quadrature, seed, device}``; outputs: ``model``
(``results/<case>/pinn/model.pt``), ``log_h5`` (``train_log.h5``), ``metrics``.
The checkpoint lives beside the model (``checkpoint.pt``, not a Snakemake
output) so a killed job resumes where it stopped; it is removed once the model
is written.

Validation error (``<case>.pinn.train_val_rel_l2``, also logged against wall
time): max over the N_s Gauss nodes of the relative discrete L² error over
D = Ω × [0, T] on a uniform ``val_nx``^d × ``val_nt`` grid, against the closed
form where the case has one (Burgers: Cole–Hopf; Navier–Stokes: Taylor–Green,
velocity only since the pressure is defined up to a constant) and the
spectral solver otherwise (KdV), both through ``pinnpce.solvers.reference_solution``.

Other metrics: ``<case>.pinn.train_seconds``, wall seconds of training
(first-order steps, validations and L-BFGS polish; resumed runs add up; pool
building and the reference solve excluded); ``<case>.pinn.final_loss`` the
weighted total J of eq. loss_terms and ``final_loss_pde``/``_ic``/``_bc`` its
unweighted terms, on the last logged mini-batch (the L-BFGS batch after a polish).
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pinnpce.config import check_stage_paths, fill_section, global_param
from pinnpce.io import remove_stale_temporaries, write_json
from pinnpce.pdes import get_case, output_grid
from pinnpce.pdes.base import PDECase, parameter_values, uncertain_parameters
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.surrogate import save_model
from pinnpce.pinn.training import ValidationSet, checkpoint_path_for, train, write_train_log
from pinnpce.pinn.xi_rules import quadrature_rule
from pinnpce.solvers import reference_solution

__all__ = ["run", "reference_on_grid", "validation_set"]

LOGGER = logging.getLogger("pinnpce.train")


def reference_on_grid(case: PDECase, nu: np.ndarray, grid: Mapping[str, np.ndarray],
                      extra: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """Uncontrolled reference ``(B, n_comp, nt, *space)`` at physical ``nu (B,)`` on ``grid``
    (``extra``: the further uncertain parameters, name -> (B,), for M > 1).

    :func:`pinnpce.solvers.reference_solution` with the ``reference`` schema's defaults
    (the train stage does not read ``<case>.reference``): the closed form where the case
    has one (Burgers: Cole–Hopf; NS: Taylor–Green), the ETDRK4 spectral solver at the
    case's reference resolution otherwise (KdV).
    """
    settings = fill_section("reference", {}, where=f"{case.name}.reference")
    return np.asarray(reference_solution(case, np.asarray(nu, dtype=np.float64), dict(grid),
                                         settings, extra=extra), dtype=np.float64)


def validation_set(case: PDECase, nodes: np.ndarray, nx: int, nt: int) -> ValidationSet:
    """Reference values at the quadrature ``nodes`` ``(N_s,)`` (M = 1) or ``(N_s, M)`` on a
    ``nx``^d × ``nt`` grid (module doc)."""
    grid = output_grid(case, {"nt": nt, **{f"n{s}": nx for s in case.space_names}})
    compared = tuple(i for i, c in enumerate(case.components) if c != "p")
    space = [grid[s] for s in case.space_names]
    if np.ndim(nodes) == 2:  # M > 1: rows ξ = (ξ_1..ξ_M), columns [x, (y), t, ξ_1..ξ_M]
        first, extra = parameter_values(uncertain_parameters(case), nodes)
        ref = reference_on_grid(case, first, grid, extra)
        mesh = np.meshgrid(np.arange(len(nodes)), grid["t"], *space, indexing="ij")
        inputs = np.column_stack([*(m.reshape(-1) for m in mesh[2:]), mesh[1].reshape(-1),
                                  nodes[mesh[0].reshape(-1)]])
    else:
        ref = reference_on_grid(case, case.parameter.from_standard(nodes), grid)
        mesh = np.meshgrid(nodes, grid["t"], *space, indexing="ij")
        inputs = np.stack([m.reshape(-1) for m in (*mesh[2:], mesh[1], mesh[0])], axis=1)
    targets = np.moveaxis(ref[:, list(compared)], 1, -1).reshape(-1, len(compared))
    node_id = np.repeat(np.arange(len(nodes)), inputs.shape[0] // len(nodes))
    return ValidationSet(inputs, targets, compared, node_id)


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Train, write ``outputs["model"]``, ``outputs["log_h5"]`` and ``outputs["metrics"]``."""
    torch.set_num_threads(max(1, int(threads)))
    check_stage_paths("train", inputs, outputs)
    pde = dict(params.get("pde") or {})
    cfg = pinn_config_from_params(params.get("pinn"), where=f"{case}.pinn")
    quadrature = fill_section("quadrature", params.get("quadrature"), where=f"{case}.quadrature")
    seed = int(global_param(params, "seed"))
    device = str(global_param(params, "device"))
    pde_case = get_case(case, **pde)
    family = quadrature["family"]
    if family != pde_case.parameter.family:
        raise ValueError(f"{case}.quadrature.family {family!r} differs from the case's "
                         f"parameter family {pde_case.parameter.family!r}")
    rule = quadrature_rule(pde_case, quadrature, where=f"{case}.quadrature")
    nodes = rule.nodes[:, 0] if rule.dimension == 1 else rule.nodes  # (N_s,) or (N_s, M)
    validation = validation_set(pde_case, nodes, cfg.val_nx, cfg.val_nt)
    checkpoint = checkpoint_path_for(outputs["model"])
    remove_stale_temporaries(checkpoint)  # a half-written checkpoint of a killed run
    LOGGER.info("train %s: %d steps (+%d L-BFGS), %d threads, device %s, checkpoint %s%s",
                case, cfg.steps, cfg.lbfgs_steps, threads, device, checkpoint,
                " (exists: resuming)" if checkpoint.exists() else "")

    def log_progress(step: int, values: dict[str, float]) -> None:
        if step % cfg.val_every == 0 and values:
            LOGGER.info("train %s: step %d/%d %s", case, step, cfg.steps,
                        " ".join(f"{k}={v:.3e}" for k, v in values.items()))

    result = train(pde_case, cfg, nodes, seed=seed, device=device, checkpoint_path=checkpoint,
                   resume=True, validation=validation, callbacks=[log_progress],
                   progress=sys.stderr.isatty())
    LOGGER.info("train %s: done in %.1f s (%s), validation rel. L2 %.3e", case,
                result.train_seconds, result.stop_reason, result.val_rel_l2)
    save_model(outputs["model"], result.model, case, pde, cfg.to_dict(),
               extra={"quadrature": quadrature, "seed": seed,
                      "train_seconds": result.train_seconds})
    write_train_log(outputs["log_h5"], result, provenance={"config": params, "seed": seed})
    checkpoint.unlink(missing_ok=True)
    metrics = {f"{case}.pinn.train_seconds": result.train_seconds,
               f"{case}.pinn.train_val_rel_l2": result.val_rel_l2}
    metrics |= {f"{case}.pinn.final_{k}": v for k, v in result.final_losses.items()}
    write_json(outputs["metrics"], metrics)
    return metrics
