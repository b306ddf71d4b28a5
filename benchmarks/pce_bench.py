"""Timing of the PCE engine: projection, moments and evaluation at the pipeline's field sizes.

Measures, for a Legendre expansion of order P = 3 from N_s = 5 Gauss nodes:

* ``project``: :func:`pinnpce.pce.project` of node values ``(N_s, F)`` with
  F = 10^6 field points (target: under 0.2 s);
* ``cov_trace``: :meth:`PolynomialChaos.cov_trace` for that 10^6-point field;
* ``mean_std``: ``mean()`` and ``std()`` for that field;
* ``cov_full``: :meth:`PolynomialChaos.cov` for F = 10^4 points, a
  ``(10^4, 10^4)`` float64 matrix (800 MB).

Each time is the minimum over ``--repeats`` runs (wall clock,
``time.perf_counter``); the values are generated outside the timed region.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/pce_bench.py [--json results/benchmarks/pce.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable

import numpy as np

from pinnpce import pce
from pinnpce.io import write_json

PROJECTION_TARGET_SECONDS = 0.2


def best_time(fn: Callable[[], object], repeats: int) -> float:
    """Minimum wall-clock seconds of ``fn()`` over ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def node_values(rule: pce.QuadratureRule, n_points: int) -> np.ndarray:
    """A smooth field ``(N_s, n_points)``: u(x, ξ) = exp(-0.1 t ν(ξ)) sin(x), ν = 1 + 0.2 ξ."""
    x = np.linspace(0.0, 2.0 * np.pi, n_points, endpoint=False)
    nu = 1.0 + 0.2 * rule.nodes[:, 0]
    return np.exp(-0.1 * nu[:, None]) * np.sin(x)[None, :]


def run(n_points: int, cov_points: int, n_nodes: int, order: int, repeats: int) -> dict:
    """Time projection, moments and covariance; return ``{name: seconds, ...}``."""
    rule = pce.gauss_rule(["legendre"], n=n_nodes)
    basis = pce.total_degree(["legendre"], order=order)
    values = node_values(rule, n_points)
    pc = pce.project(values, rule, basis)
    small = pce.project(node_values(rule, cov_points), rule, basis)
    results = {
        "project_seconds": best_time(lambda: pce.project(values, rule, basis), repeats),
        "cov_trace_seconds": best_time(pc.cov_trace, repeats),
        "mean_std_seconds": best_time(lambda: (pc.mean(), pc.std()), repeats),
        "cov_full_seconds": best_time(small.cov, max(1, repeats // 2)),
    }
    cov = small.cov()
    if not np.isclose(np.trace(cov), small.cov_trace(), rtol=1e-12):
        raise RuntimeError("cov() and cov_trace() disagree")
    return {
        **results,
        "n_points": n_points,
        "cov_points": cov_points,
        "n_nodes": n_nodes,
        "order": order,
        "repeats": repeats,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS", "unset"),
        "machine": f"{platform.machine()} {platform.processor() or ''} "
                   f"{os.cpu_count()} cpus".strip(),
        "project_target_seconds": PROJECTION_TARGET_SECONDS,
        "project_target_met": results["project_seconds"] < PROJECTION_TARGET_SECONDS,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=10**6, help="field points F (projection)")
    parser.add_argument("--cov-points", type=int, default=10**4, help="field points of cov()")
    parser.add_argument("--nodes", type=int, default=5, help="Gauss nodes N_s")
    parser.add_argument("--order", type=int, default=3, help="PCE order P")
    parser.add_argument("--repeats", type=int, default=7, help="runs per timing (minimum kept)")
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    args = parser.parse_args(argv)
    results = run(args.points, args.cov_points, args.nodes, args.order, args.repeats)
    print(f"pce benchmark: Legendre P={args.order}, N_s={args.nodes}, "
          f"min of {args.repeats} runs, OMP_NUM_THREADS={results['omp_num_threads']}")
    print(f"  project   F={args.points:>9,d}: {results['project_seconds']:.4f} s "
          f"(target < {PROJECTION_TARGET_SECONDS} s: "
          f"{'met' if results['project_target_met'] else 'NOT met'})")
    print(f"  cov_trace F={args.points:>9,d}: {results['cov_trace_seconds']:.4f} s")
    print(f"  mean+std  F={args.points:>9,d}: {results['mean_std_seconds']:.4f} s")
    print(f"  cov (full) F={args.cov_points:>8,d}: {results['cov_full_seconds']:.4f} s")
    if args.json:
        write_json(args.json, results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
