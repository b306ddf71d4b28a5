"""Paper-configuration PINN training: time to accuracy, and the accuracy reached.

For one case, trains the parametric PINN with the ``train`` stage on the
``<case>`` section of a config (default ``config/config.yaml``, optionally
with ``--pinn '{"steps": 1000}'`` overrides of the ``pinn`` section), projects
it with the ``project`` stage, and measures against the reference
(:func:`pinnpce.solvers.reference_solution`: Cole–Hopf for Burgers,
Taylor–Green closed form for Navier–Stokes, the ETDRK4 spectral solver for
KdV), all on the case's output grid (``<case>.grid``: x periodic without
endpoint, t = linspace(0, T, nt)):

* ``mean_rel_l2[c][t]``: ‖E[ŵ_c](·, t) − E[w_c](·, t)‖ / ‖E[w_c](·, t)‖,
  discrete L² over the space grid at each output time, ŵ the PINN-PCE
  (projection of order P from N_s Gauss nodes), E[w] the reference mean from
  an ``--ref-nodes``-point Gauss–Legendre rule (20: exact to round-off for
  these smooth ν-dependences);
* ``std_rel_l2[c][t]``: the same for the standard deviation fields;
* ``Ep_abs[c]``, ``Ep_rel[c]``: E_p of Assumption assume:pinn_accuracy, max
  over the N_s Gauss nodes of the absolute and relative discrete L² error of
  the PINN over D = Ω × [0, T] (the output grid), per component;
* time-to-accuracy: wall seconds at which the training log's validation error
  (max over nodes of the relative space-time L² error, velocity only for NS)
  first fell below 1e-1, 5e-2, 2e-2, 1e-2, 5e-3.

The pressure is compared in the zero-mean gauge of both fields. Training
time is the train stage's wall time, measured on a machine shared with other
jobs unless said otherwise; the load average and the process CPU time (which
a busy machine inflates far less) are recorded beside it.
Re-running with the same settings reuses ``model.pt`` (``--retrain`` to
train again; a killed run resumes from its checkpoint).

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/pinn_bench.py --case burgers \
        [--config config/config.yaml] [--threads 1] [--out results/benchmarks/pinn]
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
from pinnpce.config import load_config, stage_params
from pinnpce.io import read_artifact, write_json
from pinnpce.pdes import get_case, output_grid
from pinnpce.solvers import reference_solution
from pinnpce.stages import project as project_stage
from pinnpce.stages import train as train_stage

#: Per case: report times (None: every output time), rel. L2 targets, training seconds.
TARGETS: dict[str, dict[str, Any]] = {
    "burgers": {"times": None, "mean": {"u": 1e-2}, "std": {"u": 5e-2},
                "train_seconds": 300.0},
    "kdv": {"times": [0.5, 1.0, 1.5], "mean": {"u": 2e-2}, "std": {},
            "train_seconds": 480.0},
    "ns": {"times": [1.0, 3.0, 5.0], "mean": {"u": 5e-3, "v": 5e-3, "p": 2e-2},
           "std": {"u": 5e-2, "v": 5e-2, "p": 5e-2}, "train_seconds": 900.0},
}
VAL_LEVELS = (1e-1, 5e-2, 2e-2, 1e-2, 5e-3)


def relative_l2_per_time(approx: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """approx, ref ``(nt, *space)`` → ``(nt,)`` discrete relative L² over space at each t."""
    axes = tuple(range(1, ref.ndim))
    num = np.sqrt(np.sum((approx - ref) ** 2, axis=axes))
    den = np.sqrt(np.sum(ref**2, axis=axes))
    return num / np.maximum(den, 1e-300)


def zero_mean_pressure(fields: np.ndarray, components: tuple[str, ...]) -> np.ndarray:
    """Subtract the spatial mean of the ``p`` component, fields ``(..., n_comp, nt, *space)``."""
    if "p" not in components:
        return fields
    out = np.array(fields, copy=True)
    i = components.index("p")
    p = out[..., i, :, :, :]  # (..., nt, nx, ny): only the 2D case has a pressure
    out[..., i, :, :, :] = p - p.mean(axis=(-2, -1), keepdims=True)
    return out


def reference_moments(case: Any, grid: dict[str, np.ndarray], n_nodes: int,
                      settings: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Reference mean and std ``(n_comp, nt, *space)`` from an ``n_nodes`` Gauss rule."""
    rule = pce.gauss_rule([case.parameter.family], n=n_nodes)
    nu = case.parameter.from_standard(rule.nodes[:, 0])
    ref = zero_mean_pressure(reference_solution(case, nu, grid, settings), case.components)
    w = rule.weights.reshape(-1, *([1] * (ref.ndim - 1)))
    mean = np.sum(w * ref, axis=0)
    var = np.sum(w * (ref - mean) ** 2, axis=0)
    return mean, np.sqrt(var)


def time_to_accuracy(log: dict[str, np.ndarray]) -> dict[str, float]:
    """First wall time (s) at which the validation error fell below each level (NaN: never)."""
    out = {}
    for level in VAL_LEVELS:
        hit = np.nonzero(log["val_rel_l2"] <= level)[0]
        out[f"{level:g}"] = float(log["val_wall_seconds"][hit[0]]) if len(hit) else float("nan")
    return out


