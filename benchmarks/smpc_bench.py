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

``--updates`` times the SMPC updates at the solver limit instead, every figure with the
machine load (/proc/loadavg) beside it, baseline and candidate in this process,
``--repeats`` passes, medians of wall and process CPU time: NS the dense QP update against
CasADi + qpOASES on the same condensed QP (H, g, bounds of each update of the dense
controller's closed loop, update by update; the bare solver call, warm-started from its
previous solution; skipped with a message when casadi, the optional ``[bench]`` extra, is
not installed); Burgers and KdV each ``--optimizers`` choice (default lbfgsb newton), each
along its own closed loop (warm-started from its previous plan), the optimizers' passes
alternating, with its evaluations per update and the whole-run closed-loop cost of its
loop against the first's.
``--results-dir`` reads ``--fields results`` from another results folder (e.g. a complete
paper-config run).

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
import os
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
from pinnpce.smpc.experiments.baseline import run_baseline
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.experiment import run_experiment
from pinnpce.smpc.experiments.metrics import delta_sweep_table, experiment_metrics
from pinnpce.smpc.experiments.model_error import measured_epsilon
from pinnpce.smpc.experiments.settings import ActuatorSettings, BaselineSettings, SMPCSettings
from pinnpce.smpc.loops.open_loop import closed_loop_cost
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
                        choices=["lbfgsb", "gauss_newton", "newton", "box_sqp"],
                        help="with --actuators: run each non-uniform actuator set with each "
                             "smpc.optimizer (median update time, closed-loop cost, tracking "
                             "vs best); with --updates: the Burgers/KdV optimizers compared "
                             "(default lbfgsb newton)")
    parser.add_argument("--updates", action="store_true",
                        help="time the updates: NS dense QP vs CasADi + qpOASES, Burgers/KdV "
                             "the --optimizers, alternating passes (module docstring)")
    parser.add_argument("--repeats", type=int, default=20,
                        help="with --updates: passes over the closed loop's updates")
    parser.add_argument("--results-dir", default="results",
                        help="with --fields results: the results folder to read")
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
            path = Path(args.results_dir) / name / "pce" / "fields.h5"
            art = read_artifact(path, "pce_fields")
            datasets = art.datasets
            source = str(path)
            ref_path = Path(args.results_dir) / name / "reference" / "reference.h5"
            epsilon_p, _ = resolve_epsilon(smpc, {"reference": ref_path}, case, art)
        if args.updates:
            print(f"\n== {name}: update timings ({source})")
            if name == "ns":
                time_dense_against_casadi(case, datasets, params["smpc"], args.repeats)
            else:
                compare_optimizers(case, datasets, params["smpc"],
                                   args.optimizers or ["lbfgsb", "newton"], args.repeats)
            continue
        if args.actuators is not None and name != "ns":
            compare_actuators(name, case, datasets, params, args.actuators, args.optimizers)
            continue
        start = time.perf_counter()
        exp = run_experiment(case, datasets, smpc, seed=int(params["seed"]),
                             epsilon_p=epsilon_p, feedback="none")
        metrics = experiment_metrics(exp)
        print(f"\n== {name} ({source}; smpc experiment {time.perf_counter() - start:.1f} s)")
        for key, note in TARGETS.get(name, []) + COMMON:
            value = metrics.get(f"{name}.smpc.{key}")
            if value is not None:
                print(f"  {key:32s} {value:12.5g}   {note}")
        if "delta" in (k.split(".")[-1] for k in metrics):
            print(f"  {'delta':32s} {metrics[name + '.smpc.delta']:12.5g}")
        if exp.delta_sweep:
            sweep = delta_sweep_table(exp)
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
            section = merge_configs(params["smpc"], {"chance": {"enabled": False}, "n_true": 4})
            if kind != "uniform":
                section["map"] = "discretized"
            if optimizer is not None:
                section["optimizer"] = optimizer
            smpc = SMPCSettings.from_section(fill_section("smpc", section), f"{name}.smpc")
            start = time.perf_counter()
            with _cpu_timed_updates() as cpu:
                m = experiment_metrics(run_experiment(
                    case, datasets, smpc, seed=int(params["seed"]), feedback="none",
                    actuators=ActuatorSettings(kind, int(count or 1), None)))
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


def load() -> str:
    """The machine load as ``uptime`` prints it (1, 5, 15 min), to print beside a timing."""
    one, five, fifteen = Path("/proc/loadavg").read_text().split()[:3]
    return f"load {one} {five} {fifteen} ({os.cpu_count()} cores)"


def _median_ms(seconds: list[float]) -> float:
    return 1e3 * float(np.median(seconds))


def _settings(case, section: dict, **changes: object) -> SMPCSettings:  # noqa: ANN001
    """The ``smpc`` section with ``changes`` and without chance constraint, validated."""
    merged = merge_configs(section, {"chance": {"enabled": False}, **changes})
    return SMPCSettings.from_section(fill_section("smpc", merged), f"{case.name}.smpc")


def _timed_update(setup, ctrl, time_index: int, plan: np.ndarray | None,  # noqa: ANN001
                  times: dict[str, list]):  # noqa: ANN202
    """One update at ``time_index`` (reference t_{k+1..k+N}); appends its wall and process CPU
    seconds to ``times["wall"]``, ``times["cpu"]``; returns the SolveResult."""
    ref = setup.reference(time_index + 1 + np.arange(ctrl.horizon_now()))
    wall, cpu = time.perf_counter(), time.process_time()
    res = ctrl.solve(ref, plan)
    times["cpu"].append(time.process_time() - cpu)
    times["wall"].append(time.perf_counter() - wall)
    return res


