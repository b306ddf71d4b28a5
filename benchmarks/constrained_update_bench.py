"""The chance-constrained SMPC update: the SQP of pinnpce.smpc.control.sqp against SLSQP (and NS's
dense route against cvxpy + CLARABEL), side by side, each along its own closed loop.

Usage::

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/constrained_update_bench.py \\
        [--targets burgers kdv allen_cahn burgers_f16 ns] [--config config/config.yaml] \\
        [--slsqp-updates 3] [--repeats 2] [--loop measured|closed] [--adjoint-rows]

The loop timed: ``controller.solve`` (one constrained update: the tightened chance rows
of eq. smpc_chance_tightened with ε_P = 0, the config's δ and back-off) at every update
of ``run_loop`` with one true-ξ plant (ξ = 0.3) and no feedback (the paper-verification
case), warm-started from the shifted previous plan; with ``--loop measured`` at every update
of the loop the ``smpc`` stage runs for each plant of its constrained batches
(``experiment.run_batch``: measured state, learning as configured, so with learning a map
and moments at the posterior nodes per update, the per-update set-up the verification case
does not have; σ_m = 0; no loop cost); the load:
the paper config's horizon, update_every and actuators, on the PINN-PCE-shaped fields of
the exact node solutions on the config's grid (``smpc_bench.exact_fields``, no trained
artifact needed). Targets (issue text):
Burgers and KdV with the uniform input (shift map) <= 5 ms at horizon 100 and 20,
Allen-Cahn (discretized map, 5 Fourier actuators, horizon 25) <= 100 ms, Burgers with
16 Fourier actuators <= 60 ms. Each figure is the median over the loop's updates of
wall time and of process CPU time, with /proc/loadavg beside it; old (SLSQP, or
CLARABEL for NS) and new are run alternately ``--repeats`` times in this process;
SLSQP on the discretized map takes seconds to a minute per update, so its loop is cut
after ``--slsqp-updates`` updates (the figures say how many).

The SQP's condensed QPs are solved by the config's ``smpc.qp_backend`` (default ``daqp``,
:mod:`pinnpce.smpc.control.daqp_qp`; ``active_set`` the own solver). Measured 2026-12-25,
``--targets burgers kdv allen_cahn --new-only --repeats 1 --max-updates 30``, paper
config, taskset -c 0, median CPU ms per update, main (37bd03c, ``active_set``) and the
``daqp`` branch alternately, two runs each. Uncontended (load 3.6, wall = CPU): before
burgers 7.61/7.72, kdv 4.59/4.72, allen_cahn 76.9/76.3; after burgers 6.55/6.69, kdv
3.78/3.94, allen_cahn 75.3/72.8 (first update burgers 23 -> 13 ms). Reruns while core 0
was shared (wall about 2x CPU, load 1.6-3.8) put before and after within each other's
noise (burgers 8.4-9.4 against 7.7-9.9 ms).

``--adjoint-rows`` and ``--screen-rows TAU`` (discretized-map targets) look at where the
SQP update's time goes there. Measured at 526ce7f, Allen-Cahn, paper config, one plant at
ξ = 0.3, 50 updates, taskset -c 0, load 4-5.6 (2-core machine shared): the batched
adjoint (3.4 per update, ~60 of ~85-95 ms CPU; the rest the rollouts ~13, the Galerkin
Hessian ~4, the QP ~2) costs 5.6 ms with the cost cotangent alone and 25 ms with all 25
chance rows (its FFTs, already one call per stage over all rows and nodes, are most of
it: pocketfft at ~0.6 µs per length-256 transform, torch's no faster); no row is active
at any of the 151 linearised points (largest g −0.0068; g > −0.03 at a median of 0, at
most 18 of 25). The row screening (``smpc.row_screening``, default τ = 0.03, with its
safeguard, :func:`pinnpce.smpc.control.sqp.sqp_solve`; ``--screen-rows TAU`` compares it
with all rows, ``--row-screening TAU`` sets it for the timed loops), measured 2026-12-25,
``--targets burgers kdv allen_cahn --new-only --repeats 1 --max-updates 30``, paper config,
taskset -c 0, load 1.98-2.07 (wall = CPU), ``--row-screening 0`` and ``0.03`` alternately,
three runs each, median CPU ms per update: Allen-Cahn 63.3/64.6/63.9 -> 25.5/25.4/26.0
(rows linearised per update 79.2 -> 6.2, 25 per linearisation unscreened; no re-solve of the
safeguard in 50 updates; plans equal to 2.9e-14). On the shift map's CallbackModel
(screened by the Jacobian's rows) it did not pay: Burgers 5.81/5.81/5.78 against
5.71/5.79/5.84, KdV 3.37/3.39/3.38 against 3.60/3.61/3.61, so the controller leaves the
shift map unscreened. Burgers with 16 Fourier actuators at the paper's horizon 100
(K = 1600): the first (cold) constrained update takes 141 s CPU with or without screening
(200 SQP iterations, the iteration limit; the K = 1600 QPs, not the rows, are its cost).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from smpc_bench import exact_fields

from pinnpce.config import fill_section, load_config, merge_configs, stage_params
from pinnpce.pdes import CASES, get_case
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.experiment import run_batch
from pinnpce.smpc.experiments.feedback import measurement_model
from pinnpce.smpc.experiments.settings import ActuatorSettings, SMPCSettings
from pinnpce.smpc.loops.open_loop import closed_loop_cost

#: target -> (case, actuators or None, the old and new (settings key, value), target ms)
TARGETS = {
    "burgers": ("burgers", None, ("constrained_optimizer", "slsqp", "sqp"), 5.0),
    "kdv": ("kdv", None, ("constrained_optimizer", "slsqp", "sqp"), 5.0),
    "allen_cahn": ("allen_cahn", None, ("constrained_optimizer", "slsqp", "sqp"), 100.0),
    "burgers_f16": ("burgers", ("fourier", 16), ("constrained_optimizer", "slsqp", "sqp"), 60.0),
    "ns": ("ns", None, ("qp_solver", "CLARABEL", "dense"), float("nan")),
}


class _Cut(Exception):
    """Raised by the timed solve to end a loop after the updates asked for."""


def load() -> str:
    return Path("/proc/loadavg").read_text().split()[0]


def _run_measured(case, datasets, setup, settings) -> float:  # noqa: ANN001
    """One constrained measured loop as the stage's ``run_batch`` runs each plant
    (learning as configured, σ_m = 0 in place of ``measured``); returns NaN (no loop cost)."""
    measurement = measurement_model(case, datasets, settings, setup, model_error_std=0.0)
    nu = case.parameter.from_standard(np.array([0.3]))
    run_batch(case, setup, measurement, nu, np.array([0]), 0, datasets)
    return float("nan")


def time_loop(case, datasets, smpc: dict, actuators, max_updates: int | None,  # noqa: ANN001
              loop: str = "closed") -> dict:
    """One loop, each update timed (wall and CPU); ``max_updates``: stop after these;
    ``loop``: ``closed`` (``run_loop`` without feedback, ξ = 0.3) or ``measured`` (the
    stage's default loop with feedback, one plant at ξ = 0.3)."""
    settings = SMPCSettings.from_section(fill_section("smpc", smpc), f"{case.name}.smpc")
    kw = {} if actuators is None else {"actuators": ActuatorSettings(actuators[0],
                                                                     actuators[1], None)}
    setup = build_setup(case, datasets, settings, epsilon_p=0.0, with_constraints=True, **kw)
    ctrl = setup.controller
    solve = ctrl.solve
    wall, cpu, results = [], [], []

    def timed(reference: np.ndarray, warm: np.ndarray | None = None):  # noqa: ANN202
        if max_updates is not None and len(results) >= max_updates:
            raise _Cut
        c0, w0 = time.process_time(), time.perf_counter()
        res = solve(reference, warm)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        results.append(res)
        return res

    ctrl.solve = timed
    cost = float("nan")
    load_before = load()
    try:
        if loop == "measured":
            cost = _run_measured(case, datasets, setup, settings)
        else:
            run = run_batch(case, setup, None, np.array([0.3]), np.array([0]), 0, datasets)
            cost = closed_loop_cost(setup.predictor, ctrl.cost, run.loops[0].inputs,
                                    setup.reference)
    except _Cut:
        pass
    return {"wall_ms": 1e3 * np.median(wall), "cpu_ms": 1e3 * np.median(cpu),
            "first_ms": 1e3 * wall[0], "updates": len(wall), "cost": cost,
            "iterations": float(np.median([r.iterations for r in results])),
            "softened": sum(r.qp_softened for r in results),
            "statuses": sorted({r.status.split(":")[0] for r in results}),
            "load": f"{load_before}->{load()}", "horizon": ctrl.horizon, "m": ctrl.m,
            "rows": float(np.mean([r.rows_linearized for r in results])),
            "plans": [np.asarray(r.v) for r in results]}


def adjoint_rows_probe(case, datasets, smpc: dict, actuators, max_updates: int,  # noqa: ANN001
                       row_counts: tuple[int, ...] = (0, 1, 3, 5, 10)) -> None:
    """On the discretized map: how near the chance rows are to active at the SQP's
    linearised points (g > −τ), and the CPU of one batched adjoint (``vjp``) with the cost
    cotangent and the rows of the last r steps only, against all rows (the work is
    proportional to the rows: each is stepped from its own step back)."""
    from pinnpce.smpc.control import sqp
    from pinnpce.smpc.prediction import discretized_map

    calls, rows = [], []
    vjp, linearize = discretized_map.LinearizedRollout.vjp, sqp.AdjointModel.linearize

    def keep_vjp(lin, g):  # noqa: ANN001, ANN202
        calls.append((lin, np.array(g)))
        return vjp(lin, g)

    def keep_rows(model, point):  # noqa: ANN001, ANN202
        rows.append(np.array(point.rows))
        return linearize(model, point)

    discretized_map.LinearizedRollout.vjp, sqp.AdjointModel.linearize = keep_vjp, keep_rows
    try:
        time_loop(case, datasets, smpc, actuators, max_updates, "measured")
    finally:
        discretized_map.LinearizedRollout.vjp, sqp.AdjointModel.linearize = vjp, linearize
    n_rows = calls[0][1].shape[1] - 1  # the full horizon's (the last updates' are shorter)
    for tau in (1e-1, 3e-2, 1e-2, 1e-8):
        near = np.array([np.sum(g > -tau) for g in rows])
        print(f"  rows with g > -{tau:g}: median {np.median(near):g}, max {near.max()} of "
              f"{n_rows} over {len(rows)} linearised points", flush=True)
    calls = [(lin, cot) for lin, cot in calls if cot.shape[1] == n_rows + 1]
    for r in (*[c for c in row_counts if c < n_rows], n_rows):
        c0 = time.process_time()
        for lin, cot in calls:
            vjp(lin, cot[:, :1 + r])
        print(f"  vjp with the cost and {r:3d} rows: "
              f"{1e3 * (time.process_time() - c0) / len(calls):7.2f} ms CPU, load {load()}",
              flush=True)


def compare_screened(case, datasets, smpc: dict, actuators, max_updates: int,  # noqa: ANN001
                     tau: float) -> None:
    """The loop with all rows linearised (``smpc.row_screening: 0``) and with the library's
    screening at τ: CPU per update of each, the rows linearised per update, and the largest
    difference of the plans (applied inputs) update by update."""
    full = time_loop(case, datasets, {**smpc, "row_screening": 0.0}, actuators, max_updates,
                     "measured")
    screened = time_loop(case, datasets, {**smpc, "row_screening": tau}, actuators,
                         max_updates, "measured")
    diff = max(float(np.max(np.abs(a - b))) for a, b in zip(full["plans"], screened["plans"],
                                                             strict=True))
    for label, out in (("all rows", full), (f"rows g > -{tau:g}", screened)):
        print(f"  {label:16s} CPU {out['cpu_ms']:8.2f} ms median over {out['updates']} "
              f"updates, iterations {out['iterations']:g}, rows linearised per update "
              f"{out['rows']:.1f}, load {out['load']}", flush=True)
    print(f"  max |v_screened - v_all| over the updates' plans: {diff:.3e}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", nargs="+", default=list(TARGETS), choices=list(TARGETS))
    parser.add_argument("--config", nargs="+", default=["config/config.yaml"],
                        help="config files, later ones overriding (e.g. config/config.yaml "
                        "config/quick.yaml)")
    parser.add_argument("--slsqp-updates", type=int, default=3,
                        help="updates of the SLSQP loop on the discretized map (slow)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--new-only", action="store_true", help="time only the new update")
    parser.add_argument("--max-updates", type=int, default=None,
                        help="stop every loop after this many updates")
    parser.add_argument("--loop", choices=("closed", "measured"), default="measured",
                        help="measured (default): the loop the smpc stage runs (learning as "
                        "configured); closed: run_loop without feedback (verification, with "
                        "the whole-run loop cost)")
    parser.add_argument("--adjoint-rows", action="store_true",
                        help="discretized-map targets: the near-active rows and the adjoint's "
                        "CPU against the number of cotangent rows (see adjoint_rows_probe)")
    parser.add_argument("--screen-rows", type=float, default=None, metavar="TAU",
                        help="also run the loop with all rows linearised and with "
                        "smpc.row_screening TAU, and compare plans and CPU")
    parser.add_argument("--row-screening", type=float, default=None, metavar="TAU",
                        help="smpc.row_screening of the timed loops (default: the config's; "
                        "0: off)")
    args = parser.parse_args()
    config = load_config(args.config, known_cases=list(CASES))
    for target in args.targets:
        name, actuators, (key, old, new), goal = TARGETS[target]
        params = stage_params(config, name, "baseline")
        params["grid"] = config[name]["grid"]
        smpc = merge_configs(params["smpc"], {"chance": {"enabled": True}})
        if args.row_screening is not None:
            smpc["row_screening"] = args.row_screening
        case = get_case(name, **params["pde"])
        datasets = exact_fields(name, params)
        discretized = actuators is not None or name == "allen_cahn"
        print(f"\n== {target}: {case.name}, actuators {actuators or 'config'}, "
              f"horizon {smpc['horizon']}, target {goal:g} ms", flush=True)
        if args.adjoint_rows and discretized:
            adjoint_rows_probe(case, datasets, {**smpc, key: new}, actuators,
                               args.max_updates or 15)
        if args.screen_rows is not None:
            compare_screened(case, datasets, {**smpc, key: new}, actuators,
                             args.max_updates or 15, args.screen_rows)
        for rep in range(args.repeats):
            for label, value in ((old, old), (new, new)):
                if args.new_only and label == old:
                    continue
                cut = args.slsqp_updates if (label == "slsqp" and discretized) else \
                    args.max_updates
                out = time_loop(case, datasets, {**smpc, key: value}, actuators, cut,
                                args.loop)
                print(f"  [{rep}] {key}={label:9s} median wall {out['wall_ms']:9.2f} ms, CPU "
                      f"{out['cpu_ms']:9.2f} ms (first {out['first_ms']:.1f} ms) over "
                      f"{out['updates']} updates (K = {out['horizon']}x{out['m']}), "
                      f"iterations {out['iterations']:g}, softened {out['softened']}, "
                      f"status {out['statuses']}, loop cost {out['cost']:.10g}, "
                      f"rows/update {out['rows']:.1f}, "
                      f"load {out['load']}", flush=True)


if __name__ == "__main__":
    main()
