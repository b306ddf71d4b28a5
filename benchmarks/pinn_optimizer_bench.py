"""PINN optimiser comparison (AdamW, L-BFGS, Levenberg-Marquardt): train one case with given
settings and measure the validate stage's error measures and the decay stage's coefficient
norms, no MC.

For one case of a config (default ``config/config.yaml``, plus ``--ablation`` files merged
over it as ``snakemake --configfile`` does, plus ``--pinn '{...}'`` overrides of the ``pinn``
section) this trains the PINN with :func:`pinnpce.pinn.training.train` exactly as the
``train`` stage does (same validation set, no checkpoint), timing it by wall clock and by
process CPU time (``time.process_time``; with one torch thread a loaded machine inflates
it far less than the wall time), then measures against the reference
(:func:`pinnpce.solvers.reference_solution`: Cole–Hopf for Burgers, Taylor–Green closed
form for Navier–Stokes, ETDRK4 for KdV) on the case's output grid (``<case>.grid``), with
the definitions of :mod:`pinnpce.stages.validate` and :mod:`pinnpce.stages.decay`:

* ``val_rel_l2``: max over the 15 fine-rule Gauss nodes of ‖w − w_θ‖_{L²(D)}/‖w‖_{L²(D)}
  (all components, pressure zero-mean) — validate's ``<case>.pinn.val_rel_l2``;
* ``Ep_rel``: the same max over the N_s training nodes (validate's ``pinn.Ep_rel``);
* ``mean_rel_l2_max``: max over output times of ‖m̂(t) − m(t)‖_{L²(Ω)}/‖m(t)‖_{L²(Ω)}, m̂
  the order-P projection from the N_s nodes (the project stage), m the reference mean of
  the degree-10 projection at the 15 fine nodes — validate's ``pce.mean_rel_l2_max``;
* ``std_rel_l2_max``: the same for the std, over times where ‖s(t)‖ > 0.01 max_t ‖s(t)‖;
  ``std_rel_l2_at_t<time>`` / ``mean_...`` at ``validate.times`` (nearest output time);
* ``decay_pinn`` / ``decay_reference``: ‖c_k‖_{L²(D)}, k = 0..10, from the 15-node
  Gauss rule (the decay stage's ``pinn_norms``/``reference_norms``);
* ``log``: the training log's validation error (train stage's grid: the N_s nodes on
  ``val_nx``^d × ``val_nt``) against wall and CPU seconds, and the phase of each entry.

The reference fields at the fine nodes are cached in ``<out>/<case>_reference.npz``.

Usage::

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/pinn_optimizer_bench.py \
        --case burgers --label lm [--ablation config/ablations/adam_lbfgs.yaml] \
        [--pinn '{"second_order_steps": 200}'] [--out benchmarks/results/pinn_optimizers]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pinnpce import pce
from pinnpce.analysis import (
    coefficient_norms_by_degree,
    node_errors,
    project_coefficients,
    spacetime_weights,
)
from pinnpce.config import load_config, stage_params
from pinnpce.io import write_json
from pinnpce.pdes import get_case, output_grid
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.surrogate import ParametricSurrogate
from pinnpce.pinn.training import train
from pinnpce.solvers import reference_solution
from pinnpce.stages.train import validation_set
from pinnpce.stages.validate import per_time_relative_error

FINE_NODES = 15
MAX_DEGREE = 10
STD_FLOOR = 0.01


def _zero_mean_pressure(case: Any, fields: np.ndarray) -> np.ndarray:
    """``fields (n, n_comp, nt, *space)`` with p in the zero-mean gauge (the surrogate's)."""
    if "p" in case.components:
        i = case.components.index("p")
        space = tuple(range(2, fields.ndim - 1))  # axes of fields[:, i] after (n, nt)
        fields[:, i] -= fields[:, i].mean(axis=space, keepdims=True)
    return fields


def _reference(case: Any, grid: dict[str, np.ndarray], settings: dict[str, Any], rule: Any,
               cache: Path) -> np.ndarray:
    """Reference ``(N_f, n_comp, nt, *space)`` at the fine nodes (cached by settings)."""
    key = json.dumps({"case": repr(case), "settings": settings, "nodes": rule.nodes.tolist(),
                      "grid": {k: [float(v[0]), float(v[-1]), len(v)] for k, v in grid.items()}},
                     sort_keys=True)
    if cache.exists():
        data = np.load(cache, allow_pickle=False)
        if str(data["key"]) == key:
            return np.asarray(data["fields"])
    nu = case.parameter.from_standard(rule.nodes[:, 0])
    fields = np.asarray(reference_solution(case, nu, grid, settings), dtype=np.float64)
    fields = _zero_mean_pressure(case, fields)
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez(cache, key=np.asarray(key), fields=fields)
    return fields


def measure(case: Any, model: torch.nn.Module, params: dict[str, Any], config: dict[str, Any],
            case_name: str, out: Path) -> dict[str, Any]:
    """The error measures of the module docstring for a trained ``model``."""
    surrogate = ParametricSurrogate(model, case, params["pde"], params["pinn"])
    grid = output_grid(case, config[case_name].get("grid"))
    family = case.parameter.pce_family
    weights = spacetime_weights(grid)
    space_w = float(np.prod([grid[s][1] - grid[s][0] for s in case.space_names]))
    fine = pce.gauss_rule([family], n=FINE_NODES)
    ref_fine = _reference(case, grid, dict(config[case_name].get("reference") or {}), fine,
                          out / f"{case_name}_reference.npz")
    pinn_fine = surrogate.evaluate(grid, fine.nodes)
    _, val_rel = node_errors(ref_fine, pinn_fine, weights)
    quad = config[case_name]["quadrature"]
    rule = pce.gauss_rule([family], n=int(quad["n_nodes"]))
    order = int(config[case_name]["pce"]["order"])
    pinn_nodes = surrogate.evaluate(grid, rule.nodes)
    ref_nodes = np.asarray(reference_solution(case, case.parameter.from_standard(
        rule.nodes[:, 0]), grid, dict(config[case_name].get("reference") or {})))
    ref_nodes = _zero_mean_pressure(case, ref_nodes)
    _, ep_rel = node_errors(ref_nodes, pinn_nodes, weights)
    pc = pce.project(pinn_nodes, rule, pce.total_degree([family], order=order))
    exact = pce.project(ref_fine, fine, pce.total_degree([family], order=MAX_DEGREE))
    mean_t = per_time_relative_error(pc.mean(), exact.mean(), space_w)
    std_t = per_time_relative_error(pc.std(), exact.std(), space_w, skip=STD_FLOOR)
    report: dict[str, Any] = {
        "val_rel_l2": float(val_rel.max()), "Ep_rel": float(ep_rel.max()),
        "mean_rel_l2_max": float(np.nanmax(mean_t)), "std_rel_l2_max": float(np.nanmax(std_t)),
    }
    for when in (config[case_name].get("validate") or {}).get("times") or []:
        i = int(np.argmin(np.abs(grid["t"] - float(when))))
        label = f"{float(when):g}".replace(".", "p")
        report[f"mean_rel_l2_at_t{label}"] = float(mean_t[i])
        report[f"std_rel_l2_at_t{label}"] = float(std_t[i])
    basis = pce.total_degree([family], order=MAX_DEGREE)
    report["decay_pinn"] = coefficient_norms_by_degree(
        project_coefficients(pinn_fine, fine, basis), basis, weights)[1].tolist()
    report["decay_reference"] = coefficient_norms_by_degree(
        project_coefficients(ref_fine, fine, basis), basis, weights)[1].tolist()
    return report


def _commit() -> str:
    """``git describe --always --dirty`` of the working tree (which code trained the run)."""
    import subprocess

    done = subprocess.run(["git", "describe", "--always", "--dirty"], capture_output=True,
                          text=True, check=False)
    return done.stdout.strip() or "unknown"


def bench(case_name: str, configs: list[Path], overrides: dict[str, Any], label: str,
          out: Path, threads: int) -> dict[str, Any]:
    """Train with the merged settings, measure, write ``<out>/<case>_<label>.json``."""
    config = load_config(configs)
    config[case_name]["pinn"] = {**config[case_name]["pinn"], **overrides}
    params = stage_params(config, case_name, "train")
    cfg = pinn_config_from_params(params["pinn"])
    case = get_case(case_name, **dict(params.get("pde") or {}))
    nodes = pce.gauss_rule([case.parameter.pce_family],
                           n=int(params["quadrature"]["n_nodes"])).nodes[:, 0]
    validation = validation_set(case, nodes, cfg.val_nx, cfg.val_nt)
    torch.set_num_threads(threads)
    load_before = os.getloadavg()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = train(case, cfg, nodes, seed=int(params.get("seed", 0)), device="cpu",
                   validation=validation, progress=False)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    load_after = os.getloadavg()
    report: dict[str, Any] = {
        "case": case_name, "label": label, "commit": _commit(),
        "configs": [str(c) for c in configs],
        "pinn_overrides": overrides, "pinn": cfg.to_dict(), "threads": threads,
        "cpu": platform.processor() or platform.machine(),
        "load_average_before_after": [load_before[0], load_after[0]],
        "train_seconds": result.train_seconds, "train_wall_seconds": wall,
        "train_cpu_seconds": cpu, "stop_reason": result.stop_reason,
        "train_val_rel_l2": result.val_rel_l2,
        "n_parameters": sum(p.numel() for p in result.model.parameters()),
    }
    report["log"] = {k: np.asarray(v).tolist() for k, v in result.log.items()}
    out.mkdir(parents=True, exist_ok=True)
    torch.save(result.model.state_dict(), out / f"{case_name}_{label}.pt")
    write_json(out / f"{case_name}_{label}.json", report)  # training facts, before measuring
    report |= measure(case, result.model, params, config, case_name, out)
    write_json(out / f"{case_name}_{label}.json", report)
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--case", required=True, choices=["burgers", "kdv", "ns"])
    parser.add_argument("--label", required=True)
    parser.add_argument("--config", type=Path, default=Path("config/config.yaml"))
    parser.add_argument("--ablation", type=Path, action="append", default=[])
    parser.add_argument("--pinn", default="{}", help="JSON overrides of the pinn section")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/pinn_optimizers"))
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    r = bench(args.case, [args.config, *args.ablation], json.loads(args.pinn), args.label,
              args.out, args.threads)
    keys = ("train_cpu_seconds", "train_wall_seconds", "val_rel_l2", "Ep_rel",
            "mean_rel_l2_max", "std_rel_l2_max")
    print(f"{args.case} {args.label}: " + " ".join(f"{k}={r[k]:.4g}" for k in keys)
          + f" load={r['load_average_before_after']}")
    print("  " + " ".join(f"{k}={v:.3g}" for k, v in r.items() if k.startswith(("mean_rel_l2_at",
                                                                             "std_rel_l2_at"))))
    print("  decay pinn:", " ".join(f"{v:.2e}" for v in r["decay_pinn"]))
    print("  decay ref: ", " ".join(f"{v:.2e}" for v in r["decay_reference"]))


if __name__ == "__main__":
    main()