def time_dense_against_casadi(case, datasets: dict, section: dict,  # noqa: ANN001
                              repeats: int) -> None:
    """NS: the dense QP update (whole update: gradient, warm-started active set, plan, cost)
    and CasADi + qpOASES on the same condensed QP (the solver call alone, given H, g and the
    bounds of the same update, warm-started from its previous primal and dual solution),
    interleaved update by update along the dense controller's closed loop."""
    setup = build_setup(case, datasets, _settings(case, section, qp_solver="dense"))
    ctrl, amap = setup.controller, setup.predictor.map
    try:
        import casadi
    except ImportError:
        casadi = None
        print("  CasADi is not installed: only the dense update is timed (install the optional "
              "extra: .venv/bin/pip install -e '.[bench]')")
    ours: dict[str, list[float]] = {"wall": [], "cpu": []}
    theirs: dict[str, list[float]] = {"wall": [], "cpu": []}
    worst = 0.0
    solver = None
    for _ in range(repeats):
        amap.reset()
        plan, warm_x, warm_lam = None, None, None
        while amap.time_index < setup.n_steps:
            res = _timed_update(setup, ctrl, amap.time_index, plan, ours)
            dense = ctrl._compiled[ctrl.horizon_now()]["dense"]
            if casadi is not None:
                if solver is None:
                    k = dense.g.size
                    solver = casadi.conic("qp", "qpoases", {"h": casadi.Sparsity.dense(k, k),
                                                           "a": casadi.Sparsity(0, k)},
                                          {"printLevel": "none"})
                    h, lo, hi = dense.box.hessian, dense.lower, dense.upper
                g = dense.g.copy()
                x0 = np.zeros(g.size) if warm_x is None else warm_x
                lam0 = np.zeros(g.size) if warm_lam is None else warm_lam
                wall, cpu = time.perf_counter(), time.process_time()
                out = solver(h=h, g=g, lbx=lo, ubx=hi, x0=x0, lam_x0=lam0)
                theirs["cpu"].append(time.process_time() - cpu)
                theirs["wall"].append(time.perf_counter() - wall)
                warm_x = np.asarray(out["x"]).ravel()
                warm_lam = np.asarray(out["lam_x"]).ravel()
                worst = max(worst, float(np.max(np.abs(warm_x - res.v[:, 0][
                    np.minimum(np.arange(g.size), res.v.shape[0] - 1)]))))
            amap.advance(res.v[:1])
            plan = res.v[1:]
    n = len(ours["wall"])
    print(f"  dense QP update (pinnpce): median {_median_ms(ours['wall']):.4f} ms wall, "
          f"{_median_ms(ours['cpu']):.4f} ms CPU over {n} updates; {load()}")
    if casadi is not None:
        print(f"  CasADi {casadi.__version__} + qpOASES, solver call alone: median "
              f"{_median_ms(theirs['wall']):.4f} ms wall, {_median_ms(theirs['cpu']):.4f} ms "
              f"CPU; same plans to {worst:.1e}; {load()}")
        print(f"  ratio CasADi / pinnpce (wall medians): "
              f"{np.median(theirs['wall']) / np.median(ours['wall']):.2f}")


def compare_optimizers(case, datasets: dict, section: dict,  # noqa: ANN001
                       optimizers: list[str], repeats: int) -> None:
    """Burgers/KdV with the uniform input: the update of each ``smpc.optimizer`` along its own
    nominal closed loop (each update warm-started from the previous plan, as the smpc stage
    runs it), the optimizers' passes alternating ``repeats`` times in this process so that
    both see the same machine load; then the whole-run closed-loop cost of each one's loop.

    Whole passes, not update-by-update interleaving: an update that follows another
    optimizer's update finds its tables evicted from the CPU caches, which the closed loop
    never does (Burgers: 0.64 ms alone, 0.8-1.1 ms interleaved with L-BFGS-B, load ~1-5)."""
    setups = {o: build_setup(case, datasets, _settings(case, section, optimizer=o))
              for o in optimizers}
    stats = {o: {"wall": [], "cpu": [], "evaluations": []} for o in optimizers}
    costs = {}
    for _ in range(repeats):
        for optimizer, setup in setups.items():
            ctrl, step_map, st = setup.controller, setup.predictor.map, stats[optimizer]
            step_map.reset()
            plan, inputs = None, []
            while step_map.time_index < setup.n_steps:
                res = _timed_update(setup, ctrl, step_map.time_index, plan, st)
                st["evaluations"].append(res.evaluations)
                n = min(setup.update_every, setup.n_steps - step_map.time_index)
                inputs.append(res.v[:n])
                step_map.advance(res.v[:n])
                plan = res.v[n:]
            if optimizer not in costs:
                costs[optimizer] = closed_loop_cost(setup.predictor, ctrl.cost,
                                                    np.concatenate(inputs), setup.reference)
    for optimizer in optimizers:
        st = stats[optimizer]
        print(f"  {optimizer:8s} update median {_median_ms(st['wall']):.3f} ms wall, "
              f"{_median_ms(st['cpu']):.3f} ms CPU, evaluations median "
              f"{np.median(st['evaluations']):g} (max {max(st['evaluations'])}) over "
              f"{len(st['wall'])} updates; closed-loop cost {costs[optimizer]:.10g} "
              f"({costs[optimizer] / costs[optimizers[0]] - 1:+.2e} vs {optimizers[0]}); "
              f"{load()}")


@contextlib.contextmanager
def _cpu_timed_updates() -> Iterator[list[float]]:
    """Record the process CPU time of every GradientController.solve call (the closed loop's
    updates first, then the open-loop solve): on a shared machine the wall time of an update
    includes waiting for a core, its CPU time does not."""
    from pinnpce.smpc.control.gradient_controller import GradientController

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
