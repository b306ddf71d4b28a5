"""Throughput of the batched solvers vs a per-sample loop, and MC vs PCE for Taylor–Green.

Part 1, ``throughput``: for each solver at the paper's grids and steps,

* ``fd_burgers``: the paper's upwind/implicit-Euler Burgers solver, nx = 256,
  Δt = 0.02, t ∈ [0, 5] (250 steps; the paper's Monte Carlo baseline), with its
  default backend (the compiled kernel of :mod:`pinnpce.solvers.fd_kernel`);
* ``fd_burgers_numpy``: the same solver on its numpy/LAPACK backend;
* ``spectral_burgers``: ETDRK4 pseudo-spectral Burgers, nx = 256, Δt = 0.02, 250 steps;
* ``spectral_kdv``: ETDRK4 pseudo-spectral KdV, nx = 256, Δt = 0.02, t ∈ [0, 2] (100 steps);
* ``spectral_ns``: 2D pseudo-spectral Navier–Stokes, 64 × 64, Δt = 0.1, t ∈ [0, 5] (50 steps),

it times ``solver.step`` on a batch of ``--samples`` viscosities drawn from the
case's range (one call, the batch as the leading axis, processed in blocks of
``--chunk`` samples) and on the same samples one at a time in a Python loop
(the first ``--loop-samples`` of them, batch size 1, the same code), and reports
throughput = samples · grid points · steps / wall seconds for both, and their
ratio (the target: batched ≥ 10× the loop for 1,000 Burgers samples). Rates are
per sample, so a loop over fewer samples measures the same rate. Each timing is
the minimum over ``--repeats`` runs (as ``timeit`` does: the least-disturbed run
on a shared machine). The batched step is timed on 1 thread and, with
``--workers`` > 1, again with its blocks on that many threads (a per-sample loop
cannot use them: its arrays are too small to release the GIL for long); both
ratios are reported, the 1-thread one first.

Part 2, ``mc_vs_pce``: the Taylor–Green amplitude A(t; ν) = exp(−2νt) on
t = linspace(0, 5, 51), ν = 0.01(1 + 0.2ξ), ξ ~ U[−1, 1]. The PCE (Legendre,
order ``--order``, ``--nodes`` Gauss nodes) mean and std are compared with
Monte Carlo estimates (``--mc-samples`` samples, seeds 0..``--mc-seeds``−1):
relative discrepancy = ‖m_PCE − m_MC‖₂ / ‖m_MC‖₂ over the 51 times (and the
same for the std). It reports each seed's value, their mean, median, min and
max, and the CLT value expected from Monte Carlo noise alone
(mean: ‖σ/√N‖₂/‖m‖₂; std: √((κ + 2)/(4N)), κ = −1.2 the excess kurtosis of a
uniform variable, since A is nearly affine in ξ).

Part 3, ``accuracy`` (``--accuracy``): the issue-3 acceptance figures, computed
as in tests/solvers — spectral Burgers vs Cole–Hopf (nx 256, t = 5) and its
observed time order; KdV vs the exact soliton (L = 80, nx 512, t = 2) and its
order; the paper's FD Burgers space and time orders vs Cole–Hopf (t = 1); 2D NS
vs Taylor–Green at t = 5 (relative L2 of u, v, p); the Galilean identity for
Burgers and KdV (max deviation).

All wall times are ``time.perf_counter`` on this machine (state the number of
threads and whether other jobs were running when you quote them).

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/solver_bench.py \
        [--samples 1000] [--loop-samples 1000] [--json results/benchmarks/solvers.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.io import write_json
from pinnpce.pdes import get_case
from pinnpce.solvers import (
    SpectralNS2D,
    SpectralSolver1D,
    UpwindImplicitBurgers,
    monte_carlo_moments,
    taylor_green_amplitude,
)

SPEEDUP_TARGET = 10.0


def _setup(name: str, chunk: int = 128,
           workers: int = 1) -> tuple[Any, np.ndarray, int, int]:
    """(solver, initial state builder input, grid points, steps) of one benchmark entry."""
    blocks = {"chunk": chunk, "workers": workers}
    if name in ("fd_burgers", "fd_burgers_numpy"):
        case = get_case("burgers")
        backend = "numpy" if name == "fd_burgers_numpy" else "auto"
        return UpwindImplicitBurgers(case, 256, 0.02, backend=backend, **blocks), case, 256, 250
    if name == "spectral_burgers":
        case = get_case("burgers")
        return SpectralSolver1D(case, 256, 0.02, **blocks), case, 256, 250
    if name == "spectral_kdv":
        case = get_case("kdv")
        return SpectralSolver1D(case, 256, 0.02, **blocks), case, 256, 100
    if name == "spectral_ns":
        case = get_case("ns")
        return SpectralNS2D(case, 64, 0.1), case, 64 * 64, 50
    raise ValueError(f"unknown solver {name!r}")


def _initial_state(solver: Any, case: Any, nu: np.ndarray) -> np.ndarray:
    """(B, *space) initial state at the case's initial condition (vorticity for NS)."""
    if case.name == "ns":
        X, Y = np.meshgrid(solver.x, solver.y, indexing="ij")
        ic = case.initial_condition(X, Y)
        omega = np.fft.irfft2(solver.vorticity_hat(ic["u"], ic["v"]), s=(solver.n, solver.n))
        return np.broadcast_to(omega, (nu.size, solver.n, solver.n)).copy()
    u0 = case.initial_condition(solver.x[None, :], nu=nu[:, None])["u"]
    return np.broadcast_to(u0, (nu.size, solver.nx)).copy()


