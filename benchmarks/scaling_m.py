"""The M-scaling study: tensor Gauss against Smolyak sparse grids for M = 1, 2, 3, 4, 6.

Case: Burgers with the Cole-Hopf potential theta = a + e^{-pi^2 nu (t-5)} cos(pi x) +
sum_k b_k e^{-k^2 pi^2 nu t} cos(k pi x) (pinnpce.pdes.burgers: exact for every parameter
value), the uncertain parameters in the order nu ~ U[0.008, 0.012], a ~ U[2.3, 2.9],
b_2..b_5 ~ U[-0.1, 0.1] (M = 1: nu alone, a = 2.6), so the reference stays the closed form.
For each M, with the total-degree basis of order P (N_P = C(M + P, P)):

* one PINN (x, t, xi_1..xi_M), quick size, trained over the whole support of xi (node_fraction
  0, so it favours neither rule); ``train_s``: its wall time;
* the tensor Gauss rule of P + 1 points per dimension (N_s = (P + 1)^M, exact to degree 2P + 1
  per variable) and the Smolyak rule of level P + 1 (growth slow, nested Gauss-Patterson,
  exact to total degree 2P + 1 >= 2P: the projection of order P is exact for a polynomial of
  degree P): ``N_s`` each; ``project_s``: PINN evaluation at the nodes on the output grid
  plus the projection (eq. projection);
* PCE mean / std errors: max over t in {1, 3, 5} of ||m_hat(t) - m(t)||_L2(Omega) / ||m(t)||,
  m the closed form's Monte Carlo moments (``--mc-samples`` draws), for the PINN-PCE
  (``pinn_*``) and for the closed form projected on the same rule (``exact_*``: the rule's own
  error, no PINN); ``mc_mean_noise`` (the CLT size of the MC mean) and ``mc_std_noise`` (the
  spread of the std over 5 sub-batches / sqrt 5) are the floors below which an error is noise;
* the break-even M: the smallest M whose Smolyak rule has fewer nodes than the tensor rule while
  its PINN-PCE and closed-form PCE errors are within 1.1 x the tensor rule's or within
  2 x the Monte Carlo floor.

* the online SMPC update (:mod:`update_time_m`, the smpc stage's measured loop of
  ``UPDATE_PLANTS`` seeded true plants on the tensor rule's PINN-PCE fields, the quick config's
  Burgers ``smpc`` section over ``UPDATE_STEPS`` steps, sigma_m = ``UPDATE_SIGMA_M``): the median
  CPU time per update, ``update_ms_learning`` with the online learning of xi (M = 1: the 1-D
  posterior; M = 2: the tensor-grid posterior) and ``update_ms_no_learning`` without it (the
  M-dimensional PCE moments of the N_s node states, the state estimate and the solve). The
  smpc stage refuses to learn M > 2 parameters (its posterior is a tensor grid, M <= 2), so at
  M = 3, 4, 6 only the update without learning is measured (``update_ms_learning`` None).

Outputs: ``--json`` (every number), ``--table`` (Markdown), ``--figure`` (pdf and png).

Usage::

    OMP_NUM_THREADS=1 taskset -c 0 .venv/bin/python benchmarks/scaling_m.py \\
        --json results/benchmarks/scaling_m.json --table results/tables/scaling_m.md \\
        --figure results/figures/fig_scaling_m
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from math import comb
from pathlib import Path
from typing import Any

import numpy as np
import torch
from update_time_m import cpu_clock, quick_smpc_section, update_seconds

from pinnpce import pce
from pinnpce.analysis.multi_validation import xi_sampler
from pinnpce.io import atomic_output, write_json
from pinnpce.pdes import get_case, output_grid
from pinnpce.pdes.base import parameter_values, uncertain_parameters
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.surrogate import ParametricSurrogate
from pinnpce.pinn.training import train
from pinnpce.pinn.xi_rules import pce_basis, quadrature_rule
from pinnpce.smpc.estimation.xi_posterior_nd import MAX_DIMENSION
from pinnpce.solvers import monte_carlo_moments, reference_solution, resolve_settings

M_VALUES = (1, 2, 3, 4, 6)
REPORT_TIMES = (1.0, 3.0, 5.0)
#: nu, a, then the mode amplitudes, in xi order (M = 1: nu alone).
RANGES = (("nu_range", (0.008, 0.012)), ("a_range", (2.3, 2.9)), ("b2_range", (-0.1, 0.1)),
          ("b3_range", (-0.1, 0.1)), ("b4_range", (-0.1, 0.1)), ("b5_range", (-0.1, 0.1)))
#: The quick PINN (config/quick.yaml's Burgers network, soft initial condition).
PINN = {"hidden": [32, 32], "fourier_modes": 8, "ic": "soft", "n_interior": 1000, "n_ic": 60,
        "n_bc": 20, "batch_interior": 512, "batch_ic": 128, "lr": 3.0e-3, "lm_steps": 0,
        "lbfgs_batch": 4096, "node_fraction": 0.0, "dtype": "float32"}
#: The online update's loop: steps (dt = 0.1 of the output grid), true plants, sigma_m (the
#: quick Burgers PINN's measured value, for every M alike).
UPDATE_STEPS, UPDATE_PLANTS, UPDATE_SIGMA_M = 40, 8, 0.06


def case_for(m: int) -> Any:
    """The Burgers case with the first m parameters of RANGES uncertain (a = 2.6 if m = 1)."""
    pde: dict[str, Any] = {key: list(value) for key, value in RANGES[:m]}
    return get_case("burgers", **pde, **({} if m > 1 else {"a": 2.6})), pde


def rules(case: Any, order: int) -> dict[str, pce.QuadratureRule]:
    """The two rules of the module docstring, ``nodes (N_s, M)``."""
    return {"tensor": quadrature_rule(case, {"n_nodes": order + 1}),
            "smolyak": quadrature_rule(case, {"rule": "smolyak", "level": order + 1,
                                              "growth": "slow", "univariate": "patterson"})}


def closed_form(case: Any, grid: dict[str, np.ndarray], settings: Any):  # noqa: ANN201
    """``xi (b, M) -> (b, 1, nt, nx)`` the closed form on ``grid``."""
    parameters = uncertain_parameters(case)

    def model(xi: np.ndarray) -> np.ndarray:
        first, extra = parameter_values(parameters, np.asarray(xi).reshape(len(xi), -1))
        return np.asarray(reference_solution(case, first, grid, settings, extra=extra))

    return model


def online_update(case: Any, grid: dict[str, np.ndarray], rule: pce.QuadratureRule,
                  basis: pce.Basis, node_fields: np.ndarray) -> dict[str, float | None]:
    """Median CPU ms per SMPC update with and without learning (module docstring) on the
    PINN-PCE fields ``node_fields (N_s, 1, nt, nx)`` at ``rule`` (``nodes (N_s, M)``)."""
    datasets = {**grid, "nodes": rule.nodes, "weights": rule.weights,
                "multi_indices": basis.multi_indices, "node_fields": node_fields}
    section = quick_smpc_section("burgers", {"n_steps": UPDATE_STEPS, "n_true": UPDATE_PLANTS})
    out: dict[str, float | None] = {"update_ms_learning": None}
    with cpu_clock():
        for learning in (False, True) if rule.nodes.shape[1] <= MAX_DIMENSION else (False,):
            seconds = update_seconds(case, datasets, section, learning, UPDATE_SIGMA_M)
            out[f"update_ms_{'learning' if learning else 'no_learning'}"] = \
                1e3 * float(np.median(seconds))
    return out


def rel_error_max(estimate: np.ndarray, truth: np.ndarray) -> float:
    """max over times of ||estimate(t) - truth(t)||_2 / ||truth(t)||_2; ``(1, n_t, nx)`` each."""
    diff = np.sqrt(np.sum((estimate - truth) ** 2, axis=(0, 2)))
    return float(np.max(diff / np.sqrt(np.sum(truth**2, axis=(0, 2)))))


def monte_carlo_truth(model: Any, families: list[str], n: int, seed: int) -> dict[str, Any]:
    """Mean, std ``(1, n_t, nx)`` of the closed form by MC and the noise floors of both."""
    runs = [monte_carlo_moments(model, n // 5, seed + k, 2000, family=xi_sampler(families),
                                dim=len(families)) for k in range(5)]
    mean = np.mean([r.mean for r in runs], axis=0)
    std = np.sqrt(np.mean([r.var for r in runs], axis=0) + np.var([r.mean for r in runs], 0))
    spread = [rel_error_max(np.sqrt(r.var), std) for r in runs]
    return {"mean": mean, "std": std,
            "mean_noise": float(np.linalg.norm(std) / np.sqrt(n) / np.linalg.norm(mean)),
            # a sub-batch deviates from the pooled std by ~sigma_5 sqrt(4/5); the pooled error
            # is ~sigma_5 / sqrt(5), i.e. rms(spread) / 2
            "std_noise": float(np.sqrt(np.mean(np.square(spread))) / 2.0)}


def study_one(m: int, order: int, steps: int, lbfgs_steps: int, mc_samples: int,
              seed: int) -> dict[str, Any]:
    """Every number of the module docstring for one M."""
    case, pde = case_for(m)
    families = [p.pce_family for p in uncertain_parameters(case)]
    basis = pce_basis(case, {"order": order})
    grid = output_grid(case, {"nx": 64, "nt": 51})
    report = np.array([int(np.argmin(np.abs(grid["t"] - t))) for t in REPORT_TIMES])
    settings = resolve_settings(case, {"method": "closed_form", "nx": 512, "dt": 5e-3,
                                       "scheme": "etdrk4", "chunk": 64,
                                       "picard_iterations": 1})
    exact = closed_form(case, grid, settings)
    report_grid = {**grid, "t": grid["t"][report]}
    truth = monte_carlo_truth(closed_form(case, report_grid, settings), families, mc_samples,
                              seed + 1000)
    the_rules = rules(case, order)
    cfg = pinn_config_from_params({**PINN, "steps": steps, "lbfgs_steps": lbfgs_steps})
    start = time.perf_counter()
    result = train(case, cfg, the_rules["tensor"].nodes, seed=seed, device="cpu",
                   progress=False)
    row: dict[str, Any] = {"M": m, "P": order, "N_P": len(basis), "train_s":
                           time.perf_counter() - start, **{f"mc_{k}": truth[k] for k in
                                                            ("mean_noise", "std_noise")}}
    surrogate = ParametricSurrogate(result.model, case, pde)
    for name, rule in the_rules.items():
        start = time.perf_counter()
        node_fields = surrogate.evaluate(grid, rule.nodes)
        pinn_pc = pce.project(node_fields, rule, basis)
        row[f"{name}_project_s"] = time.perf_counter() - start
        if name == "tensor":
            row.update(online_update(case, grid, rule, basis, node_fields))
        exact_pc = pce.project(exact(rule.nodes), rule, basis)
        row[f"{name}_N_s"] = int(rule.n_nodes)
        for label, pc in (("pinn", pinn_pc), ("exact", exact_pc)):
            row[f"{name}_{label}_mean_err"] = rel_error_max(pc.mean()[:, report], truth["mean"])
            row[f"{name}_{label}_std_err"] = rel_error_max(pc.std()[:, report], truth["std"])
    if row["N_P"] != comb(m + order, order):
        raise RuntimeError(f"N_P = {row['N_P']} is not C(M + P, P) = {comb(m + order, order)}")
    return row


def sparse_pays(row: dict[str, Any]) -> bool:
    """Fewer Smolyak nodes and errors within 1.1 x the tensor rule's or 2 x the MC floor."""
    if row["smolyak_N_s"] >= row["tensor_N_s"]:
        return False
    for what in ("pinn_mean", "pinn_std", "exact_mean", "exact_std"):
        floor = 2.0 * row["mc_mean_noise" if what.endswith("mean") else "mc_std_noise"]
        if row[f"smolyak_{what}_err"] > max(1.1 * row[f"tensor_{what}_err"], floor):
            return False
    return True


