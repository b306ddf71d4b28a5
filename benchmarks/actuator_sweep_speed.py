"""The ``actuator_sweep`` stage of one case on chosen actuator sets, for its update timings.

Runs :func:`pinnpce.stages.actuator_sweep.run` (what the Snakemake rule runs: the
measured-state loop with online learning of ξ over the N_s Gauss-node plants and
``smpc.actuators.n_true`` true-ξ plants, beside the best open-loop bound) with
``smpc.actuators.sweep`` replaced by ``--sets`` (default: 16 Fourier actuators only), from
``<results>/<case>/pce/fields.h5`` and ``reference.h5`` of a finished paper-config run, and
prints the sweep's metrics: ``<case>.actuators.m<count>.update_ms_median`` is the median over
every update of every plant of the whole update (measurement, Bayesian update,
re-projection, state estimate, controller solve); ``solve_ms_median`` the solve alone.

Timings on a 2-core machine drift by up to 2x within an hour; pin the process to one core
and compare versions side by side::

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/actuator_sweep_speed.py --case burgers \\
        --results results --out /tmp/sweep_burgers

Without a finished paper run, ``--exact-fields`` runs the same measured loops on the
PINN-PCE-shaped exact node solutions of the config's grid (``smpc_bench.exact_fields``,
σ_m = 0: the surrogate is the node solution), the loads of the update unchanged.
"""

from __future__ import annotations

import json
from pathlib import Path

from paper_run_args import stage_rerun_parser
from smpc_bench import exact_fields

from pinnpce.config import (
    artifact_paths,
    global_param,
    load_config,
    merge_configs,
    stage_params,
)
from pinnpce.io import write_json
from pinnpce.pdes import CASES, get_case
from pinnpce.smpc.experiments.actuator_sweep import run_actuator_sweep, sweep_metrics
from pinnpce.stages import actuator_sweep
from pinnpce.stages.smpc import smpc_settings


def parse_sets(text: str) -> list[dict[str, object]]:
    """``"uniform,fourier:4,fourier:16"`` -> ``[{kind: uniform}, {kind: fourier, count: 4},
    ...]`` (the entries of ``smpc.actuators.sweep``)."""
    sets: list[dict[str, object]] = []
    for item in text.split(","):
        kind, _, count = item.strip().partition(":")
        sets.append({"kind": kind} if not count else {"kind": kind, "count": int(count)})
    return sets


def exact_sweep(case: str, params: dict, config: dict, out: Path) -> dict[str, float]:
    """The sweep on the exact node fields of the config's grid (σ_m = 0); writes and returns
    its metrics."""
    pde_case = get_case(case, **params["pde"])
    datasets = exact_fields(case, {**params, "grid": config[case]["grid"]})
    smpc = smpc_settings(case, params).with_chance(enabled=False)
    sweep = run_actuator_sweep(pde_case, datasets, smpc, seed=int(global_param(params, "seed")),
                               model_error_std=0.0)
    out.mkdir(parents=True, exist_ok=True)
    metrics = sweep_metrics(sweep)
    write_json(out / "metrics.json", metrics)
    return metrics


def main() -> None:
    parser = stage_rerun_parser(__doc__.splitlines()[0],
                                "folder for actuator_sweep.h5, metrics.json and the log")
    parser.add_argument("--sets", default="fourier:16",
                        help="actuator sets, e.g. uniform,fourier:4,fourier:16")
    parser.add_argument("--smpc", default="{}", metavar="JSON",
                        help='overrides of the smpc section, e.g. {"optimizer": "gauss_newton"}')
    parser.add_argument("--exact-fields", action="store_true",
                        help="the exact node solutions on the config's grid, not --results")
    args = parser.parse_args()
    config = load_config(args.config, known_cases=list(CASES))
    params = stage_params(config, args.case, "actuator_sweep")
    params["smpc"] = merge_configs(params["smpc"], json.loads(args.smpc))
    params["smpc"]["actuators"]["sweep"] = parse_sets(args.sets)
    if args.exact_fields:
        print(json.dumps(exact_sweep(args.case, params, config, args.out), indent=1,
                         sort_keys=True))
        return
    inputs = artifact_paths(args.case, "actuator_sweep", args.results)["inputs"]
    args.out.mkdir(parents=True, exist_ok=True)
    outputs = {"sweep": args.out / "actuator_sweep.h5", "metrics": args.out / "metrics.json"}
    metrics = actuator_sweep.run(args.case, params, inputs, outputs, log=args.out / "sweep.log")
    print(json.dumps(metrics, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