def _timed(fn: Callable[[], object], repeats: int = 1) -> float:
    """Minimum wall time of ``repeats`` calls of ``fn``."""
    return _timed_both(fn, repeats)[0]


def _timed_both(fn: Callable[[], object], repeats: int = 1) -> tuple[float, float]:
    """Minimum (wall, process CPU) seconds of ``repeats`` calls of ``fn``. The CPU time is
    the fairer figure on a shared machine for 1-thread work (it excludes waiting)."""
    wall, cpu = np.inf, np.inf
    for _ in range(max(1, repeats)):
        start, start_cpu = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return float(wall), float(cpu)


def throughput(name: str, samples: int, loop_samples: int, seed: int = 0, chunk: int = 128,
               workers: int = 1, repeats: int = 1) -> dict[str, float]:
    """Batched and looped throughput of one solver (module docstring)."""
    solver, case, points, steps = _setup(name, chunk)
    nu = case.parameter.from_standard(np.random.default_rng(seed).uniform(-1, 1, samples))
    state = _initial_state(solver, case, nu)
    solver.step(state, nu, n_steps=1)  # warm the coefficient cache / imports
    n_loop = min(loop_samples, samples)

    def loop() -> None:
        for b in range(n_loop):
            solver.step(state[b:b + 1], nu[b], n_steps=steps)

    batched_seconds, batched_cpu = _timed_both(lambda: solver.step(state, nu, n_steps=steps),
                                               repeats)
    loop_seconds, loop_cpu = _timed_both(loop, repeats)
    batched_rate = samples * points * steps / batched_seconds
    loop_rate = n_loop * points * steps / loop_seconds
    out = {"samples": samples, "loop_samples": n_loop, "grid_points": points, "steps": steps,
           "chunk": chunk, "repeats": repeats,
           "batched_seconds": batched_seconds, "loop_seconds": loop_seconds,
           "batched_rate": batched_rate, "loop_rate": loop_rate,
           "speedup": batched_rate / loop_rate,
           "batched_cpu_seconds": batched_cpu, "loop_cpu_seconds": loop_cpu,
           "speedup_cpu": (loop_cpu / n_loop) / (batched_cpu / samples)}
    if workers > 1 and hasattr(solver, "chunks"):
        threaded, *_ = _setup(name, chunk, workers)
        threaded.step(state, nu, n_steps=1)
        seconds = _timed(lambda: threaded.step(state, nu, n_steps=steps), repeats)
        out.update({"workers": workers, "batched_seconds_threads": seconds,
                    "batched_rate_threads": samples * points * steps / seconds,
                    "speedup_threads": samples * points * steps / seconds / loop_rate})
    return out