def break_even(rows: list[dict[str, Any]]) -> int | None:
    """The smallest M from which on the sparse grid pays at every larger M studied."""
    found = None
    for row in reversed(rows):
        if not sparse_pays(row):
            break
        found = row["M"]
    return found


def update_cell(row: dict[str, Any]) -> str:
    """The online-update cell: ``on / off`` ms, ``refused / off`` where M > 2 (no learning)."""
    learning = row["update_ms_learning"]
    on = "refused (M > 2)" if learning is None else f"{learning:.2f}"
    return f"{on} / {row['update_ms_no_learning']:.2f}"


def table(rows: list[dict[str, Any]], command: str, load: str) -> str:
    """The Markdown table of the study (every number from ``rows``)."""
    head = ("| M | N_P | N_s tensor | N_s Smolyak | train s | project s tensor | project s "
            "Smolyak | PINN-PCE mean err T / S | PINN-PCE std err T / S | closed-form PCE mean "
            "err T / S | closed-form PCE std err T / S | MC floor mean / std | online update ms, "
            "learning on / off |")
    lines = [head, "|" + "---|" * 13]
    for r in rows:
        def pair(k: str, r: dict[str, Any] = r) -> str:
            return f"{r['tensor_' + k]:.2e} / {r['smolyak_' + k]:.2e}"

        lines.append(
            f"| {r['M']} | {r['N_P']} | {r['tensor_N_s']} | {r['smolyak_N_s']} | "
            f"{r['train_s']:.1f} | {r['tensor_project_s']:.3f} | {r['smolyak_project_s']:.3f} "
            f"| {pair('pinn_mean_err')} | {pair('pinn_std_err')} | {pair('exact_mean_err')} | "
            f"{pair('exact_std_err')} | {r['mc_mean_noise']:.1e} / {r['mc_std_noise']:.1e} | "
            f"{update_cell(r)} |")
    m = break_even(rows)
    answer = (f"The Smolyak rule pays from M = {m} on: from there it needs fewer PINN evaluations "
              "than the tensor Gauss rule at the same PCE accuracy." if m is not None else
              "The Smolyak rule does not pay at any M studied.")
    return "\n".join([
        "# Scaling in M (tensor Gauss vs Smolyak sparse grid)", "",
        f"Produced by `{command}` ({load}); errors: max over t = 1, 3, 5 of the relative L2 "
        "error over x against the closed form's Monte Carlo moments; T = tensor, S = Smolyak. "
        f"Online update: median CPU ms per SMPC update of the measured loop ({UPDATE_PLANTS} "
        f"true plants, {UPDATE_STEPS} steps of the quick Burgers smpc section, one thread) on "
        "the tensor rule's PINN-PCE fields, with the online learning of xi (on) and without it "
        "(off: the M-dimensional PCE moments, state estimate and solve); the smpc stage learns "
        "at most M = 2 parameters (its tensor-grid posterior), so M > 2 has the update without "
        "learning only.",
        "", *lines, "", f"**Answer.** {answer}", ""])


