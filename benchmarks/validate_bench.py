"""CPU and wall time of the ``validate`` stage on existing paper-config inputs, with a profile.

Runs :func:`pinnpce.stages.validate.run` for each case on the ``model.pt``,
``fields.h5`` and ``reference.h5`` of a finished run (``--inputs``: a results folder
laid out as ``<case>/pinn/model.pt``, ``<case>/pce/fields.h5``,
``<case>/reference/reference.h5``), with the params of ``--config`` (merged over
config/config.yaml as Snakemake does) and one thread, as the rule runs it. Reported per
case: wall seconds, process CPU seconds (``time.process_time``, user + system of this
process: the figure that a loaded machine inflates least), the load average before
and after, and the stage's own timing metrics. ``--profile`` writes a cProfile of each
run (``<out>/<case>.prof``) and prints its top entries by cumulative and by own time.
``--compare-dir RESULTS`` prints every non-timing key whose value differs by more than
1e-12 relative from that folder's ``<case>/validation/metrics.json`` (e.g. the finished
run the inputs came from). A config overlay with ``validate: {mc_evaluation: direct}``
times the path that evaluates every Monte Carlo draw by the model (use ``--seeds 1``).

Usage::

    OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 nice -n 10 .venv/bin/python \\
        benchmarks/validate_bench.py --inputs /path/to/results --cases burgers \\
        [--seeds 2] [--profile] [--out /tmp/validate_bench] [--compare-dir /path/to/results]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import os
import pstats
import time
from pathlib import Path

from pinnpce.config import load_config, stage_params
from pinnpce.io import read_json, write_json

#: Substrings that mark a timing metric (excluded from --compare).
TIMING_MARKERS = ("seconds", "_ms", "speedup", "time")


def is_timing_key(key: str) -> bool:
    """Whether a metrics key is a timing (wall seconds, ms, speedups)."""
    return any(marker in key for marker in TIMING_MARKERS)


def differences(new: dict, old: dict, rtol: float = 1e-12) -> list[tuple[str, float, float, float]]:
    """(key, old, new, relative difference) of every non-timing key that differs by > rtol."""
    rows = []
    for key in sorted(set(new) | set(old)):
        if is_timing_key(key):
            continue
        a, b = old.get(key), new.get(key)
        if a is None or b is None:
            if a != b:
                rows.append((key, a, b, math.inf))
            continue
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            continue
        scale = max(abs(a), abs(b))
        rel = abs(a - b) / scale if scale else 0.0
        if rel > rtol:
            rows.append((key, a, b, rel))
    return rows


def run_case(config: dict, case: str, inputs: Path, out: Path, seeds: int | None,
             profile: bool) -> dict:
    """Run validate once for ``case``; returns timings and the metrics."""
    from pinnpce.stages import validate

    params = stage_params(config, case, "validate")
    if seeds is not None:
        params["validate"] = {**params["validate"], "mc_seeds": seeds,
                              "reference_mc_seeds": min(
                                  seeds, params["validate"].get("reference_mc_seeds") or seeds)}
    paths_in = {"model": inputs / case / "pinn" / "model.pt",
                "fields": inputs / case / "pce" / "fields.h5",
                "reference": inputs / case / "reference" / "reference.h5"}
    paths_out = {"validation": out / case / "validation.h5",
                 "metrics": out / case / "metrics.json"}
    load_before = os.getloadavg()
    profiler = cProfile.Profile() if profile else None
    wall, cpu = time.perf_counter(), time.process_time()
    if profiler is not None:
        profiler.enable()
    metrics = validate.run(case, params, paths_in, paths_out, threads=1)
    if profiler is not None:
        profiler.disable()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    result = {"case": case, "wall_seconds": wall, "cpu_seconds": cpu,
              "load_before": load_before, "load_after": os.getloadavg(),
              "mc_seeds": params["validate"]["mc_seeds"],
              "timings": {k: v for k, v in metrics.items() if is_timing_key(k)},
              "metrics": metrics}
    if profiler is not None:
        profiler.dump_stats(out / f"{case}.prof")
        for order in ("cumulative", "tottime"):
            text = io.StringIO()
            pstats.Stats(profiler, stream=text).sort_stats(order).print_stats(25)
            result[f"profile_{order}"] = text.getvalue()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=Path, required=True)
    parser.add_argument("--cases", nargs="+", default=["burgers", "kdv", "ns"])
    parser.add_argument("--config", type=Path, nargs="+", default=[Path("config/config.yaml")])
    parser.add_argument("--seeds", type=int, default=None,
                        help="override mc_seeds (default: the config's)")
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("/tmp/validate_bench"))
    parser.add_argument("--compare-dir", type=Path, default=None,
                        help="a results folder whose <case>/validation/metrics.json to compare")
    args = parser.parse_args()
    from pinnpce.pdes import CASES

    files = list(args.config)
    if files[0].resolve() != Path("config/config.yaml").resolve():
        files.insert(0, Path("config/config.yaml"))
    config = load_config(files, known_cases=dict(CASES))
    for case in args.cases:
        (args.out / case).mkdir(parents=True, exist_ok=True)
        result = run_case(config, case, args.inputs, args.out, args.seeds, args.profile)
        print(f"== {case}: wall {result['wall_seconds']:.1f} s, CPU {result['cpu_seconds']:.1f} s"
              f" (mc_seeds {result['mc_seeds']}), load {result['load_before'][0]:.2f} -> "
              f"{result['load_after'][0]:.2f}", flush=True)
        print(json.dumps(result["timings"], indent=1), flush=True)
        for order in ("cumulative", "tottime"):
            if f"profile_{order}" in result:
                print(result[f"profile_{order}"], flush=True)
        if args.compare_dir is not None:
            old = read_json(args.compare_dir / case / "validation" / "metrics.json")
            rows = differences(result["metrics"], old)
            print(f"{case}: {len(rows)} non-timing keys differ by > 1e-12 relative", flush=True)
            for key, a, b, rel in rows:
                print(f"  {key}: {a!r} -> {b!r} (rel {rel:.2e})", flush=True)
        write_json(args.out / f"{case}_bench.json",
                   {k: v for k, v in result.items() if not k.startswith("profile_")})


if __name__ == "__main__":
    main()
