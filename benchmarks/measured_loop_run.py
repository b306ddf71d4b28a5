"""The measured-state experiment of one case without its chance-constrained loops.

Runs what the ``smpc`` stage runs first (:func:`pinnpce.smpc.experiments.experiment.
run_experiment` with ``constrained=False``: the uncontrolled plants, the main
measured loop with online learning of ξ, the same loops without learning, the best open-loop
bound) from ``<results>/<case>/pce/fields.h5`` and ``reference.h5`` (σ_m measured as the
stage measures it), optionally with fewer true plants than ``smpc.n_true`` (the tracking
metrics of Burgers/KdV are over the N_s Gauss-node plants; the posterior metrics over the
true plants and the nodes), and writes the ``closed_loop`` artifact and the metrics the stage
would write for them (no violation rates). For a machine too busy to run the whole stage::

    OMP_NUM_THREADS=1 python benchmarks/measured_loop_run.py --case burgers --n-true 8 \\
        --out results/burgers/smpc_unconstrained
"""

from __future__ import annotations

import json
import time
from dataclasses import replace

from paper_run_args import stage_rerun_parser

from pinnpce.config import artifact_paths, load_config, stage_params
from pinnpce.io import write_artifact, write_json
from pinnpce.pdes import CASES
from pinnpce.smpc.experiments.closed_loop_artifact import closed_loop_datasets
from pinnpce.smpc.experiments.experiment import run_experiment
from pinnpce.smpc.experiments.metrics import experiment_metrics
from pinnpce.stages.smpc import read_case_fields, resolve_model_error, smpc_settings


def main() -> None:
    parser = stage_rerun_parser(__doc__.splitlines()[0],
                                "folder for closed_loop.h5 and metrics.json")
    parser.add_argument("--n-true", type=int, default=None,
                        help="true plants (default smpc.n_true)")
    args = parser.parse_args()
    config = load_config(args.config, known_cases=list(CASES))
    params = stage_params(config, args.case, "smpc")
    inputs = artifact_paths(args.case, "smpc", args.results)["inputs"]
    art, case = read_case_fields("measured_loop_run", args.case, params, inputs, {}, ())
    smpc = smpc_settings(args.case, params)
    if args.n_true is not None:
        smpc = replace(smpc, n_true=int(args.n_true))
    seed = int(params["seed"])
    sigma_m = resolve_model_error(smpc, inputs, case, art)
    start = time.perf_counter()
    exp = run_experiment(case, art.datasets, smpc, seed=seed, model_error_std=sigma_m,
                         constrained=False, feedback="measured")
    metrics = experiment_metrics(exp)
    metrics[f"{args.case}.smpc.wall_seconds"] = time.perf_counter() - start
    datasets, attrs = closed_loop_datasets(exp)
    args.out.mkdir(parents=True, exist_ok=True)
    write_artifact(args.out / "closed_loop.h5", "closed_loop", datasets, attrs=attrs,
                   provenance={"config": params, "seed": seed, "n_true": smpc.n_true})
    write_json(args.out / "metrics.json", metrics)
    print(json.dumps(metrics, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
