"""fig_actuator_sweep_<case>: tracking against the number of actuators (beyond the paper).

Reads ``results/<case>/actuators/actuator_sweep.h5``
(:func:`pinnpce.smpc.experiments.actuator_sweep.sweep_datasets`):

* (a) the relative L2 tracking error ‖E[u](τ) − u_ref(τ)‖₂/‖u_ref(τ)‖₂ at each report time τ
  against the number of actuators m (``counts``): the measured-state closed loop
  (``tracking_rel_l2``, solid) and the best open-loop bound of the same actuator set
  (``best_rel_l2``, dashed);
* (b) the controlled mean E[u] of the largest set against u_ref at the report times
  (``mean``, ``reference``; thin dashed: the open-loop optimum ``best_mean``).

E is the Gauss quadrature over the N_s node plants, each under its own measured loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    REFERENCE_COLOR,
    SECONDARY_COLOR,
    TERTIARY_COLOR,
    PathLike,
    load,
    new_figure,
    save_figure,
    unavailable,
)

__all__ = ["fig_actuator_sweep"]

_COLORS = (PRIMARY_COLOR, SECONDARY_COLOR, TERTIARY_COLOR, "tab:red", "tab:purple")


def fig_actuator_sweep(sweep: PathLike, out: Sequence[PathLike], case: str) -> list[Path]:
    """The two panels of the module docstring."""
    art = load(sweep, "actuator_sweep", ("counts", "report_times"))
    fig, (ax, ax_u) = new_figure(11.0, 4.0, ncols=2)
    fig.suptitle(f"{case}: distributed actuation, measured-state SMPC")
    counts = np.asarray(art["counts"], dtype=np.float64).reshape(-1)
    times = np.asarray(art["report_times"], dtype=np.float64).reshape(-1)
    if counts.size == 0 or "tracking_rel_l2" not in art.datasets:
        note = str(art.attrs.get("note") or f"{case}.smpc.actuators.sweep is empty")
        unavailable(ax, note, sweep)
        unavailable(ax_u, note, sweep)
        return save_figure(fig, out)
    track = np.asarray(art["tracking_rel_l2"], dtype=np.float64)
    best = np.asarray(art["best_rel_l2"], dtype=np.float64)
    for i, (tau, color) in enumerate(zip(times, _COLORS, strict=False)):
        ax.plot(counts, track[:, i], "o-", color=color, lw=1.2, ms=4,
                label=f"closed loop, t = {tau:g}")
        ax.plot(counts, best[:, i], "s--", color=color, lw=1.0, ms=3, mfc="none",
                label=f"best open loop, t = {tau:g}")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xticks(counts, [f"{int(c)}" for c in counts])
    ax.set_xlabel("number of actuators m (1: the paper's uniform U(t))")
    ax.set_ylabel("‖E[u] − u_ref‖₂ / ‖u_ref‖₂")
    ax.set_title("(a) tracking error vs actuators")
    ax.legend(frameon=False, fontsize=6)
    largest = int(np.argmax(counts))
    x = np.asarray(art["x"], dtype=np.float64)
    mean = np.asarray(art["mean"], dtype=np.float64)[largest]
    best_mean = np.asarray(art["best_mean"], dtype=np.float64)[largest]
    reference = np.asarray(art["reference"], dtype=np.float64)
    for i, (tau, color) in enumerate(zip(times, _COLORS, strict=False)):
        ax_u.plot(x, mean[i], "-", color=color, lw=1.3, label=f"E[u], t = {tau:g}")
        ax_u.plot(x, best_mean[i], "--", color=color, lw=0.7)
        ax_u.plot(x, reference[i], ":", color=REFERENCE_COLOR, lw=1.0,
                  label="u_ref" if i == 0 else None)
    ax_u.set_xlabel("x")
    ax_u.set_ylabel("u")
    ax_u.set_title(f"(b) controlled mean with m = {int(counts[largest])} actuators "
                   "(dashed: open-loop optimum)")
    ax_u.legend(frameon=False, fontsize=7)
    return save_figure(fig, out)
