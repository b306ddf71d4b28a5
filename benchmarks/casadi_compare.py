"""NS: the SMPC update in the stage's own loop against CasADi + qpOASES hotstarted, same QPs.

Usage::

    OMP_NUM_THREADS=1 PYTHONPATH=<casadi dir> taskset -c 0 python benchmarks/casadi_compare.py \\
        [--config config/config.yaml] [--repeats 2]

For the unconstrained and the chance-constrained NS update, one measured loop is run as the
``smpc`` stage runs each plant (:func:`pinnpce.smpc.experiments.experiment.run_batch`,
learning as configured, σ_m = 0 in place of ``measured``, one plant at ξ = 0.3, the paper
config's horizon, move blocking and bounds, fields from the exact node solutions,
``smpc_bench.exact_fields``). Each ``controller.solve`` is timed (wall and process CPU; the
loop's own ``solve_seconds`` beside it) and, right after it, the condensed QP it solved is
handed to CasADi's ``conic('S', 'qpoases', ...)``:

* unconstrained (routes ``dense``/``dense_rebuilt``): min ½θᵀHθ + gᵀθ, l ≤ θ ≤ u with the
  update's H (the box QP's), g and bounds;
* constrained (route ``dense_sqp``): the SQP's first QP written in θ, min ½θᵀHθ +
  (∇J − Hθ₀)ᵀθ, l ≤ θ ≤ u, Gθ ≤ Gθ₀ − g(θ₀) (exact for the linear ``pce`` rows: the
  update itself).

One CasADi function object serves every update of a loop (qpOASES keeps its working set
between calls of one object: its hotstart) and is also given x0, lam_x0 and lam_a0 of the
previous solution. Whether qpOASES honours those is checked separately: each recorded QP
solved by a fresh object without and with the previous solution as x0/lam (the iteration
counts are printed). The solver call alone is timed on the CasADi side (no set-up).
The constrained loop runs once per ``smpc.qp_backend`` (``daqp``, then ``active_set``: the
same loop, the backend the only difference, so its update times are before/after). After
each loop the recorded QPs are re-solved alone by :class:`~pinnpce.smpc.control.daqp_qp.DaqpQP`
cold and warm-started from the previous QP's working set, and by the solver the route uses
otherwise (unconstrained: the route's :class:`~pinnpce.smpc.control.box_qp.BoxQP` from the
update's start; constrained: :class:`~pinnpce.smpc.control.active_set_qp.ActiveSetQP`,
cold and warm), each the best of 5 calls, medians over the loop's QPs.
Medians with /proc/loadavg beside them; casadi is optional (a message and exit 0 without).

Measured 2026-12-25 (``--repeats 2``, paper config, taskset -c 0, load 1.5; each line
names its backend): unconstrained (route ``dense_rebuilt``, BoxQP whatever the backend)
update 0.385/0.361 ms CPU, the recorded box QPs alone BoxQP 13.9/13.7 us, DAQP 31.3/31.4
cold, 31.4/31.2 warm (so the bound-only route keeps BoxQP), qpOASES 0.20 ms per call;
constrained (route ``dense_sqp``) update 1.092/1.111 ms CPU with ``daqp``, 1.292/1.270
with ``active_set``; its QPs alone DAQP 60/58 us cold, 72/72 warm (the warm start does
not pay here), ActiveSetQP 247/254 cold, 228/227 warm; qpOASES hotstarted 0.35 ms per call.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from smpc_bench import exact_fields

from pinnpce.config import fill_section, load_config, merge_configs, stage_params
from pinnpce.pdes import CASES, get_case
from pinnpce.smpc.control import qp_controller
from pinnpce.smpc.control.active_set_qp import ActiveSetQP
from pinnpce.smpc.control.box_qp import BoxQP
from pinnpce.smpc.control.daqp_qp import DaqpQP
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.experiment import run_batch
from pinnpce.smpc.experiments.feedback import measurement_model
from pinnpce.smpc.experiments.settings import SMPCSettings


def load() -> str:
    return Path("/proc/loadavg").read_text().split()[0]


def _box_qp(ctrl) -> dict:  # noqa: ANN001
    """The unconstrained update's condensed QP (H, g, bounds) as it was just solved."""
    dense = ctrl._compiled[ctrl.horizon_now()]["dense"]
    return {"h": dense.box.hessian, "g": dense.g.copy(), "lbx": dense.lower,
            "ubx": dense.upper, "start": dense.start.copy()}


