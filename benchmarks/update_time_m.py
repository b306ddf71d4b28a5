"""The online SMPC update time against the number M of uncertain parameters.

One update of the measured loop (:func:`pinnpce.smpc.loops.loop.run_loop` with feedback, as
the ``smpc`` stage runs it): measurement, state estimate, with learning the Bayesian update of
ξ (M = 1: :mod:`pinnpce.smpc.estimation.xi_posterior`; M = 2: the tensor-grid posterior of
:mod:`pinnpce.smpc.estimation.xi_posterior_nd`) and the posterior's rule and moments, then
the controller's solve. Timed per update by the loop itself (``LoopRun.update_seconds``), on
the process's CPU clock (:func:`cpu_clock`: the loop's timer reads ``time.process_time``, so
the time the process waits for a core on a loaded machine is not counted; ``--clock wall``:
the loop's own wall clock), one process on one thread: pin it with ``taskset -c 0``.

:func:`update_seconds` is the measurement (also the online-update column of
``benchmarks/scaling_m.py``). Run as a script, it compares Burgers at M = 1 and M = 2 on the
same grid, horizon and settings, alternating the two in one process so both see the same
load, each over the loops of the same ``--n-true`` seeded true plants: node fields from the
closed form (Cole–Hopf, exact at every (ν, a)) at the tensor Gauss rule of ``--nodes``
points per dimension, total degree ``--order``, the quick config's
Burgers ``smpc`` section (horizon 25) with ``--n-steps`` steps, learning on with σ_m =
``--model-error-std`` (the closed form has no surrogate error: the quick PINN's measured σ_m
stands in for it), no chance constraint (the stage's ``update_ms_median`` is its main
loop's, which has none)::

    OMP_NUM_THREADS=1 taskset -c 0 .venv/bin/python benchmarks/update_time_m.py --rounds 5

``--config paper``: the paper config's Burgers ``smpc`` section (horizon 100, the whole
time grid of 250 steps) and grid (nx 256, nt 251), M = 2 with the a range of
``config/ablations/burgers_m2.yaml`` (the same as :data:`M2_PDE`).

Prints per round the medians (ms) and their ratio M = 2 / M = 1, then the median over rounds
and the load average before and after.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.config import fill_section, load_config, merge_configs, stage_params
from pinnpce.pdes import CASES, get_case, output_grid
from pinnpce.pdes.base import exact_fields, parameter_values, uncertain_parameters
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.experiment import run_batch
from pinnpce.smpc.experiments.feedback import measurement_model
from pinnpce.smpc.experiments.plant_batch import true_parameter_batch
from pinnpce.smpc.experiments.settings import SMPCSettings
from pinnpce.smpc.loops import loop as loop_module

REPO = Path(__file__).resolve().parents[1]
#: The Burgers parameters of the comparison: ν, then the Cole–Hopf constant a (M = 2).
M2_PDE = {"a_range": [1.9, 2.5]}


#: The configuration files of ``--config``: the quick run's, or the paper run's.
CONFIG_FILES = {"quick": ("config.yaml", "quick.yaml"), "paper": ("config.yaml",)}
#: The quick comparison's output grid (``--config paper``: the paper config's Burgers grid).
QUICK_GRID = {"nx": 64, "nt": 251}


def smpc_section(case: str, overrides: dict[str, Any], config: str = "quick"
                 ) -> dict[str, Any]:
    """The ``<case>.smpc`` section of ``config`` (:data:`CONFIG_FILES`, every key filled)
    with ``overrides`` deep-merged over it."""
    loaded = load_config([REPO / "config" / name for name in CONFIG_FILES[config]],
                         known_cases=list(CASES))
    section = merge_configs(stage_params(loaded, case, "smpc")["smpc"], overrides)
    return fill_section("smpc", section, where=f"{case}.smpc")


def quick_smpc_section(case: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """The quick config's ``<case>.smpc`` section (config/config.yaml + config/quick.yaml,
    every key filled) with ``overrides`` deep-merged over it."""
    return smpc_section(case, overrides, "quick")


def comparison_grid(case: Any, config: str) -> dict[str, np.ndarray]:
    """The output grid of the comparison: :data:`QUICK_GRID`, or the paper config's
    ``burgers.grid`` (nx 256, nt 251)."""
    if config == "quick":
        return output_grid(case, QUICK_GRID)
    loaded = load_config([REPO / "config" / "config.yaml"], known_cases=list(CASES))
    return output_grid(case, loaded["burgers"]["grid"])


def closed_form_fields(case: Any, grid: dict[str, np.ndarray], n_nodes: int, order: int
                       ) -> dict[str, np.ndarray]:
    """pce_fields datasets of ``case`` with the closed form at the tensor Gauss rule of
    ``n_nodes`` points per dimension: ``nodes (N_s, M)``, ``weights (N_s,)``,
    ``multi_indices (N_P, M)`` (total degree ``order``), ``node_fields (N_s, 1, nt, nx)``."""
    families = [p.pce_family for p in uncertain_parameters(case)]
    rule = pce.gauss_rule(families, n=n_nodes)
    basis = pce.total_degree(families, order=order)
    first, extra = parameter_values(uncertain_parameters(case), rule.nodes)
    return {**grid, "nodes": rule.nodes, "weights": rule.weights,
            "multi_indices": basis.multi_indices,
            "node_fields": exact_fields(case, grid, first, **extra)}


class _ProcessClock:
    """``time`` as the loop module reads it, with ``perf_counter`` the process's CPU clock."""

    perf_counter = staticmethod(time.process_time)


