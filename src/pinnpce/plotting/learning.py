"""fig_learning_<case>: online learning of ξ in the measured-state loop (beyond the paper).

Reads ``results/<case>/smpc/closed_loop.h5`` (``smpc.feedback: measured``,
:mod:`pinnpce.smpc.experiments.closed_loop_artifact`):

* (a) the posterior mean ± 2σ of ξ after each update (``posterior_mean``/``posterior_std``
  (P, U) at the update times ``update_steps`` × Δt) for four true-ξ plants spread over the
  prior, against their true ξ (dashed);
* (b) the back-off of the tightened chance constraint at ``smpc.chance.delta`` over time,
  split into its terms: the quantile term m (``backoff_quantile`` (B, U, q), mean over the
  plant's horizon; median over the B plants and rows, 10–90 % band), ‖C_j‖ ε_{P,j}
  (``epsilon_p``, constant) and the estimate-noise term (``backoff_noise``);
* (c) the tracking error over time with and without learning: NS the expected squared
  amplitude error E[(A − A_ref)²](t_k) (``tracking_error``, ``tracking_error_no_learning``),
  Burgers/KdV ‖E[u] − u_ref‖₂/‖u_ref‖₂ over the x grid (``plant_mean``,
  ``plant_mean_no_learning`` against ``reference``), E over the N_s node plants.

A panel whose datasets are missing (no learning, no chance constraint) says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.io import Artifact
from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    SECONDARY_COLOR,
    TERTIARY_COLOR,
    PathLike,
    load,
    new_figure,
    save_figure,
    unavailable,
)

__all__ = ["fig_learning", "shown_plants"]

#: true-ξ plants drawn in panel (a)
N_SHOWN = 4


def shown_plants(xi_true: np.ndarray, count: int = N_SHOWN) -> np.ndarray:
    """Indices ``(count,)`` of ``count`` true plants spread over ξ (the sorted draws at equal
    ranks); fewer when ``xi_true`` ``(B,)`` holds fewer plants."""
    order = np.argsort(np.asarray(xi_true))
    picks = np.linspace(0, order.size - 1, min(count, order.size)).round().astype(int)
    return order[np.unique(picks)]


def _update_times(art: Artifact) -> np.ndarray:
    t = np.asarray(art["t"], dtype=np.float64)
    return t[np.asarray(art["update_steps"], dtype=np.int64)]


def _posterior_panel(ax: Any, art: Artifact, source: PathLike) -> None:
    if "posterior_mean" not in art.datasets:
        unavailable(ax, "no posterior in closed_loop.h5: smpc.measurement.learning is off "
                        "(or smpc.feedback: none)", source)
        return
    times = _update_times(art)
    xi_true = np.asarray(art["xi_true"], dtype=np.float64)
    mean = np.asarray(art["posterior_mean"], dtype=np.float64)
    std = np.asarray(art["posterior_std"], dtype=np.float64)
    colors = [PRIMARY_COLOR, SECONDARY_COLOR, TERTIARY_COLOR, "tab:red", "tab:purple"]
    for color, b in zip(colors, shown_plants(xi_true), strict=False):
        ax.fill_between(times, mean[b] - 2 * std[b], mean[b] + 2 * std[b], color=color,
                        alpha=0.2, lw=0)
        ax.plot(times, mean[b], "-", color=color, lw=1.2, label=f"ξ = {xi_true[b]:+.2f}")
        ax.axhline(xi_true[b], color=color, ls="--", lw=0.8)
    ax.set_ylim(-1.05, 1.05)
    ax.set_xlabel("t")
    ax.set_ylabel("posterior mean ± 2σ of ξ")
    ax.set_title("(a) learning ξ (dashed: the true ξ)")
    ax.legend(frameon=False, fontsize=7, loc="lower right")


def _backoff_panel(ax: Any, art: Artifact, source: PathLike) -> None:
    if "backoff_quantile" not in art.datasets or "epsilon_p" not in art.datasets:
        unavailable(ax, "no back-off in closed_loop.h5: the case sets no chance constraint",
                    source)
        return
    times = _update_times(art)
    quantile = np.asarray(art["backoff_quantile"], dtype=np.float64)     # (B, U, q)
    noise = np.asarray(art.datasets.get("backoff_noise", np.zeros_like(quantile)))
    rows = np.atleast_2d(np.asarray(art["constraint_rows"], dtype=np.float64))
    eps = np.linalg.norm(rows, axis=1) * np.asarray(art["epsilon_p"], dtype=np.float64)
    per_update = quantile.transpose(1, 0, 2).reshape(times.size, -1)      # (U, B q)
    low, mid, high = np.percentile(per_update, [10, 50, 90], axis=1)
    ax.fill_between(times, low, high, color=PRIMARY_COLOR, alpha=0.2, lw=0)
    ax.plot(times, mid, "-", color=PRIMARY_COLOR, lw=1.2, label="quantile term (median, 10–90 %)")
    ax.plot(times, np.full(times.size, float(np.mean(eps))), "--", color=SECONDARY_COLOR,
            lw=1.2, label="‖C‖ ε_P term")
    ax.plot(times, np.median(noise.transpose(1, 0, 2).reshape(times.size, -1), axis=1), ":",
            color=TERTIARY_COLOR, lw=1.2, label="estimate-noise term (median)")
    ax.set_xlabel("t")
    ax.set_ylabel("back-off (state units)")
    delta = art.attrs.get("delta")
    ax.set_title("(b) back-off of the tightened constraint"
                 + (f", δ = {float(delta):g}" if delta is not None else ""))
    ax.legend(frameon=False, fontsize=7)


def _tracking_series(art: Artifact, suffix: str) -> np.ndarray | None:
    if "amplitude_reference" in art.datasets:
        name = "tracking_error" + suffix
        return np.asarray(art[name], dtype=np.float64) if name in art.datasets else None
    name = "plant_mean" + suffix
    if name not in art.datasets or "reference" not in art.datasets:
        return None
    mean = np.asarray(art[name], dtype=np.float64)
    ref = np.asarray(art["reference"], dtype=np.float64)
    return np.linalg.norm(mean - ref, axis=1) / np.linalg.norm(ref, axis=1)


def _tracking_panel(ax: Any, art: Artifact, source: PathLike) -> None:
    t = np.asarray(art["t"], dtype=np.float64)
    amplitude = "amplitude_reference" in art.datasets
    drawn = False
    for suffix, label, color, style in (("", "with learning", PRIMARY_COLOR, "-"),
                                        ("_no_learning", "without learning", SECONDARY_COLOR,
                                         "--")):
        series = _tracking_series(art, suffix)
        if series is None:
            continue
        ax.plot(t, series, style, color=color, lw=1.2, label=label)
        drawn = True
    if not drawn:
        unavailable(ax, "no tracking series in closed_loop.h5", source)
        return
    ax.set_yscale("log")
    ax.set_xlabel("t")
    ax.set_ylabel("E[(A − A_ref)²]" if amplitude else "‖E[u] − u_ref‖₂ / ‖u_ref‖₂")
    ax.set_title("(c) tracking error, measured-state loop")
    ax.legend(frameon=False, fontsize=7)


def fig_learning(closed_loop: PathLike, out: Sequence[PathLike], case: str) -> list[Path]:
    """The three panels of the module docstring."""
    art = load(closed_loop, "closed_loop", ("t", "update_steps", "xi_true"))
    fig, axes = new_figure(14.0, 4.0, ncols=3)
    fig.suptitle(f"{case}: measured-state SMPC with online learning of ξ")
    _posterior_panel(axes[0], art, closed_loop)
    _backoff_panel(axes[1], art, closed_loop)
    _tracking_panel(axes[2], art, closed_loop)
    return save_figure(fig, out)
