"""CPU per plant of the smpc stage's constrained measured loop, and how much of it is the QP.

Usage::

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/plant_loop_cost.py \\
        [--cases burgers kdv ns] [--plants 2] [--repeats 3] [--config config/config.yaml]
        [--unconstrained] [--smpc '{"optimizer": "gauss_newton"}']

Run it once per code version with that version first on ``PYTHONPATH`` (e.g.
``PYTHONPATH=/work/main/src`` and ``PYTHONPATH=<worktree>/src``), alternately, to compare.

The load: one batch of ``experiment.run_batch`` per case, as the ``smpc`` stage runs its
constrained batches (measured state, learning as configured, chance rows with the pce
quantile, ε_P = 0, σ_m = 0), on the paper config's horizon, update_every and actuators, on
the PINN-PCE-shaped fields of the exact node solutions (``smpc_bench.exact_fields``, no
trained artifact needed), at ``--plants`` true ξ evenly spread in [−0.8, 0.8] (standard
coordinates), plant indices 0..n−1 (the stage's seeds). The set-up (fields, maps, the
measurement model) is built once per case, outside the timing.

Reported per case (min over ``--repeats`` of process CPU seconds / plants, and the
/proc/loadavg before the case): ``total`` the whole run_batch, ``solve`` the controller's
solves (``loop.solve_update``), ``qp`` the QP subproblems inside them
(``DaqpQP.solve`` and ``ActiveSetQP.solve``, whichever ``smpc.qp_backend`` picks),
``rest = total − qp`` (everything but the QP), and the updates per plant. The timers
wrap those functions (one ``process_time`` pair per call);
``--breakdown`` adds the loop's steps (``_measured_view`` = measure + learn + estimate,
``_learn``, ``_update_constraints``, ``_apply`` (which holds ``plant``), ``LoopRecord.solved``
= ``record`` and the plant's ``advance``), each min over the repeats.

Measured (2-core machine shared with other runs, load average 4.7-5.4, taskset -c 0,
2 plants, min of 3, two alternating rounds), rest (all but the QP) per plant, 37bd03c ->
the loop fast paths: Burgers 0.78 -> 0.65 and 0.88 -> 0.77 s, KdV 0.215 -> 0.172 and
0.210 -> 0.205 s, NS 0.259 -> 0.233 and 0.278 -> 0.246 s (the chance rows' set-up
-35 %, the state estimate -55 %); results bitwise those of 37bd03c.

Then (load 1.7-3.1, same protocol), 526ce7f -> the record's back-off rows from the solve's
spectral rows or last rollout and the learning maps from the coefficients' spectra:
``record`` Burgers 0.092 -> 0.031 and 0.097 -> 0.028 s, KdV 0.015 -> 0.009 and 0.013 ->
0.008 s, Allen–Cahn (``--cases allen_cahn --plants 1 --repeats 1``) 0.369 -> 0.018 s;
rest Burgers 0.740 -> 0.716 and 0.767 -> 0.657 s, KdV 0.213 -> 0.192 and 0.197 ->
0.177 s (NS's paths unchanged: 0.285 -> 0.268 and 0.271 -> 0.260 s is the noise);
results move at round-off only (the record ~1e-14 relative; with learning the plans).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from smpc_bench import exact_fields  # noqa: E402

from pinnpce.config import fill_section, load_config, merge_configs, stage_params  # noqa: E402
from pinnpce.pdes import CASES, get_case  # noqa: E402
from pinnpce.smpc.control import active_set_qp, daqp_qp  # noqa: E402
from pinnpce.smpc.experiments import experiment  # noqa: E402
from pinnpce.smpc.experiments.builders import build_setup  # noqa: E402
from pinnpce.smpc.experiments.feedback import measurement_model  # noqa: E402
from pinnpce.smpc.experiments.settings import SMPCSettings  # noqa: E402
from pinnpce.smpc.loops import loop  # noqa: E402
from pinnpce.smpc.loops import plant as plant_module  # noqa: E402

TIMERS: dict[str, float] = {"solve": 0.0, "qp": 0.0, "updates": 0.0}
#: with --breakdown: the loop's steps (loop.py functions, looked up by name at each call)
PHASES = ("_measured_view", "_learn", "_update_constraints", "_apply")


def _timed(function, name: str, count: bool = False):
    def wrapper(*args, **kwargs):
        start = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            TIMERS[name] += time.process_time() - start
            if count:
                TIMERS["updates"] += 1

    return wrapper


def install_timers(breakdown: bool) -> None:
    """Wrap the solve of an update (``run_loop`` calls ``loop.solve_update`` by name) and
    the QP subproblem (``DaqpQP.solve``, ``ActiveSetQP.solve``); with ``breakdown`` also
    the loop's steps (:data:`PHASES`, ``LoopRecord.solved`` and the plant's ``advance``)."""
    loop.solve_update = _timed(loop.solve_update, "solve", count=True)
    active_set_qp.ActiveSetQP.solve = _timed(active_set_qp.ActiveSetQP.solve, "qp")
    daqp_qp.DaqpQP.solve = _timed(daqp_qp.DaqpQP.solve, "qp")
    if not breakdown:
        return
    for name in PHASES:
        TIMERS[name] = 0.0
        setattr(loop, name, _timed(getattr(loop, name), name))
    TIMERS["record"] = TIMERS["plant"] = 0.0
    loop.LoopRecord.solved = _timed(loop.LoopRecord.solved, "record")
    for cls in (plant_module.SpectralPlant, plant_module.AmplitudePlant):
        cls.advance = _timed(cls.advance, "plant")


def case_load(name: str, config: dict, n_plants: int, constrained: bool = True,
              overrides: dict | None = None):
    """The stage's measured batch of ``name`` (constrained, or with the chance constraint
    off; ``overrides`` of the smpc section): (case, setup, measurement, ν, datasets)."""
    params = stage_params(config, name, "baseline")
    params["grid"] = config[name]["grid"]
    smpc = merge_configs(params["smpc"], {"chance": {"enabled": constrained},
                                          **(overrides or {})})
    case = get_case(name, **params["pde"])
    datasets = exact_fields(name, params)
    settings = SMPCSettings.from_section(fill_section("smpc", smpc), f"{case.name}.smpc")
    setup = build_setup(case, datasets, settings, epsilon_p=0.0,
                        with_constraints=constrained)
    measurement = measurement_model(case, datasets, settings, setup, model_error_std=0.0)
    nu = case.parameter.from_standard(np.linspace(-0.8, 0.8, n_plants))
    return case, setup, measurement, nu, datasets


def time_batch(load, n_plants: int) -> dict[str, float]:
    """One run_batch of the load: CPU seconds per plant (total, solve, qp, rest), updates."""
    case, setup, measurement, nu, datasets = load
    for key in TIMERS:
        TIMERS[key] = 0.0
    start = time.process_time()
    experiment.run_batch(case, setup, measurement, nu, np.arange(n_plants), 0, datasets)
    total = time.process_time() - start
    out = {"total": total, **{key: value for key, value in TIMERS.items() if key != "updates"}}
    out = {key: value / n_plants for key, value in out.items()}
    out["rest"] = out["total"] - out["qp"]
    out["updates"] = TIMERS["updates"] / n_plants
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=["burgers", "kdv", "ns"])
    parser.add_argument("--plants", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--config", default="config/config.yaml")
    parser.add_argument("--breakdown", action="store_true",
                        help="also time the loop's steps (measure+learn+estimate, learn, "
                             "constraints, apply, record, plant)")
    parser.add_argument("--unconstrained", action="store_true",
                        help="the chance constraint off (the bound-only update, e.g. "
                             "Allen-Cahn's smpc loops on the paper config)")
    parser.add_argument("--smpc", default="{}", metavar="JSON",
                        help='overrides of the smpc section, e.g. {"optimizer": "box_sqp"}')
    args = parser.parse_args()
    import pinnpce

    config = load_config(args.config, known_cases=list(CASES))
    install_timers(args.breakdown)
    print(f"pinnpce from {Path(pinnpce.__file__).parent}; {args.plants} plants, "
          f"min of {args.repeats}; CPU s per plant"
          + ("; chance constraint off" if args.unconstrained else "") + f"; smpc {args.smpc}")
    for name in args.cases:
        load = case_load(name, config, args.plants, not args.unconstrained,
                         json.loads(args.smpc))
        loadavg = Path("/proc/loadavg").read_text().split()[:3]
        runs = [time_batch(load, args.plants) for _ in range(args.repeats)]
        best = {key: min(run[key] for run in runs) for key in runs[0]}
        print(f"{name:8s} total {best['total']:.3f}  solve {best['solve']:.3f}  "
              f"qp {best['qp']:.3f}  rest {best['rest']:.3f}  updates {best['updates']:.0f}"
              f"  (load {' '.join(loadavg)})", flush=True)
        if args.breakdown:
            print("         " + "  ".join(f"{key.strip('_')} {best[key]:.3f}"
                                        for key in (*PHASES, "record", "plant")), flush=True)


if __name__ == "__main__":
    main()