@contextlib.contextmanager
def cpu_clock(enabled: bool = True) -> Iterator[None]:
    """Within it the loop's per-update timers (:mod:`pinnpce.smpc.loops.loop`) read the
    process's CPU time (``time.process_time``) instead of the wall clock."""
    saved = loop_module.time
    if enabled:
        loop_module.time = _ProcessClock  # type: ignore[assignment]
    try:
        yield
    finally:
        loop_module.time = saved


def update_seconds(case: Any, datasets: dict[str, np.ndarray], section: dict[str, Any],
                   learning: bool, model_error_std: float, seed: int = 0) -> np.ndarray:
    """(B, U) seconds (wall, or CPU within :func:`cpu_clock`) of every update of the measured
    loop of each of the B = ``section["n_true"]`` seeded true plants (the stage's main loop,
    :func:`~pinnpce.smpc.experiments.experiment.run_batch`, without its N_s node plants: one
    plant's update does not depend on the others), ``learning`` on or off, σ_m =
    ``model_error_std`` in the likelihood, no chance constraint."""
    settings = SMPCSettings.from_section(merge_configs(section, {
        "measurement": {"learning": bool(learning), "model_error_std": model_error_std}}),
        f"{case.name}.smpc")
    setup = build_setup(case, datasets, settings)
    measurement = measurement_model(case, datasets, setup.settings, setup,
                                    model_error_std=model_error_std)
    _, values = true_parameter_batch(case, int(settings.n_true), seed)
    batch = run_batch(case, setup, measurement, values, np.arange(len(values)), seed,
                      datasets)
    return batch.stacked("update_seconds")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--nodes", type=int, default=5)
    parser.add_argument("--order", type=int, default=3)
    parser.add_argument("--n-steps", type=int, default=None,
                        help="closed-loop steps (default: 80 with --config quick, the whole "
                             "time grid with --config paper)")
    parser.add_argument("--n-true", type=int, default=8)
    parser.add_argument("--config", choices=tuple(CONFIG_FILES), default="quick",
                        help="the smpc section and grid: the quick run's (horizon 25, nx 64) "
                             "or the paper run's (horizon 100, nx 256; M = 2 its ablation "
                             "config/ablations/burgers_m2.yaml's a range)")
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    parser.add_argument("--model-error-std", type=float, default=0.06,
                        help="sigma_m of the likelihood (the closed-form fields have none; "
                             "0.06: the quick Burgers PINN's measured value)")
    args = parser.parse_args()
    load_before = os.getloadavg()
    n_steps = 80 if args.n_steps is None and args.config == "quick" else args.n_steps
    section = smpc_section("burgers", {"n_steps": n_steps, "n_true": args.n_true}, args.config)
    cases = {1: get_case("burgers"), 2: get_case("burgers", **M2_PDE)}
    grid = comparison_grid(cases[1], args.config)
    fields = {m: closed_form_fields(c, grid, args.nodes, args.order) for m, c in cases.items()}
    medians: dict[int, list[float]] = {1: [], 2: []}
    for r in range(args.rounds):
        for m in (1, 2) if r % 2 == 0 else (2, 1):
            with cpu_clock(args.clock == "cpu"):
                seconds = update_seconds(cases[m], fields[m], section, learning=True,
                                         model_error_std=args.model_error_std)
            medians[m].append(1e3 * float(np.median(seconds)))
        print(f"round {r}: M = 1 {medians[1][-1]:.2f} ms, M = 2 {medians[2][-1]:.2f} ms, "
              f"ratio {medians[2][-1] / medians[1][-1]:.2f}", flush=True)
    ratios = np.array(medians[2]) / np.array(medians[1])
    print(f"median over {args.rounds} rounds: M = 1 {np.median(medians[1]):.2f} ms, M = 2 "
          f"{np.median(medians[2]):.2f} ms, ratio {np.median(ratios):.2f} "
          f"(min {ratios.min():.2f}, max {ratios.max():.2f}); N_s = {args.nodes}^M, "
          f"P = {args.order}, {n_steps or 'all'} steps, {args.n_true} true plants, sigma_m "
          f"{args.model_error_std}, {args.clock} clock; load average "
          f"before {load_before[0]:.2f}, after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
