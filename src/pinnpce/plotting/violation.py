"""fig_violation_rates_<case>: closed-loop chance-constraint violation rate against δ.

A chance constraint P[g(z) > 0] ≤ δ (tightened by the PCE moments, eq.
smpc_chance_tightened) holds in closed loop when the measured violation rate,
the fraction of (true-ξ plant sample, constrained time step) pairs that violate
g ≤ 0, stays at or below δ: the diagonal rate = δ is drawn for reference.

Input: the ``closed_loop`` artifact (``results/<case>/smpc/closed_loop.h5``):
``deltas (n_δ,)`` with ``violation_rate (n_δ,)`` (tightened constraints) and,
optionally, ``violation_rate_untightened (n_δ,)`` (the same closed loops with
the nominal, untightened constraint). Without a sweep the configured single δ
(attribute ``delta``) and its ``violation_rate`` are drawn as one point and the
figure says that ``<case>.smpc`` sets no sweep; a case without chance
constraints renders a panel saying so.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    REFERENCE_COLOR,
    SECONDARY_COLOR,
    PathLike,
    load,
    new_figure,
    save_figure,
    scalar_attr,
    unavailable,
)

__all__ = ["fig_violation_rates"]


def fig_violation_rates(closed_loop: PathLike, out: Sequence[PathLike], case: str
                        ) -> list[Path]:
    """Violation rate vs δ with and without tightening, and the line rate = δ."""
    art = load(closed_loop, "closed_loop")
    fig, ax = new_figure(5.4, 4.0)
    ax.set_title(f"{case}: closed-loop chance-constraint violations")
    if "deltas" in art.datasets and "violation_rate" in art.datasets:
        deltas = np.asarray(art["deltas"], dtype=np.float64).reshape(-1)
        curves = [("violation_rate", "tightened (PCE moments, eq. smpc_chance_tightened)",
                   PRIMARY_COLOR, "o-")]
        if "violation_rate_untightened" in art.datasets:
            curves.append(("violation_rate_untightened", "untightened (nominal constraint)",
                           SECONDARY_COLOR, "s--"))
        for name, label, color, style in curves:
            rates = np.asarray(art[name], dtype=np.float64).reshape(-1)
            if rates.shape != deltas.shape:
                unavailable(ax, f"{name} has shape {rates.shape}, deltas {deltas.shape}",
                            closed_loop)
                return save_figure(fig, out)
            ax.plot(deltas, rates, style, color=color, ms=4, lw=1.2, label=label)
        note = ""
    else:
        delta = scalar_attr(art, "delta")
        rate = scalar_attr(art, "violation_rate")
        if delta is None or rate is None:
            unavailable(ax, f"closed_loop has no violation rates (deltas/violation_rate): "
                            f"{case}.smpc sets no chance constraint", closed_loop)
            return save_figure(fig, out)
        deltas = np.array([delta])
        ax.plot([delta], [rate], "o", color=PRIMARY_COLOR, ms=6, label="tightened")
        untightened = scalar_attr(art, "violation_rate_untightened")
        if untightened is not None:
            ax.plot([delta], [untightened], "s", color=SECONDARY_COLOR, ms=6,
                    label="untightened")
        note = f"one δ configured (no sweep in {case}.smpc)"
    top = max(float(np.max(deltas)) * 1.2, 1e-3)
    ax.plot([0, top], [0, top], ":", color=REFERENCE_COLOR, lw=1.0, label="rate = δ (allowed)")
    ax.set_xlim(0, top)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("risk level δ")
    ax.set_ylabel("violation rate (true-ξ plant samples × steps)")
    n_samples = art.attrs.get("n_plant_samples")
    if n_samples:
        note = (note + "; " if note else "") + f"{int(n_samples)} plant samples"
    if note:
        ax.text(0.02, 0.97, note, transform=ax.transAxes, ha="left", va="top", fontsize=7,
                color="0.35")
    ax.legend(frameon=False, loc="center right")
    return save_figure(fig, out)