def mc_vs_pce(n_samples: int, n_seeds: int, order: int, n_nodes: int,
              chunk: int = 10_000) -> dict[str, Any]:
    """Relative PCE-vs-MC discrepancies of the Taylor–Green amplitude's mean and std."""
    t = np.linspace(0.0, 5.0, 51)
    nu_of = get_case("ns").parameter.from_standard

    def amplitude(xi: np.ndarray) -> np.ndarray:
        return taylor_green_amplitude(t[None, :], nu_of(xi[:, :1]))

    rule = pce.gauss_rule(["legendre"], n=n_nodes)
    pc = pce.project(amplitude(rule.nodes), rule, pce.total_degree(["legendre"], order=order))
    mean_rel, std_rel, seconds = [], [], []
    for seed in range(n_seeds):
        start = time.perf_counter()
        mc = monte_carlo_moments(amplitude, n_samples, seed=seed, chunk=chunk)
        seconds.append(time.perf_counter() - start)
        mean_rel.append(float(np.linalg.norm(pc.mean() - mc.mean) / np.linalg.norm(mc.mean)))
        std_rel.append(float(np.linalg.norm(pc.std() - mc.std) / np.linalg.norm(mc.std)))

    def summary(values: list[float]) -> dict[str, float]:
        arr = np.asarray(values)
        return {"seed0": float(arr[0]), "mean": float(arr.mean()), "median": float(np.median(arr)),
                "min": float(arr.min()), "max": float(arr.max()), "std": float(arr.std(ddof=1))
                if arr.size > 1 else 0.0}

    return {
        "n_samples": n_samples, "n_seeds": n_seeds, "order": order, "n_nodes": n_nodes,
        "mean_rel": summary(mean_rel), "std_rel": summary(std_rel),
        "mean_rel_per_seed": mean_rel, "std_rel_per_seed": std_rel,
        "clt_mean_rel": float(np.linalg.norm(pc.std() / np.sqrt(n_samples))
                              / np.linalg.norm(pc.mean())),
        "clt_std_rel": float(np.sqrt((-1.2 + 2.0) / (4.0 * n_samples))),
        "mc_seconds_per_seed": float(np.median(seconds)),
    }


def _slope(h: np.ndarray, err: list[float]) -> float:
    return float(np.polyfit(np.log(h), np.log(np.asarray(err)), 1)[0])


