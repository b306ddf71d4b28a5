"""fig:pce_decay: the PCE coefficient norms ‖ĉ_α‖_{L²(D)} against |α|+1, log–log.

Input: the ``decay`` artifact (``decay.h5``): ``degree (K,)``, ``pinn_norms (K,)``,
``reference_norms (K,)``; attrs ``r_fit`` (algebraic rate of the PINN norms on
the tail) and, if present, ``fit_min_degree`` (default 2, the paper's tail
|α| ≥ 2), ``r_fit_constant`` (C of ‖c‖ ≈ C(|α|+1)^{-r}), ``reference_r_fit``
(shown in the legend) and ``noise_floor_degree`` (first degree where the PINN norm
leaves the reference's, marked dotted when within the degrees drawn).
Where the constant is not stored, the line is placed by least squares of
log ‖ĉ‖ + r log(|α|+1) on the tail with the stored slope (drawing only; r_fit
itself is never refitted here).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.io import Artifact
from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    REFERENCE_COLOR,
    SECONDARY_COLOR,
    PathLike,
    load,
    new_figure,
    save_figure,
)

__all__ = ["DECAY_REQUIRED", "draw_decay", "fig_pce_decay"]

DECAY_REQUIRED = ("degree", "pinn_norms", "reference_norms")


def _tail_line(degree: np.ndarray, norms: np.ndarray, rate: float, min_degree: int,
               constant: float | None) -> tuple[np.ndarray, np.ndarray]:
    tail = (degree >= min_degree) & np.isfinite(norms) & (norms > 0)
    k = degree[tail].astype(np.float64)
    if constant is None:
        constant = float(np.exp(np.mean(np.log(norms[tail]) + rate * np.log(k + 1.0))))
    return k + 1.0, constant * (k + 1.0) ** (-rate)


def draw_decay(ax: Any, decay: Artifact, order: int | None = None) -> None:
    """Draw the decay of ``decay`` on ``ax`` (log–log vs |α|+1); a dashed vertical line at
    |α|+1 = order+1 when ``order`` is given (the operational P)."""
    degree = np.asarray(decay["degree"], dtype=np.int64)
    pinn, reference = decay["pinn_norms"], decay["reference_norms"]
    abscissa = degree + 1.0
    reference_rate = decay.attrs.get("reference_r_fit")
    ax.loglog(abscissa, reference, "s", mfc="none", color=REFERENCE_COLOR, ms=5,
              label="reference (high-fidelity solver)"
              + (f", r_fit = {float(reference_rate):.3g}" if reference_rate is not None
                 and np.isfinite(float(reference_rate)) else ""))
    ax.loglog(abscissa, pinn, "o-", color=PRIMARY_COLOR, ms=4, lw=1.0, label="PINN")
    if "r_fit" in decay.attrs and "fit_min_degree" in decay.attrs \
            and np.isfinite(float(decay.attrs["r_fit"])):
        rate = float(decay.attrs["r_fit"])
        min_degree = int(decay.attrs["fit_min_degree"])
        constant = decay.attrs.get("r_fit_constant")
        if np.count_nonzero((degree >= min_degree) & (pinn > 0)) >= 1:
            xs, ys = _tail_line(degree, pinn, rate, min_degree,
                                None if constant is None else float(constant))
            ax.loglog(xs, ys, "--", color=SECONDARY_COLOR, lw=1.4,
                      label=f"tail fit |α| ≥ {min_degree}: r_fit = {rate:.3g}")
    if order is not None:
        ax.axvline(order + 1, color="0.4", ls="--", lw=1.0, label=f"operational P = {order}")
    floor = decay.attrs.get("noise_floor_degree")
    if floor is not None and int(floor) <= int(degree.max()):
        ax.axvline(int(floor) + 1, color=SECONDARY_COLOR, ls=":", lw=1.0,
                   label=f"PINN error floor from |α| = {int(floor)}")
    ax.set_xlabel("|α| + 1")
    ax.set_ylabel("‖ĉ_α‖, L²(D) norm")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    ax.legend(frameon=False, fontsize=7)


def fig_pce_decay(decay: PathLike, out: Sequence[PathLike], order: int | None = None,
                  title: str = "Burgers: PCE coefficient decay") -> list[Path]:
    """fig:pce_decay: ‖ĉ_α‖ vs |α|+1 (log–log), PINN and reference, fitted tail line with
    r_fit in the legend."""
    artifact = load(decay, "decay", DECAY_REQUIRED)
    fig, ax = new_figure(5.6, 4.0)
    draw_decay(ax, artifact, order=order)
    n_nodes = artifact.attrs.get("n_nodes")
    ax.set_title(title + (f" (N_s = {n_nodes} Gauss nodes)" if n_nodes is not None else ""))
    return save_figure(fig, out)
