"""fig_speedup_vs_samples_<case>: Monte Carlo SMPC cost against its number of samples.

Both controllers solve the same problem on the same machine (DESIGN.md, honest
baselines). Inputs:

* ``mc_smpc`` (``results/<case>/baseline/mc_smpc.h5``): ``n_samples (k,)`` and
  ``solve_ms_median (k,)``, the median wall time of one receding-horizon solve of
  the Monte Carlo SMPC with that many samples (without a sweep: the attributes
  ``n_samples`` and ``solve_ms_median``);
* ``closed_loop`` (``results/<case>/smpc/closed_loop.h5``): the PINN-PCE SMPC
  median solve time, attribute ``solve_ms_median`` or the median of the per-step
  dataset ``solve_seconds`` × 1000.

Left: both solve times against N (log–log), the PINN-PCE one flat (it does not
sample). Right: the online speedup = MC median / PINN-PCE median against N.
Points flagged in the optional boolean dataset ``extrapolated (k,)`` are drawn
hollow and labelled as extrapolated.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinnpce.io import Artifact
from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    SECONDARY_COLOR,
    PathLike,
    load,
    new_figure,
    save_figure,
    scalar_attr,
    unavailable,
)

__all__ = ["fig_speedup_vs_samples", "pinn_pce_solve_ms"]


def pinn_pce_solve_ms(closed_loop: Artifact) -> float | None:
    """Median solve time of the PINN-PCE SMPC, ms (attribute, else per-step seconds)."""
    value = scalar_attr(closed_loop, "solve_ms_median")
    if value is None and "solve_seconds" in closed_loop.datasets:
        seconds = np.asarray(closed_loop["solve_seconds"], dtype=np.float64).reshape(-1)
        seconds = seconds[np.isfinite(seconds)]
        value = float(np.median(seconds) * 1e3) if seconds.size else None
    return value


def fig_speedup_vs_samples(mc_smpc: PathLike, closed_loop: PathLike, out: Sequence[PathLike],
                           case: str) -> list[Path]:
    """Solve times vs Monte Carlo sample count and the online speedup (module docstring)."""
    mc = load(mc_smpc, "mc_smpc")
    loop = load(closed_loop, "closed_loop")
    fig, (ax_time, ax_speed) = new_figure(9.0, 3.8, ncols=2)
    fig.suptitle(f"{case}: Monte Carlo SMPC vs PINN-PCE SMPC, same problem and machine")
    if "n_samples" in mc.datasets and "solve_ms_median" in mc.datasets:
        samples = np.asarray(mc["n_samples"], dtype=np.float64).reshape(-1)
        mc_ms = np.asarray(mc["solve_ms_median"], dtype=np.float64).reshape(-1)
    else:
        n, ms = scalar_attr(mc, "n_samples"), scalar_attr(mc, "solve_ms_median")
        samples = np.array([] if n is None or ms is None else [n])
        mc_ms = np.array([] if n is None or ms is None else [ms])
    pce_ms = pinn_pce_solve_ms(loop)
    if samples.size == 0 or pce_ms is None or samples.shape != mc_ms.shape:
        reason = ("mc_smpc has no n_samples/solve_ms_median" if samples.size == 0 else
                  "closed_loop has no solve_ms_median/solve_seconds" if pce_ms is None else
                  f"n_samples {samples.shape} and solve_ms_median {mc_ms.shape} differ")
        for ax in (ax_time, ax_speed):
            unavailable(ax, reason, mc_smpc)
        return save_figure(fig, out)
    extrapolated = (np.asarray(mc["extrapolated"], dtype=bool).reshape(-1)
                    if "extrapolated" in mc.datasets else np.zeros(samples.shape, dtype=bool))
    order = np.argsort(samples)
    samples, mc_ms, extrapolated = samples[order], mc_ms[order], extrapolated[order]
    measured = ~extrapolated
    ax_time.loglog(samples[measured], mc_ms[measured], "o-", color=SECONDARY_COLOR, ms=4,
                   label="Monte Carlo SMPC (measured)")
    if np.any(extrapolated):
        ax_time.loglog(samples[extrapolated], mc_ms[extrapolated], "o", mfc="none",
                       color=SECONDARY_COLOR, label="Monte Carlo SMPC (extrapolated)")
    ax_time.axhline(pce_ms, color=PRIMARY_COLOR, lw=1.3,
                    label=f"PINN-PCE SMPC ({pce_ms:.3g} ms)")
    ax_time.set_xlabel("Monte Carlo samples N")
    ax_time.set_ylabel("median solve time per step [ms]")
    ax_time.legend(frameon=False)
    speedup = mc_ms / pce_ms
    ax_speed.loglog(samples[measured], speedup[measured], "o-", color="0.2", ms=4,
                    label="measured")
    if np.any(extrapolated):
        ax_speed.loglog(samples[extrapolated], speedup[extrapolated], "o", mfc="none",
                        color="0.2", label="extrapolated")
    ax_speed.axhline(1.0, color="0.7", lw=0.6)
    for n, value in zip(samples, speedup, strict=True):
        ax_speed.annotate(f"{value:.3g}×", (n, value), textcoords="offset points",
                          xytext=(3, 4), fontsize=7)
    ax_speed.set_xlabel("Monte Carlo samples N")
    ax_speed.set_ylabel("online speedup (MC / PINN-PCE solve time)")
    ax_speed.legend(frameon=False)
    return save_figure(fig, out)
