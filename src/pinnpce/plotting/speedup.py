"""fig_speedup_vs_samples_<case>: Monte Carlo SMPC cost against PINN-PCE SMPC, and its samples.

Both controllers solve the same problem on the same machine in the same process
(docs/ARCHITECTURE.md, "Honest baselines"; ``pinnpce.stages.baseline``). Input: the ``mc_smpc``
artifact (``results/<case>/baseline/mc_smpc.h5``):

* ``pce_solve_ms (U,)``: wall time of each timed PINN-PCE SMPC update, ms;
* ``solve_ms_<v> (U,)`` for each Monte Carlo variant v ∈ {a, b, c} (a: the paper's
  solvers per sample, b: the PINN-PCE predictor over the samples, c: moments
  precomputed offline), with attrs ``how_<v>`` saying what was timed and whether it
  was extrapolated;
* ``n_samples (k,)``, ``solve_ms_median_<v> (k,)``: each variant's median update time
  at each sample count of the baseline's sweep (``baseline.sample_counts``); older
  artifacts carry only ``solve_ms_median (k,)`` of variant (a).

Without ``pce_solve_ms`` the PINN-PCE time is the closed loop's attribute
``solve_ms_median`` (``results/<case>/smpc/closed_loop.h5``).

Left: the distribution of the per-update times of each controller (log scale;
hatched = extrapolated). Right: the online speedup (median MC time / median
PINN-PCE time) against the number of samples N, a line per variant where the
sweep measured k > 1 counts (the markers are the configured N); with one measured N, a dashed
line ∝ N through the points of the sampling variants (a, b) shows the linear cost
of sampling and is labelled as a guide, not a measurement.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.io import Artifact
from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    PathLike,
    load,
    new_figure,
    save_figure,
    scalar_attr,
    unavailable,
)

__all__ = ["fig_speedup_vs_samples", "pinn_pce_solve_ms", "variant_times"]

VARIANT_COLORS = {"a": "tab:orange", "b": "tab:green", "c": "tab:purple"}
#: Variants whose online cost grows with N (c precomputes its moments offline).
SAMPLING_VARIANTS = ("a", "b")


def pinn_pce_solve_ms(mc_smpc: Artifact, closed_loop: Artifact) -> np.ndarray | None:
    """Per-update PINN-PCE solve times, ms: the baseline run's ``pce_solve_ms`` (same run as
    the MC variants), else the closed loop's ``solve_seconds`` × 1000, else ``None``.

    Returns ``(U,)`` the finite per-update times (``(1,)``: the closed loop's median
    ``solve_ms_median`` when no per-update series is stored), or ``None``.
    """
    for art, name, scale in ((mc_smpc, "pce_solve_ms", 1.0),
                             (closed_loop, "solve_seconds", 1e3)):
        if name in art.datasets:
            values = np.asarray(art[name], dtype=np.float64).reshape(-1) * scale
            values = values[np.isfinite(values)]
            if values.size:
                return values
    value = scalar_attr(closed_loop, "solve_ms_median")
    return None if value is None else np.array([value])


def variant_times(mc_smpc: Artifact) -> dict[str, tuple[np.ndarray, str]]:
    """``v -> (per-update ms (U,), how)`` for every stored variant ``solve_ms_<v>`` (not the
    sweep's ``solve_ms_median*``)."""
    out = {}
    for name in sorted(mc_smpc.datasets):
        if name.startswith("solve_ms_") and not name.startswith("solve_ms_median"):
            variant = name[len("solve_ms_"):]
            values = np.asarray(mc_smpc[name], dtype=np.float64).reshape(-1)
            values = values[np.isfinite(values)]
            if values.size:
                out[variant] = (values, str(mc_smpc.attrs.get(f"how_{variant}", "")))
    return out


def fig_speedup_vs_samples(mc_smpc: PathLike, closed_loop: PathLike, out: Sequence[PathLike],
                           case: str) -> list[Path]:
    """Per-update solve times and the online speedup against N (module docstring)."""
    mc = load(mc_smpc, "mc_smpc")
    loop = load(closed_loop, "closed_loop")
    fig, (ax_time, ax_speed) = new_figure(10.0, 4.4, ncols=2)
    fig.suptitle(f"{case}: Monte Carlo SMPC vs PINN-PCE SMPC (same problem, machine and run)")
    pce_ms = pinn_pce_solve_ms(mc, loop)
    variants = variant_times(mc)
    n_default = scalar_attr(mc, "n_samples")
    if pce_ms is None or not variants:
        reason = ("no PINN-PCE solve times (pce_solve_ms / solve_seconds)" if pce_ms is None
                  else "mc_smpc has no solve_ms_<variant> timings")
        for ax in (ax_time, ax_speed):
            unavailable(ax, reason, mc_smpc)
        return save_figure(fig, out)
    _solve_time_boxes(ax_time, pce_ms, variants, n_default)
    _speedup_panel(ax_speed, mc, variants, float(np.median(pce_ms)), n_default)
    hows = [f"({v}) {how}" for v, (_, how) in variants.items() if how]
    if hows:
        fig.supxlabel("\n".join(h if len(h) < 200 else h[:197] + "..." for h in hows),
                      fontsize=6, color="0.35", ha="left", x=0.01)
    return save_figure(fig, out)


def _solve_time_boxes(ax: Any, pce_ms: np.ndarray, variants: dict[str, tuple[np.ndarray, str]],
                      n_default: float | None) -> None:
    """Log-scale boxes of the per-update solve times ``pce_ms (n,)`` of PINN-PCE and of each
    Monte Carlo variant (``variant -> (times (m,), how)``; hatched where extrapolated)."""
    labels, data = ["PINN-PCE"], [pce_ms]
    for variant, (values, how) in variants.items():
        labels.append(f"MC ({variant})" + ("\nextrapolated" if "extrapolat" in how else ""))
        data.append(values)
    boxes = ax.boxplot(data, patch_artist=True, widths=0.5)
    ax.set_xticks(range(1, len(labels) + 1), labels)
    for k, patch in enumerate(boxes["boxes"]):
        variant = None if k == 0 else list(variants)[k - 1]
        patch.set_facecolor(PRIMARY_COLOR if variant is None else VARIANT_COLORS.get(variant,
                                                                                      "0.6"))
        patch.set_alpha(0.6)
        if variant is not None and "extrapolat" in variants[variant][1]:
            patch.set_hatch("//")
    ax.set_yscale("log")
    ax.set_ylabel("wall time per SMPC update [ms]")
    ax.set_title("per-update solve times" + (f" (N = {int(n_default):,} samples)"
                                             if n_default else ""))


def _speedup_panel(ax: Any, mc: Artifact, variants: dict[str, tuple[np.ndarray, str]],
                   pce_median: float, n_default: float | None) -> None:
    """The online speedup median MC / ``pce_median`` against the sample count N: the
    measured sample sweep of ``mc`` where it has one, each variant's point at the default N
    (dashed ∝ N guides for the sampling variants without a sweep)."""
    swept = "n_samples" in mc.datasets and np.size(mc["n_samples"]) > 1
    if swept:
        samples = np.asarray(mc["n_samples"], dtype=np.float64).reshape(-1)
        order = np.argsort(samples)
        # per-variant sweeps (solve_ms_median_<v>); older artifacts: solve_ms_median = (a)
        sweeps = {v: f"solve_ms_median_{v}" for v in variants
                  if f"solve_ms_median_{v}" in mc.datasets} or \
            ({"a": "solve_ms_median"} if "solve_ms_median" in mc.datasets else {})
        for variant, name in sweeps.items():
            medians = np.asarray(mc[name], dtype=np.float64).reshape(-1)
            ax.loglog(samples[order], medians[order] / pce_median, "-", lw=1.0,
                      color=VARIANT_COLORS.get(variant, "0.4"),
                      label=f"MC ({variant}), measured sample sweep")
    for variant, (values, how) in variants.items():
        if not n_default:
            break
        speedup = float(np.median(values)) / pce_median
        color = VARIANT_COLORS.get(variant, "0.4")
        extrapolated = "extrapolat" in how
        ax.loglog([n_default], [speedup], "o", color=color, ms=6,
                  mfc="none" if extrapolated else color,
                  label=f"MC ({variant}){' extrapolated' if extrapolated else ''}: "
                        f"{speedup:.3g}×")
        if variant in SAMPLING_VARIANTS and not swept:
            guide = np.geomspace(n_default / 100.0, n_default, 20)
            ax.loglog(guide, speedup * guide / n_default, "--", color=color, lw=0.8,
                      alpha=0.7)
    ax.axhline(1.0, color="0.6", lw=0.6)
    ax.set_xlabel("Monte Carlo samples N")
    ax.set_ylabel("online speedup = median MC / median PINN-PCE update")
    ax.set_title("speedup vs N (measured at every N)" if swept
                 else "speedup (dashed: ∝ N guide, not measured)")
    ax.legend(frameon=False, fontsize=7)