def bench(case_name: str, config_path: Path, pinn_overrides: dict[str, Any], out: Path,
          threads: int, retrain: bool, ref_nodes: int) -> dict[str, Any]:
    """Train (or reuse), project, measure; return the report dict (also written as JSON)."""
    config = load_config(config_path)
    config[case_name]["pinn"] = {**config[case_name]["pinn"], **pinn_overrides}
    train_params = stage_params(config, case_name, "train")
    folder = out / case_name
    folder.mkdir(parents=True, exist_ok=True)
    outputs = {"model": folder / "model.pt", "log_h5": folder / "train_log.h5",
               "metrics": folder / "train_metrics.json"}
    settings_file = folder / "train_params.json"
    same = settings_file.exists() and json.loads(settings_file.read_text()) == train_params
    load_before = os.getloadavg()
    cpu_file = folder / "train_cpu_seconds.json"
    if retrain or not same or not outputs["model"].exists():
        write_json(settings_file, train_params)
        cpu_start = time.process_time()
        train_stage.run(case_name, train_params, {}, outputs, threads=threads)
        write_json(cpu_file, {"train_cpu_seconds": time.process_time() - cpu_start})
    load_after = os.getloadavg()
    cpu_seconds = json.loads(cpu_file.read_text())["train_cpu_seconds"]
    train_metrics = json.loads(outputs["metrics"].read_text())
    log = read_artifact(outputs["log_h5"], "train_log").datasets

    project_params = stage_params(config, case_name, "project")
    fields_path = folder / "fields.h5"
    project_stage.run(case_name, project_params, {"model": outputs["model"]},
                      {"fields": fields_path, "metrics": folder / "project_metrics.json"})
    fields = read_artifact(fields_path, "pce_fields").datasets
    case = get_case(case_name, **project_params["pde"])
    grid = output_grid(case, project_params["grid"])
    ref_settings = dict(config[case_name].get("reference") or {})
    start = time.perf_counter()
    ref_mean, ref_std = reference_moments(case, grid, ref_nodes, ref_settings)
    nodes_nu = case.parameter.from_standard(fields["nodes"][:, 0])
    ref_nodes_fields = zero_mean_pressure(reference_solution(case, nodes_nu, grid, ref_settings),
                                          case.components)
    ref_seconds = time.perf_counter() - start

    t = grid["t"]
    spec = TARGETS[case_name]
    report_idx = (np.arange(len(t)) if spec["times"] is None
                  else np.array([int(np.argmin(np.abs(t - s))) for s in spec["times"]]))
    report: dict[str, Any] = {
        "case": case_name, "config": str(config_path), "pinn_overrides": pinn_overrides,
        "threads": threads, "cpu": platform.processor() or platform.machine(),
        "load_average_before_after": [load_before[0], load_after[0]],
        "train_seconds": train_metrics[f"{case_name}.pinn.train_seconds"],
        "train_cpu_seconds": cpu_seconds,
        "train_val_rel_l2": train_metrics[f"{case_name}.pinn.train_val_rel_l2"],
        "train_steps": int(log["step"][-1]) if len(log["step"]) else 0,
        "time_to_accuracy_seconds": time_to_accuracy(log),
        "reference_seconds": ref_seconds, "times": t[report_idx].tolist(),
        "mean_rel_l2": {}, "std_rel_l2": {}, "Ep_abs": {}, "Ep_rel": {}, "targets": {},
    }
    axes = tuple(range(1, ref_nodes_fields.ndim - 1))
    for c, name in enumerate(case.components):
        mean_err = relative_l2_per_time(fields["mean"][c], ref_mean[c])[report_idx]
        std_err = relative_l2_per_time(fields["std"][c], ref_std[c])[report_idx]
        report["mean_rel_l2"][name] = mean_err.tolist()
        report["std_rel_l2"][name] = std_err.tolist()
        diff = fields["node_fields"][:, c] - ref_nodes_fields[:, c]
        err = np.sqrt(np.mean(diff**2, axis=axes))
        norm = np.sqrt(np.mean(ref_nodes_fields[:, c] ** 2, axis=axes))
        report["Ep_abs"][name] = float(err.max())
        report["Ep_rel"][name] = float((err / norm).max())
        for kind, errs in (("mean", mean_err), ("std", std_err)):
            if name in spec[kind]:
                target = spec[kind][name]
                report["targets"][f"{kind}_{name}"] = {
                    "target": target, "measured_max": float(errs.max()),
                    "met": bool(errs.max() <= target)}
    report["targets"]["train_seconds"] = {
        "target": spec["train_seconds"], "measured_max": report["train_seconds"],
        "met": bool(report["train_seconds"] <= spec["train_seconds"])}
    write_json(folder / "bench.json", report)
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--case", required=True, choices=sorted(TARGETS))
    parser.add_argument("--config", type=Path, default=Path("config/config.yaml"))
    parser.add_argument("--pinn", default="{}", help="JSON overrides of the pinn section")
    parser.add_argument("--out", type=Path, default=Path("results/benchmarks/pinn"))
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--ref-nodes", type=int, default=20)
    parser.add_argument("--retrain", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    report = bench(args.case, args.config, json.loads(args.pinn), args.out, args.threads,
                   args.retrain, args.ref_nodes)
    print(f"{args.case}: trained {report['train_steps']} steps in "
          f"{report['train_seconds']:.0f} s wall ({report['train_cpu_seconds']:.0f} s CPU) on "
          f"{args.threads} thread(s), load average {report['load_average_before_after']}")
    print("time to validation error:", report["time_to_accuracy_seconds"])
    for key, value in report["targets"].items():
        print(f"  {key:16s} measured {value['measured_max']:.3e}  target {value['target']:.3g}"
              f"  {'met' if value['met'] else 'MISSED'}")
    print("E_p abs:", report["Ep_abs"], "rel:", report["Ep_rel"])


if __name__ == "__main__":
    main()
