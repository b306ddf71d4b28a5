"""Cost of one update of the learning loop's numerical core (ξ posterior, posterior maps),
per plant.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/learning_bench.py [--updates 100]
        [--plants 4] [--orders 2 3] [--outputs 1 16 256] [--grid-points 256]

For each (P, n_y): ``--plants`` plants with true ξ spread over [−0.9, 0.9], each fed
``--updates`` measurements y_k = A_kᵀψ(ξ) + e (σ_y = 1 % of the outputs' RMS) from the
prior U[−1, 1]; the model coefficients A_k (N_P, n_y) are a synthetic PINN-PCE-like
expansion (coefficients decaying like 0.3^k, changing with k). Timed per update, wall
clock (time.perf_counter), one process, one thread:

* ``bayes``: :func:`~pinnpce.smpc.estimation.xi_posterior.update_posterior` (likelihood statistics,
  adaptive grid, Stieltjes, Gauss rule and basis of the posterior) — the issue's "Bayesian
  update itself" (target <= 2 ms median for N_s = 5, P = 2-3, a few hundred grid points,
  n_y up to 256);
* ``reproject``: node values of a 256-point state at the new nodes and its posterior PCE
  (:func:`~pinnpce.smpc.prediction.reprojection.reproject`);
* ``quantile_rule``: the posterior's stratified rule for the ``pce`` back-off
  (:func:`~pinnpce.smpc.control.chance_quantile.quantile_rule`, 4096 points);
* ``backoff_pce`` / ``backoff_gaussian``:
  :func:`~pinnpce.smpc.control.chance_quantile.chance_backoff`
  for N = 20 steps × q = 4 rows under the posterior: the rows are the re-projected
  state's coefficients at 4 grid points, the steps perturb them;
* ``backoff_prior_kdv``: the same count of rows under the prior U[−1, 1] with 22 % of them
  non-monotone in ξ (the share measured on the KdV exact fields under the prior; the
  Burgers and Navier–Stokes rows were all monotone), the worst case before learning.

Prints median / 90th percentile / max in ms per item, the final posterior std over the
prior std, and the fallbacks. Timings on a shared machine are noisy: the load average
(os.getloadavg) is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from pinnpce import pce
from pinnpce.smpc.control.chance_quantile import chance_backoff, quantile_rule
from pinnpce.smpc.estimation.xi_posterior import (
    PosteriorSettings,
    prior_posterior,
    update_posterior,
)
from pinnpce.smpc.prediction.reprojection import reproject

LEGENDRE = pce.get_family("legendre")


def synthetic_model(order: int, n_y: int, n_steps: int, rng: np.random.Generator) -> np.ndarray:
    """A_k (n_steps, P + 1, n_y): PCE coefficients of the outputs, decaying like 0.3^degree."""
    x = np.linspace(0, 2 * np.pi, n_y, endpoint=False)
    t = np.arange(n_steps)[:, None, None] * 0.05
    degree = np.arange(order + 1)[None, :, None]
    phase = rng.uniform(0, 2 * np.pi, size=(1, order + 1, 1))
    return 0.3**degree * np.sin(x[None, None, :] * (degree + 1) + phase - t)


def timed(function, *args):
    start = time.perf_counter()
    out = function(*args)
    return out, time.perf_counter() - start


def summary(seconds: list[float]) -> str:
    ms = 1e3 * np.asarray(seconds)
    return f"median {np.median(ms):7.3f}  p90 {np.percentile(ms, 90):7.3f}  max {ms.max():7.3f} ms"


def run(order: int, n_y: int, args: argparse.Namespace) -> None:
    rng = np.random.default_rng(order * 1000 + n_y)
    basis = pce.total_degree(["legendre"], order)
    timings: dict[str, list[float]] = {k: [] for k in (
        "bayes", "reproject", "quantile_rule", "backoff_pce", "backoff_gaussian",
        "backoff_prior_kdv")}
    ratios, fallbacks = [], 0
    state_coefficients = rng.normal(size=(order + 1, 256)) * 0.3 ** np.arange(order + 1)[:, None]
    steps = 1.0 + 0.05 * rng.standard_normal((20, 1, 4))
    prior_rule = quantile_rule("legendre", basis)
    prior_rows = np.zeros((20, order, 4))
    prior_rows[:, 0, :] = rng.choice([-1.0, 1.0], size=(20, 4))       # monotone rows
    prior_rows[:, 1, :] = 0.1 * rng.standard_normal((20, 4))
    prior_rows.reshape(80, order)[rng.choice(80, 18, replace=False), 1] = 2.0  # 22 % not
    for xi_true in np.linspace(-0.9, 0.9, args.plants):
        model = synthetic_model(order, n_y, args.updates, rng)
        psi = LEGENDRE.evaluate(np.array([xi_true]), order)[0]
        outputs = np.einsum("a,kay->ky", psi, model)
        noise = 0.01 * float(np.sqrt(np.mean(outputs**2)))
        post = prior_posterior(PosteriorSettings(noise_std=noise, n_nodes=5, order=order,
                                                 grid_points=args.grid_points))
        prior_std = post.std
        for k in range(args.updates):
            y = outputs[k] + noise * rng.standard_normal(n_y)
            post, dt = timed(update_posterior, post, y, model[k])
            timings["bayes"].append(dt)
            (_, projected), dt = timed(reproject, state_coefficients, basis, post.rule,
                                       post.basis)
            timings["reproject"].append(dt)
            rule, dt = timed(quantile_rule, post, post.basis)
            timings["quantile_rule"].append(dt)
            rows = projected.coefficients[1:, ::64][None] * steps              # (20, n_dev, 4)
            _, dt = timed(chance_backoff, "pce", 0.1, rows, rule)
            timings["backoff_pce"].append(dt)
            _, dt = timed(chance_backoff, "gaussian", 0.1, rows)
            timings["backoff_gaussian"].append(dt)
            _, dt = timed(chance_backoff, "pce", 0.1, prior_rows, prior_rule)
            timings["backoff_prior_kdv"].append(dt)
        ratios.append(post.std / prior_std)
        fallbacks += post.n_fallbacks
    print(f"P={order} n_y={n_y:3d} N_s=5 G={args.grid_points}: "
          f"{args.plants} plants x {args.updates} updates; posterior std / prior std at the "
          f"end: max {max(ratios):.2e}; fallbacks {fallbacks}")
    for name, seconds in timings.items():
        print(f"    {name:17s} {summary(seconds)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=100)
    parser.add_argument("--plants", type=int, default=4)
    parser.add_argument("--orders", type=int, nargs="+", default=[2, 3])
    parser.add_argument("--outputs", type=int, nargs="+", default=[1, 16, 256])
    parser.add_argument("--grid-points", type=int, default=256)
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}")
    for order in args.orders:
        for n_y in args.outputs:
            run(order, n_y, args)
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