def accuracy() -> dict[str, Any]:
    """Convergence orders and closed-form errors of the solvers (module docstring, part 3)."""
    from pinnpce.pdes.kdv import periodised_soliton
    from pinnpce.solvers import cole_hopf_solution, fourier_shift, taylor_green_fields

    out: dict[str, Any] = {}
    burgers, nu_b = get_case("burgers"), np.array([0.008, 0.01, 0.012])

    def burgers_err(dt: float) -> float:
        solver = SpectralSolver1D(burgers, 256, dt)
        u0 = cole_hopf_solution(solver.x[None, :], 0.0, nu_b[:, None])
        u = solver.solve(u0, nu_b, np.array([0.0, 5.0]))[:, -1]
        return float(np.abs(u - cole_hopf_solution(solver.x[None, :], 5.0, nu_b[:, None])).max())

    dts = np.array([0.25, 0.125, 0.0625, 0.03125])
    errs = [burgers_err(dt) for dt in dts]
    out["spectral_burgers"] = {"max_err_t5_dt0.01": burgers_err(0.01), "dts": dts.tolist(),
                               "errors": errs, "order": _slope(dts, errs)}
    kdv, nu_k = get_case("kdv", L=80.0), np.array([0.8, 1.0, 1.2])

    def kdv_err(dt: float) -> float:
        solver = SpectralSolver1D(kdv, 512, dt)
        u0 = periodised_soliton(solver.x[None, :], 0.0, 1.0, nu_k[:, None], 40.0, 80.0)
        u = solver.solve(u0, nu_k, np.array([0.0, 2.0]))[:, -1]
        exact = periodised_soliton(solver.x[None, :], 2.0, 1.0, nu_k[:, None], 40.0, 80.0)
        return float(np.abs(u - exact).max())

    dts = np.array([0.1, 0.05, 0.025, 0.0125])
    errs = [kdv_err(dt) for dt in dts]
    out["spectral_kdv"] = {"max_err_t2_dt0.005": kdv_err(0.005), "dts": dts.tolist(),
                           "errors": errs, "order": _slope(dts, errs)}

    def fd_err(nx: int, dt: float) -> float:
        solver = UpwindImplicitBurgers(burgers, nx, dt)
        u0 = cole_hopf_solution(solver.x[None, :], 0.0, nu_b[:, None])
        u = solver.step(u0, nu_b, 0.0, int(round(1.0 / dt)))
        return float(np.abs(u - cole_hopf_solution(solver.x[None, :], 1.0, nu_b[:, None])).max())

    nxs = np.array([200, 400, 800])
    errs_x = [fd_err(int(n), 2e-4) for n in nxs]
    dts = np.array([0.2, 0.1, 0.05])
    errs_t = [fd_err(2**16, float(dt)) for dt in dts]
    out["fd_burgers"] = {"nx": nxs.tolist(), "space_errors": errs_x,
                         "space_order": _slope(4.0 / nxs, errs_x), "dts": dts.tolist(),
                         "time_errors": errs_t, "time_order": _slope(dts, errs_t)}
    ns = get_case("ns")
    solver = SpectralNS2D(ns, 32, 0.01)
    fields = solver.solve(nu_b, np.array([0.0, 5.0]))[:, :, -1]
    X, Y = np.meshgrid(solver.x, solver.y, indexing="ij")
    exact = taylor_green_fields(X, Y, np.exp(-2 * nu_b * 5.0)[:, None, None])
    out["spectral_ns"] = {f"rel_l2_{c}_t5": float(np.max(
        np.linalg.norm((fields[:, i] - exact[i]).reshape(3, -1), axis=1)
        / np.linalg.norm(np.broadcast_to(exact[i], fields[:, i].shape).reshape(3, -1), axis=1)))
        for i, c in enumerate(ns.components)}
    for name, nu, dt, switch, values in (("burgers", 0.01, 0.01, [0.0, 1.0, 2.5, 4.0],
                                          [0.08, -0.05, 0.03, 0.0]),
                                         ("kdv", 1.0, 0.005, [0.0, 0.5, 1.2], [0.05, -0.04, 0.02])):
        case = get_case(name)
        sol = SpectralSolver1D(case, 256, dt)
        u0 = case.initial_condition(sol.x, nu=nu)["u"][None, :]
        t = np.linspace(0.0, case.T, 21)
        breaks = np.asarray(switch)

        def control(tau: float, breaks: np.ndarray = breaks, values: list = values) -> float:
            return float(values[np.searchsorted(breaks, tau + 1e-9, side="right") - 1])

        fine = np.union1d(np.linspace(0.0, case.T, 4001), breaks)
        rate = np.array([control(tau) for tau in fine[:-1]])
        shift = np.concatenate([[0.0], np.cumsum(rate * np.diff(fine))])
        phase = case.galilean_speed * np.concatenate(
            [[0.0], np.cumsum(0.5 * (shift[1:] + shift[:-1]) * np.diff(fine))])
        unforced = sol.solve(u0, nu, t)[0]
        forced = sol.solve(u0, nu, t, forcing=control)[0]
        predicted = np.interp(t, fine, shift)[:, None] + fourier_shift(
            unforced, case.lengths[0], np.interp(t, fine, phase))
        out[f"galilean_{name}_max_dev"] = float(np.abs(forced - predicted).max())
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--loop-samples", type=int, default=1000,
                        help="samples timed in the per-sample loop (rates are per sample)")
    parser.add_argument("--solvers", nargs="*",
                        default=["fd_burgers", "fd_burgers_numpy", "spectral_burgers",
                                 "spectral_kdv", "spectral_ns"])
    parser.add_argument("--ns-samples", type=int, default=100,
                        help="batch size for spectral_ns (64x64 fields; memory)")
    parser.add_argument("--mc-samples", type=int, default=50_000)
    parser.add_argument("--mc-seeds", type=int, default=20)
    parser.add_argument("--order", type=int, default=3)
    parser.add_argument("--nodes", type=int, default=5)
    parser.add_argument("--chunk", type=int, default=128, help="samples per vectorised block")
    parser.add_argument("--workers", type=int, default=2,
                        help="threads for the second batched timing (1: skip it)")
    parser.add_argument("--repeats", type=int, default=3, help="timings keep the minimum")
    parser.add_argument("--skip-mc", action="store_true")
    parser.add_argument("--accuracy", action="store_true", help="also compute part 3")
    parser.add_argument("--json", type=str, default=None, help="write the results here")
    args = parser.parse_args(argv)

    results: dict[str, Any] = {
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpu_count": os.cpu_count(),
                    "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "unset")},
        "throughput": {},
    }
    for name in args.solvers:
        samples = args.ns_samples if name == "spectral_ns" else args.samples
        loop = min(args.loop_samples, samples)
        res = throughput(name, samples, loop, chunk=args.chunk, workers=args.workers,
                         repeats=args.repeats)
        results["throughput"][name] = res
        threads = (f"  | {res['workers']} threads: {res['batched_rate_threads']:.3e}, speedup "
                   f"{res['speedup_threads']:.1f}x" if "workers" in res else "")
        print(f"{name:17s} batched {res['batched_rate']:.3e} pts·steps/s "
              f"({res['samples']} samples, {res['batched_seconds']:.2f} s)  loop "
              f"{res['loop_rate']:.3e} ({res['loop_samples']} samples, "
              f"{res['loop_seconds']:.2f} s)  speedup {res['speedup']:.1f}x (1 thread; "
              f"{res['speedup_cpu']:.1f}x in CPU time)"
              f"{threads}", flush=True)
    results["target_met"] = {name: bool(res["speedup"] >= SPEEDUP_TARGET)
                             for name, res in results["throughput"].items()
                             if name in ("fd_burgers", "fd_burgers_numpy", "spectral_burgers")}
    if not args.skip_mc:
        mc = mc_vs_pce(args.mc_samples, args.mc_seeds, args.order, args.nodes)
        results["mc_vs_pce"] = mc
        print(f"MC vs PCE (TG amplitude, N={mc['n_samples']}, {mc['n_seeds']} seeds): "
              f"mean_rel seed0 {mc['mean_rel']['seed0']:.3e}, median {mc['mean_rel']['median']:.3e}"
              f" [{mc['mean_rel']['min']:.3e}, {mc['mean_rel']['max']:.3e}], CLT "
              f"{mc['clt_mean_rel']:.3e}; std_rel seed0 {mc['std_rel']['seed0']:.3e}, median "
              f"{mc['std_rel']['median']:.3e} [{mc['std_rel']['min']:.3e}, "
              f"{mc['std_rel']['max']:.3e}], CLT {mc['clt_std_rel']:.3e}", flush=True)
    if args.accuracy:
        results["accuracy"] = accuracy()
        for key, value in results["accuracy"].items():
            print(f"{key}: {value}", flush=True)
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        write_json(args.json, results)
    return results


if __name__ == "__main__":
    main()
