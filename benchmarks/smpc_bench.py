"""SMPC benchmark: closed-loop figures per case, measured, beside the paper's and the baselines'.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/smpc_bench.py [--cases ns kdv burgers]
        [--config config/config.yaml] [--fields exact|results] [--mc-samples 10000]
        [--actuators uniform:1 fourier:4 fourier:16 [--optimizers lbfgsb gauss_newton]]

``--fields exact`` (default) builds the PINN-PCE-shaped fields from the exact
node solutions (Taylor–Green closed form, spectral reference solver for
Burgers/KdV at the Gauss nodes, nx from the config's grid): the paper's
"independent PCE-SMPC verification calculation" and a surrogate-error-free
check of the controller. ``--fields results`` reads results/<case>/pce/fields.h5
(the trained PINN-PCE). Prints one line per target with the measured value;
timings are wall times of this process (say whether the machine was quiet).

``smpc.chance.epsilon_p: measured`` (the configs' default) takes ε_P from the reference
node states: with ``--fields results`` results/<case>/reference/reference.h5, with
``--fields exact`` the exact fields themselves (ε_P = 0) unless ``--bias B`` adds B to
every node state of the predictor (NS: B × the Taylor–Green mode, amplitude + B), a
PINN bias of known size (ε_P = |B|); the violation rate is then printed with the full
tightening, with ε_P = 0 (``violation_rate_eps0``) and without tightening.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from pinnpce import pce
from pinnpce.config import fill_section, load_config, merge_configs, stage_params
from pinnpce.io import read_artifact
from pinnpce.pdes import CASES, get_case, output_grid
from pinnpce.pdes.base import ClosedForm
from pinnpce.pdes.base import exact_fields as pdes_exact_fields
from pinnpce.smpc.baseline import run_baseline
from pinnpce.smpc.closed_loop_artifact import delta_sweep_arrays
from pinnpce.smpc.experiment import (
    closed_loop_metrics,
    measured_epsilon,
    run_experiment,
)
from pinnpce.smpc.settings import BaselineSettings, SMPCSettings
from pinnpce.solvers.spectral1d import SpectralSolver1D
from pinnpce.stages.smpc import resolve_epsilon

TARGETS = {
    "ns": [("rmse_uncontrolled", "paper 4.51e-2"),
           ("rmse_controlled", "paper 2.04e-4; with exact nodes we get 2.294e-4 (+12 %) "
            "with eq. NS_SMPC_cost as written (lambda_a charged at all N_p "
            "steps), 2.106e-4 (+3 %) with input_penalty per_move; the "
            "paper's integrated error 1.90e-4 and input range match to "
            "0.2 %, so the gap is in an unstated detail of its RMSE"),
           ("control_min", "paper -0.0434"), ("control_max", "paper 0.0815"),
           ("tracking_error_uncontrolled", "paper 1.06e-2"), ("tracking_error", "paper 1.90e-4"),
           ("tracking_reduction_pct", "paper 98.2"), ("solve_ms_median", "target <= 5 ms")],
    "burgers": [("cost_ratio", "target <= 1.01"),
                ("tracking_rel_l2_t1", "best uniform ~0.84-0.92"),
                ("tracking_rel_l2_t2", ""), ("tracking_rel_l2_t3", ""),
                ("tracking_rel_error_max", "paper < 0.04 (pointwise |(u-u_ref)/u|)"),
                ("solve_ms_median", "target <= 20 ms")],
    "kdv": [("cost_ratio", "target <= 1.03"), ("tracking_error", "paper 4e-4..7e-4 (mean MSE)"),
            ("tracking_rel_l2_max", ""), ("solve_ms_median", "target <= 20 ms")],
}
COMMON = [("violation_rate", "target <= delta"),
          ("violation_rate_eps0", "tightened with eps_P = 0"),
          ("violation_rate_untightened", "without tightening"),
          ("epsilon_p", "eps_P of the tightening (max over rows)"),
          ("n_fallback", "failed solves, every closed loop")]
SPEEDUPS = [("speedup_online", "vs (a) the paper's solvers"),
            ("speedup_same_predictor", "vs (b) the same predictor"),
            ("speedup_precomputed", "vs (c) offline MC moments")]


def exact_fields(name: str, params: dict) -> dict:
    case = get_case(name, **params["pde"])
    grid = output_grid(case, params.get("grid"))
    rule = pce.gauss_rule([case.parameter.family], n=int(params["pce"]["n_nodes"]))
    basis = pce.total_degree([case.parameter.family], order=int(params["pce"]["order"]))
    nu = case.parameter.from_standard(rule.nodes[:, 0])
    if isinstance(case, ClosedForm):
        node_fields = pdes_exact_fields(case, grid, nu)
    else:
        x = grid["x"]
        u0 = np.array([case.initial_condition(x, nu=n)["u"] for n in nu])
        node_fields = SpectralSolver1D(case, x.size, 0.0025).solve(u0, nu, grid["t"])[:, None]
    return {**grid, "nodes": rule.nodes, "weights": rule.weights,
            "multi_indices": basis.multi_indices, "node_fields": node_fields}


def biased(name: str, datasets: dict, bias: float) -> dict:
    """The fields with ``bias`` added to every node state (NS: bias × the Taylor–Green mode)."""
    out = dict(datasets)
    node_fields = np.array(datasets["node_fields"], dtype=np.float64, copy=True)
    if name == "ns":  # the Taylor–Green mode
        xx, yy = np.meshgrid(datasets["x"], datasets["y"], indexing="ij")
        node_fields[:, 0] += bias * (-np.sin(yy) * np.cos(xx))[None, None]
        node_fields[:, 1] += bias * (np.sin(xx) * np.cos(yy))[None, None]
    else:
        node_fields += bias
    out["node_fields"] = node_fields
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["ns", "kdv", "burgers"])
    parser.add_argument("--config", default="config/config.yaml")
    parser.add_argument("--fields", choices=["exact", "results"], default="exact")
    parser.add_argument("--mc-samples", type=int, default=None)
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--bias", type=float, default=0.0,
                        help="with --fields exact: add this to every predictor node state")
    parser.add_argument("--smpc", default="{}", metavar="JSON",
                        help='overrides of the smpc section, e.g. {"horizon": 20}')
    parser.add_argument("--actuators", nargs="*", default=None, metavar="KIND:COUNT",
                        help="instead of the paper set-up, compare actuator sets, e.g. "
                             "uniform:1 fourier:4 fourier:16 (tracking vs the best open loop)")
    parser.add_argument("--optimizers", nargs="+", default=None,
                        choices=["lbfgsb", "gauss_newton"],
                        help="with --actuators: run each non-uniform actuator set with each "
                             "smpc.optimizer (median update time, closed-loop cost, tracking "
                             "vs best)")
    args = parser.parse_args()
    config = load_config(args.config, known_cases=list(CASES))
    for name in args.cases:
        params = stage_params(config, name, "baseline")
        params["grid"] = config[name]["grid"]
        params["smpc"] = merge_configs(params["smpc"], json.loads(args.smpc))
        smpc = SMPCSettings.from_section(fill_section("smpc", params["smpc"]), f"{name}.smpc")
        case = get_case(name, **params["pde"])
        epsilon_p = None
        if args.fields == "exact":
            reference = exact_fields(name, params)
            datasets = biased(name, reference, args.bias) if args.bias else reference
            source = "exact node solutions" + (f" + bias {args.bias:g}" if args.bias else "")
            if smpc.chance.epsilon_p == "measured":
                epsilon_p = measured_epsilon(case, datasets, reference, smpc)["epsilon_p"]
        else:
            path = Path("results") / name / "pce" / "fields.h5"
            art = read_artifact(path, "pce_fields")
            datasets = art.datasets
            source = str(path)
            ref_path = Path("results") / name / "reference" / "reference.h5"
            epsilon_p, _ = resolve_epsilon(smpc, {"reference": ref_path}, case, art)
        if args.actuators is not None and name != "ns":
            compare_actuators(name, case, datasets, params, args.actuators, args.optimizers)
            continue
        start = time.perf_counter()
        exp = run_experiment(case, datasets, smpc, seed=int(params["seed"]),
                             epsilon_p=epsilon_p)
        metrics = closed_loop_metrics(exp)
        print(f"\n== {name} ({source}; smpc experiment {time.perf_counter() - start:.1f} s)")
        for key, note in TARGETS.get(name, []) + COMMON:
            value = metrics.get(f"{name}.smpc.{key}")
            if value is not None:
                print(f"  {key:32s} {value:12.5g}   {note}")
        if "delta" in (k.split(".")[-1] for k in metrics):
            print(f"  {'delta':32s} {metrics[name + '.smpc.delta']:12.5g}")
        if exp.delta_sweep:
            sweep = delta_sweep_arrays(exp)
            print(f"  delta sweep ({exp.n_true} true draws): delta -> violation rate "
                  "tightened / untightened")
            for d, r, ru in zip(sweep["deltas"], sweep["violation_rate"],
                                sweep["violation_rate_untightened"], strict=True):
                print(f"    {d:8.3g} {r:10.4g} {ru:10.4g}")
        if args.no_baseline:
            continue
        baseline = fill_section("baseline", params["baseline"])
        if args.mc_samples:
            baseline["mc_samples"] = args.mc_samples
            baseline["sample_counts"] = [n for n in baseline["sample_counts"]
                                         if n <= args.mc_samples]
        start = time.perf_counter()
        result = run_baseline(case, datasets, smpc, BaselineSettings.from_section(baseline),
                              seed=int(params["seed"]))
        bm = result.metrics()
        print(f"  -- Monte Carlo SMPC, {result.n_samples} samples "
              f"({time.perf_counter() - start:.1f} s)")
        print(f"  {'pce_solve_ms_median':32s} {bm[name + '.mc_smpc.pce_solve_ms_median']:12.5g}")
        for v, how in result.how.items():
            if v in result.variant_ms:
                print(f"  {'solve_ms_median_' + v:32s} "
                      f"{bm[f'{name}.mc_smpc.solve_ms_median_{v}']:12.5g}   {how}")
        for key, note in SPEEDUPS:
            value = bm.get(f"{name}.smpc.{key}")
            if value is not None:
                print(f"  {key:32s} {value:12.5g}   {note}")
        pce_ms = float(np.median(result.pce_ms))
        arrays = result.sweep_arrays()
        if arrays["n_samples"].size > 1:
            print("  sample sweep: N -> median update ms (speedup) per variant")
            for i, n in enumerate(arrays["n_samples"]):
                cells = [f"{v}: {arrays[f'solve_ms_median_{v}'][i]:.4g} "
                         f"({arrays[f'solve_ms_median_{v}'][i] / pce_ms:.3g}x)"
                         for v in result.variant_ms]
                print(f"    {int(n):8d}  " + "  ".join(cells))


def compare_actuators(name: str, case, datasets: dict, params: dict,  # noqa: ANN001
                      specs: list[str], optimizers: list[str] | None = None) -> None:
    """Closed-loop and best open-loop relative L2 tracking error for each actuator set.

    With ``optimizers``, each non-uniform set runs once per ``smpc.optimizer`` (the uniform
    set keeps the shift map and L-BFGS-B); the lines give the median update time (wall and
    process CPU time), the closed-loop cost (whole-run J on the model) and its ratio to the
    first optimizer's.
    """
    print(f"\n== {name}: actuator sets (relative L2 of the plant mean at the report times)")
    for spec in specs:
        kind, _, count = spec.partition(":")
        runs = [None] if kind == "uniform" or not optimizers else optimizers
        first_cost = None
        for optimizer in runs:
            section = merge_configs(params["smpc"], {
                "actuators": {"kind": kind, "count": int(count or 1)},
                "chance": {"enabled": False}, "n_true": 4})
            if optimizer is not None:
                section["optimizer"] = optimizer
            smpc = SMPCSettings.from_section(fill_section("smpc", section), f"{name}.smpc")
            start = time.perf_counter()
            with _cpu_timed_updates() as cpu:
                m = closed_loop_metrics(run_experiment(case, datasets, smpc,
                                                       seed=int(params["seed"])))
            cpu_ms = 1e3 * np.median(cpu[:int(m[f"{name}.smpc.n_updates"])])
            g = {k.split(".")[-1]: v for k, v in m.items()}
            first_cost = g["closed_loop_cost"] if first_cost is None else first_cost
            label = spec if optimizer is None else f"{spec} {optimizer}"
            print(f"  {label:24s} closed loop rel L2 max {g['tracking_rel_l2_max']:.4f}  best open "
                  f"loop {g.get('open_loop_rel_l2_max', float('nan')):.4f}  ratio "
                  f"{g.get('tracking_rel_l2_vs_best', float('nan')):.3f}  cost "
                  f"{g['closed_loop_cost']:.6g} ({g['closed_loop_cost'] / first_cost:.5f} of "
                  f"the first)  cost ratio vs open loop {g.get('cost_ratio', float('nan')):.4f}"
                  f"  update ms median {g['solve_ms_median']:.1f} max {g['solve_ms_max']:.0f}"
                  f" (CPU median {cpu_ms:.1f})  ({time.perf_counter() - start:.0f} s)", flush=True)


@contextlib.contextmanager
def _cpu_timed_updates() -> Iterator[list[float]]:
    """Record the process CPU time of every GradientController.solve call (the closed loop's
    updates first, then the open-loop solve): on a shared machine the wall time of an update
    includes waiting for a core, its CPU time does not."""
    from pinnpce.smpc.gradient_controller import GradientController

    seconds: list[float] = []
    original = GradientController.solve

    def timed(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        start = time.process_time()
        try:
            return original(self, *args, **kwargs)
        finally:
            seconds.append(time.process_time() - start)

    GradientController.solve = timed
    try:
        yield seconds
    finally:
        GradientController.solve = original


if __name__ == "__main__":
    main()