class _FirstSQPQP:
    """Wraps ``qp_controller.sqp_solve`` to record the first QP of each update, in θ; its own
    (wall, CPU) seconds in ``spent``, taken off the update's time by the caller."""

    def __init__(self) -> None:
        self.last: dict | None = None
        self.spent = (0.0, 0.0)
        self._inner = qp_controller.sqp_solve

    def __call__(self, model, theta0, lower, upper, **kw):  # noqa: ANN001, ANN003, ANN204
        wall, cpu = time.perf_counter(), time.process_time()
        theta = np.clip(np.asarray(theta0, dtype=np.float64), lower, upper)
        point = model.linearize(model.evaluate(theta))
        h = point.qp.hessian
        self.last = {"h": h, "g": point.gradient - h @ theta, "a": point.jacobian,
                     "uba": point.jacobian @ theta - point.rows, "lbx": lower, "ubx": upper}
        self.spent = (time.perf_counter() - wall, time.process_time() - cpu)
        return self._inner(model, theta0, lower, upper, **kw)


def _qpoases(casadi, qp: dict, options: dict):  # noqa: ANN001, ANN202
    k = qp["g"].size
    pattern = {"h": casadi.Sparsity.dense(k, k)}
    pattern["a"] = casadi.Sparsity.dense(*qp["a"].shape) if "a" in qp else casadi.Sparsity(0, k)
    return casadi.conic("S", "qpoases", pattern, options)


def _call(solver, qp: dict, warm: dict | None) -> tuple[dict, float, float]:  # noqa: ANN001
    args = {key: qp[key] for key in ("h", "g", "lbx", "ubx", "a", "uba") if key in qp}
    if "a" in qp:
        args["lba"] = -np.inf * np.ones(qp["uba"].size)
    if warm is not None:
        args.update(warm)
    wall, cpu = time.perf_counter(), time.process_time()
    out = solver(**args)
    return out, time.perf_counter() - wall, time.process_time() - cpu


def _warm_of(out: dict, qp: dict) -> dict:
    warm = {"x0": np.asarray(out["x"]).ravel(), "lam_x0": np.asarray(out["lam_x"]).ravel()}
    if "a" in qp:
        warm["lam_a0"] = np.asarray(out["lam_a"]).ravel()
    return warm


def run(case, datasets, section: dict, constrained: bool, casadi, backend: str  # noqa: ANN001
          ) -> dict:
    """One measured loop (module docstring); per update our times and qpOASES's."""
    merged = merge_configs(section, {"chance": {"enabled": constrained}, "qp_solver": "dense",
                                     "qp_backend": backend})
    settings = SMPCSettings.from_section(fill_section("smpc", merged), f"{case.name}.smpc")
    setup = build_setup(case, datasets, settings, epsilon_p=0.0, with_constraints=constrained)
    ctrl = setup.controller
    capture = _FirstSQPQP()
    qp_controller.sqp_solve = capture
    solve, rec = ctrl.solve, {"ours_wall": [], "ours_cpu": [], "theirs_wall": [],
                              "theirs_cpu": [], "iters": [], "qps": [], "gap": [], "routes": []}
    state: dict = {"solver": None, "warm": None}
    options = {"printLevel": "none", "error_on_fail": False}

    def timed(reference, warm=None):  # noqa: ANN001, ANN202
        capture.spent = (0.0, 0.0)
        wall, cpu = time.perf_counter(), time.process_time()
        res = solve(reference, warm)
        rec["ours_cpu"].append(time.process_time() - cpu - capture.spent[1])
        rec["ours_wall"].append(time.perf_counter() - wall - capture.spent[0])
        rec["routes"].append(res.route)
        qp = capture.last if constrained else _box_qp(ctrl)
        if casadi is None:
            rec["qps"].append((qp, None))
            return res
        if state["solver"] is None:
            state["solver"] = _qpoases(casadi, qp, options)
        out, w, c = _call(state["solver"], qp, state["warm"])
        rec["theirs_wall"].append(w)
        rec["theirs_cpu"].append(c)
        rec["iters"].append(int(state["solver"].stats()["iter_count"]))
        rec["qps"].append((qp, state["warm"]))
        state["warm"] = _warm_of(out, qp)
        x = state["warm"]["x0"]
        theta = res.v[np.minimum(np.arange(x.size), res.v.shape[0] - 1), 0]
        rec["gap"].append(float(np.max(np.abs(x - theta))))
        return res

    ctrl.solve = timed
    measurement = measurement_model(case, datasets, settings, setup, model_error_std=0.0)
    nu = case.parameter.from_standard(np.array([0.3]))
    try:
        loop = run_batch(case, setup, measurement, nu, np.array([0]), 0, datasets).loops[0]
    finally:
        qp_controller.sqp_solve = capture._inner
    rec["loop_solve"] = list(loop.solve_seconds)
    return rec


def _best_us(solve, n: int = 5) -> float:  # noqa: ANN001
    best = np.inf
    for _ in range(n):
        wall = time.perf_counter()
        solve()
        best = min(best, time.perf_counter() - wall)
    return 1e6 * best