def figure(rows: list[dict[str, Any]], stem: Path) -> list[Path]:
    """fig_scaling_m: (a) N_s of both rules and N_P against M, (b) the PCE std errors, (c) the
    online update time with learning (M <= 2) and without."""
    from pinnpce.plotting.common import new_figure, save_figure

    m = [r["M"] for r in rows]
    fig, (left, right, timing) = new_figure(13.5, 3.6, ncols=3)
    left.semilogy(m, [r["tensor_N_s"] for r in rows], "o-", label="N_s tensor Gauss")
    left.semilogy(m, [r["smolyak_N_s"] for r in rows], "s-", label="N_s Smolyak (Patterson)")
    left.semilogy(m, [r["N_P"] for r in rows], "k:", label="N_P = C(M+P, P)")
    left.set(xlabel="M", ylabel="count", title="(a) PINN evaluations and basis size")
    for rule, marker in (("tensor", "o"), ("smolyak", "s")):
        right.semilogy(m, [r[f"{rule}_pinn_std_err"] for r in rows], marker + "-",
                       label=f"PINN-PCE std, {rule}")
        right.semilogy(m, [r[f"{rule}_exact_std_err"] for r in rows], marker + "--",
                       mfc="none", label=f"closed-form PCE std, {rule}")
    right.semilogy(m, [r["mc_std_noise"] for r in rows], "k:", label="MC floor (std)")
    right.set(xlabel="M", ylabel="max_t rel. L2 error", title="(b) PCE std error vs MC")
    learned = [r for r in rows if r["update_ms_learning"] is not None]
    timing.semilogy([r["M"] for r in learned], [r["update_ms_learning"] for r in learned], "o-",
                    label="learning xi (smpc stage: M <= 2)")
    timing.semilogy(m, [r["update_ms_no_learning"] for r in rows], "s--",
                    label="without learning")
    timing.set(xlabel="M", ylabel="median CPU ms per update", title="(c) online SMPC update")
    for ax in (left, right, timing):
        ax.legend(fontsize=7)
    return save_figure(fig, [stem.with_suffix(".pdf"), stem.with_suffix(".png")])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--m", type=int, nargs="+", default=list(M_VALUES))
    parser.add_argument("--order", type=int, default=3)
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--lbfgs-steps", type=int, default=300)
    parser.add_argument("--mc-samples", type=int, default=50000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=Path("results/benchmarks/scaling_m.json"))
    parser.add_argument("--table", type=Path, default=Path("results/tables/scaling_m.md"))
    parser.add_argument("--figure", type=Path, default=Path("results/figures/fig_scaling_m"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for m in args.m:
        rows.append(study_one(m, args.order, args.steps, args.lbfgs_steps, args.mc_samples,
                              args.seed))
        print({k: (round(v, 6) if isinstance(v, float) else v) for k, v in rows[-1].items()},
              flush=True)
    load = f"load average {os.getloadavg()[0]:.1f} at the end, {platform.node()}"
    command = ("OMP_NUM_THREADS=1 python benchmarks/scaling_m.py --m "
               f"{' '.join(map(str, args.m))} --order {args.order} --steps {args.steps} "
               f"--lbfgs-steps {args.lbfgs_steps} --mc-samples {args.mc_samples}")
    write_json(args.json, {"rows": rows, "break_even_M": break_even(rows), "command": command,
                           "load": load, "online_update": (
                               "median CPU ms per SMPC update, update_ms_learning (None: the "
                               "smpc stage does not learn M > 2) and update_ms_no_learning")})
    with atomic_output(args.table) as tmp:
        tmp.write_text(table(rows, command, load))
    figure(rows, args.figure)
    print(table(rows, command, load))


if __name__ == "__main__":
    main()
