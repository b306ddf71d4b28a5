"""Figures of the PINN optimiser comparison from ``pinn_optimizer_bench.py`` results.

* ``<out>/time_to_accuracy_<case>_<label>.png``:
  :func:`pinnpce.plotting.training.fig_time_to_accuracy`
  of run ``label`` (its phases marked) with run ``--compare`` (default ``today``, the
  Adam + L-BFGS optimiser) beside it; the runs' logs are written as ``train_log``
  artifacts ``<out>/<case>_<label>_train_log.h5`` first. The x axis is the training CPU
  time (one thread; the wall time of a loaded machine is not comparable between runs), so
  the comparison run must have been made with a log that has ``val_cpu_seconds``.
* ``<out>/decay_<case>.png``: ‖ĉ_k‖_{L²(D)} by degree k (N_s = 15) of each given run and of
  the exact solution, with the targets of the PINN-optimizer study (3× band around the exact norms
  for k ≤ 6, the paper's ‖ĉ_10‖ in our normalisation).

Usage::

    .venv/bin/python benchmarks/plot_pinn_optimizers.py --case burgers --labels today lm
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pinnpce.io import write_artifact  # noqa: E402
from pinnpce.plotting.training import fig_time_to_accuracy  # noqa: E402

#: The paper's ‖ĉ_10‖ (1.9e-6) in our normalisation (its ‖ĉ_0‖ = 2.4e-1 is ours × 1.44).
PAPER_C10_OURS = 1.9e-6 * 0.167 / 0.24


def write_log(results: Path, case: str, label: str) -> Path:
    """The run's training log as a ``train_log`` artifact (for the figure function)."""
    report = json.loads((results / f"{case}_{label}.json").read_text())
    log = {k: np.asarray(v, dtype=np.float64) for k, v in report["log"].items()}
    path = results / f"{case}_{label}_train_log.h5"
    labels = ["AdamW", "LM", "L-BFGS"] if "val_phase" in log else ["AdamW + L-BFGS"]
    write_artifact(path, "train_log", log,
                   attrs={"train_seconds": report["train_seconds"],
                          "train_cpu_seconds": report["train_cpu_seconds"],
                          "phases": ["first_order", "lm", "lbfgs"], "phase_labels": labels},
                   provenance={"config": {"pinn": report["pinn"]}, "seed": 0})
    return path


def decay_figure(results: Path, case: str, labels: list[str], out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6.0, 4.0), layout="constrained")
    exact = None
    for label in labels:
        report = json.loads((results / f"{case}_{label}.json").read_text())
        norms = np.asarray(report["decay_pinn"])
        exact = np.asarray(report["decay_reference"])
        ax.semilogy(np.arange(len(norms)) + 1, norms, "o-", ms=3, label=f"PINN {label}")
    if exact is not None:
        k = np.arange(len(exact)) + 1
        ax.semilogy(k, exact, "k--", lw=1.2, label="exact (Cole–Hopf)")
        ax.fill_between(k[:7], exact[:7] / 3, exact[:7] * 3, color="0.85",
                        label="target: within 3× of exact, |α| ≤ 6")
        ax.plot([11], [PAPER_C10_OURS], "r*", ms=9, label="paper's ‖c_10‖ (our normalisation)")
    ax.set_xlabel("|α| + 1")
    ax.set_ylabel("‖ĉ_α‖ in L²(D), N_s = 15")
    ax.set_xscale("log")
    ax.set_title(f"{case}: PCE coefficient decay, PINN vs exact")
    ax.legend(fontsize=7, frameon=False)
    path = out / f"decay_{case}.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--case", required=True)
    parser.add_argument("--labels", nargs="+", required=True)
    parser.add_argument("--compare", default="today")
    parser.add_argument("--results", type=Path,
                        default=Path("benchmarks/results/pinn_optimizers"))
    args = parser.parse_args()
    other = write_log(args.results, args.case, args.compare)
    for label in args.labels:
        if label == args.compare:
            continue
        run = write_log(args.results, args.case, label)
        fig_time_to_accuracy(run, [args.results / f"time_to_accuracy_{args.case}_{label}.png"],
                             case=args.case, comparison=other, comparison_label=args.compare,
                             clock="cpu")
    if args.case == "burgers":
        print(decay_figure(args.results, args.case, [args.compare, *args.labels],
                           args.results))


if __name__ == "__main__":
    main()