def solvers_alone(qps: list, constrained: bool) -> dict[str, float]:
    """Median µs per recorded QP: DAQP cold and warm (the previous QP's working set), and the
    route's other solver (BoxQP from the update's start; ActiveSetQP cold and warm)."""
    times: dict[str, list[float]] = {}
    objects: dict[tuple, object] = {}
    previous: dict[str, np.ndarray | None] = {"daqp": None, "active_set": None}
    for qp, _ in qps:
        rows = (qp["a"], qp["uba"]) if constrained else (None, None)
        args = (qp["g"], qp["lbx"], qp["ubx"], *rows)
        kinds = {"daqp": DaqpQP, "active_set": ActiveSetQP} if constrained else {
            "daqp": DaqpQP, "box_qp": BoxQP}
        for name, kind in kinds.items():
            key = (name, id(qp["h"]))
            if key not in objects:
                objects[key] = kind(qp["h"])
            solver = objects[key]
            if name == "box_qp":
                times.setdefault("box_qp", []).append(_best_us(
                    lambda s=solver, q=qp: s.solve(q["g"], q["lbx"], q["ubx"], q["start"])))
                continue
            times.setdefault(f"{name}_cold", []).append(_best_us(
                lambda s=solver, a=args: s.solve(*a)))
            ws = previous[name]
            times.setdefault(f"{name}_warm", []).append(_best_us(
                lambda s=solver, a=args, ws=ws: s.solve(*a, working_set=ws)))
            previous[name] = solver.solve(*args, working_set=ws).working_set
    return {name: float(np.median(values)) for name, values in times.items()}


def honours_warm_start(casadi, qps: list) -> tuple[float, float]:  # noqa: ANN001
    """Median qpOASES iterations of a fresh object per QP: without, and with x0/lam given."""
    cold, hinted = [], []
    for qp, warm in qps[1:]:
        for hints, out in ((None, cold), (warm, hinted)):
            solver = _qpoases(casadi, qp, {"printLevel": "none", "error_on_fail": False})
            _call(solver, qp, hints)
            out.append(int(solver.stats()["iter_count"]))
    return float(np.median(cold)), float(np.median(hinted))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="config/config.yaml")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    try:
        import casadi
    except ImportError:
        casadi = None
        print("casadi is not importable: only our updates are timed (pip install casadi into a "
              "folder of your own and put it on PYTHONPATH for this run)")
    config = load_config(args.config, known_cases=list(CASES))
    params = stage_params(config, "ns", "smpc")
    params["grid"] = config["ns"]["grid"]
    case = get_case("ns", **params["pde"])
    datasets = exact_fields("ns", params)
    for rep in range(args.repeats):
        for constrained, backend in ((False, "daqp"), (True, "daqp"), (True, "active_set")):
            rec = run(case, datasets, params["smpc"], constrained, casadi, backend)
            ms = lambda xs: 1e3 * float(np.median(xs)) if xs else float("nan")  # noqa: E731
            routes = {r: rec["routes"].count(r) for r in sorted(set(rec["routes"]))}
            alone = solvers_alone(rec["qps"], constrained)
            print(f"[{rep}] {'constrained' if constrained else 'unconstrained':13s} "
                  f"qp_backend {backend} {len(rec['ours_wall'])} updates, routes {routes}; "
                  "pinnpce update median "
                  f"{ms(rec['ours_wall']):.4f} ms wall, {ms(rec['ours_cpu']):.4f} ms CPU "
                  f"(the loop's solve_seconds {ms(rec['loop_solve']):.4f} ms, with the QP "
                  f"capture of the constrained route); load {load()}",
                  flush=True)
            print("    solvers alone on the recorded QPs, median us: " + ", ".join(
                f"{name} {value:.1f}" for name, value in alone.items()) + f"; load {load()}",
                flush=True)
            if casadi is None:
                continue
            print(f"    CasADi {casadi.__version__} + qpOASES hotstarted, solver call: median "
                  f"{ms(rec['theirs_wall']):.4f} ms wall, {ms(rec['theirs_cpu']):.4f} ms CPU, "
                  f"iterations median {np.median(rec['iters']):g} (first {rec['iters'][0]}), "
                  f"plans agree to {max(rec['gap']):.1e}; ratio qpOASES/pinnpce (CPU) "
                  f"{np.median(rec['theirs_cpu']) / np.median(rec['ours_cpu']):.2f}; "
                  f"load {load()}", flush=True)
            if rep == 0:
                cold, hinted = honours_warm_start(casadi, rec["qps"])
                print(f"    fresh qpOASES object per QP: median iterations {cold:g} without "
                      f"x0/lam, {hinted:g} with the previous solution as x0/lam_x0/lam_a0",
                      flush=True)


if __name__ == "__main__":
    main()
