"""Wall time of the decay and validate stages at the paper's sizes (config/config.yaml).

For each case: a network of the paper's architecture (``<case>.pinn`` of
config/config.yaml) is built by the train stage with ``steps`` overridden (the
cost of evaluating a network does not depend on its weights), then the reference,
project, decay and validate stages run on the paper's output grid with the
paper's ``validate`` settings except ``mc_seeds``/``reference_mc_seeds`` (default
1). Reported: each stage's wall time, the Monte Carlo part of validate
(``validate.mc_seconds``) and the extrapolation to the configured number of
seeds (each comparison's Monte Carlo time is linear in its number of runs), labelled as
extrapolated.

With ``--steps 3000 --report`` the network is trained (the paper's settings with fewer
steps) and the headline metrics and the error-budget table are printed too.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/analysis_bench.py --cases burgers \\
        [--seeds 1] [--steps 1] [--out /tmp/analysis_bench] [--json FILE]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import torch

from pinnpce.config import load_config, stage_params
from pinnpce.io import read_json, write_json
from pinnpce.pdes import CASES
from pinnpce.stages import decay, project, reference, train, validate


def bench_case(config: dict, case: str, out: Path, seeds: int, steps: int,
               report: bool = False) -> dict[str, float]:
    """Stage wall times (seconds) of one case; ``validate`` with ``seeds`` Monte Carlo runs."""
    root = out / case
    files = {k: root / f for k, f in (("model", "model.pt"), ("log", "log.h5"),
                                      ("fields", "fields.h5"), ("reference", "reference.h5"),
                                      ("decay", "decay.h5"), ("validation", "validation.h5"))}
    params = {s: stage_params(config, case, s) for s in ("train", "reference", "project",
                                                        "decay", "validate")}
    params["train"]["pinn"] = {**params["train"]["pinn"], "steps": steps, "val_every": 10**6}
    params["train"]["device"] = "cpu"
    configured = dict(params["validate"]["validate"])
    params["validate"]["validate"] = {**configured, "mc_seeds": seeds,
                                      "reference_mc_seeds": seeds}
    times: dict[str, float] = {}
    start = time.perf_counter()
    train.run(case, params["train"], {}, {"model": files["model"], "log_h5": files["log"],
                                          "metrics": root / "train.json"})
    times["train_stub_seconds"] = time.perf_counter() - start
    print(f"{case} train_stub_seconds = {times['train_stub_seconds']:.1f} s", flush=True)
    start = time.perf_counter()
    reference.run(case, params["reference"], {}, {"fields": files["reference"],
                                                  "metrics": root / "reference.json"})
    times["reference_seconds"] = time.perf_counter() - start
    print(f"{case} reference_seconds = {times['reference_seconds']:.1f} s", flush=True)
    start = time.perf_counter()
    project.run(case, params["project"], {"model": files["model"]},
                {"fields": files["fields"], "metrics": root / "project.json"})
    times["project_seconds"] = time.perf_counter() - start
    print(f"{case} project_seconds = {times['project_seconds']:.1f} s", flush=True)
    start = time.perf_counter()
    decay.run(case, params["decay"], {"model": files["model"]},
              {"decay": files["decay"], "metrics": root / "decay.json"})
    times["decay_seconds"] = time.perf_counter() - start
    print(f"{case} decay_seconds = {times['decay_seconds']:.1f} s", flush=True)
    start = time.perf_counter()
    metrics = validate.run(case, params["validate"],
                           {k: files[k] for k in ("model", "fields", "reference")},
                           {"validation": files["validation"], "metrics": root / "val.json"})
    times["validate_seconds"] = time.perf_counter() - start
    mc = metrics[f"{case}.validate.mc_seconds"]
    pinn_mc = metrics[f"{case}.validate.mc_pinn_seconds"]
    ref_mc = metrics[f"{case}.validate.mc_reference_seconds"]
    n_seeds = int(configured.get("mc_seeds") or 20)
    n_ref_seeds = int(configured.get("reference_mc_seeds") or n_seeds)
    times["validate_mc_seconds"] = mc
    times["validate_mc_pinn_seconds"] = pinn_mc
    times["validate_mc_reference_seconds"] = ref_mc
    times["validate_extrapolated_seconds"] = (times["validate_seconds"] - mc
                                              + (pinn_mc * n_seeds + ref_mc * n_ref_seeds) / seeds)
    if report:
        from pinnpce.io import read_artifact

        headline = ("decay.r_fit", "decay.r_fit_reference", "decay.noise_floor_degree",
                    "pinn.Ep", "pinn.Ep_rel", "pinn.val_rel_l2", "pce.mean_rel_l2_max",
                    "pce.std_rel_l2_max", "mc.mean_rel", "mc.std_rel", "mc.mean_noise",
                    "mc.reference_mean_rel", "mc.reference_std_rel")
        found = metrics | read_json(root / "decay.json")
        for key in headline:
            if f"{case}.{key}" in found:
                print(f"{case}.{key} = {found[f'{case}.{key}']:.4g}", flush=True)
        print(read_artifact(files["validation"], "validation").attrs["budget_table"], flush=True)
    return {f"{case}.bench.{k}": v for k, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["burgers", "kdv", "ns"])
    parser.add_argument("--config", default="config/config.yaml")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--steps", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("/tmp/analysis_bench"))
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--report", action="store_true",
                        help="also print the headline metrics and the error-budget table")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = load_config([args.config], known_cases=list(CASES))
    results: dict[str, object] = {"machine": platform.processor() or platform.machine(),
                                  "cpus": os.cpu_count(), "seeds_run": args.seeds}
    for case in args.cases:
        timing = bench_case(config, case, args.out, args.seeds, args.steps, args.report)
        results.update(timing)
        for key, value in timing.items():
            label = " (extrapolated)" if "extrapolated" in key else ""
            print(f"{key} = {value:.1f} s{label}", flush=True)
    if args.json:
        write_json(args.json, results)


if __name__ == "__main__":
    main()
