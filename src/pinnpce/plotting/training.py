"""fig_time_to_accuracy_<case>: PINN validation error against training wall time.

Input: the ``train_log`` artifact (``results/<case>/pinn/train_log.h5``,
docs/INTERFACES.md): ``val_wall_seconds``, ``val_rel_l2`` (the validation
relative L² error, defined in ``pinnpce.stages.train``: max over the Gauss
nodes of the discrete relative L² error over D = Ω × [0, T]) and, on a second
axis, ``wall_seconds``/``loss`` (total training loss, eq. loss_terms). The
time-to-accuracy for each threshold of :data:`THRESHOLDS` (the first logged
wall time at which the validation error is at or below it) is marked and
listed; a threshold never reached is listed as such.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    SECONDARY_COLOR,
    PathLike,
    load,
    new_figure,
    save_figure,
    unavailable,
)

__all__ = ["THRESHOLDS", "fig_time_to_accuracy", "time_to_accuracy"]

#: Relative L² validation errors whose first-reach time is reported.
THRESHOLDS = (1e-1, 5e-2, 2e-2, 1e-2)


def time_to_accuracy(wall_seconds: np.ndarray, errors: np.ndarray, threshold: float
                     ) -> float | None:
    """First ``wall_seconds[i]`` with ``errors[i] <= threshold`` (``None`` if never);
    ``wall_seconds``, ``errors``: both ``(n,)`` in logging order."""
    reached = np.flatnonzero(np.asarray(errors) <= threshold)
    return float(np.asarray(wall_seconds)[reached[0]]) if reached.size else None


def fig_time_to_accuracy(train_log: PathLike, out: Sequence[PathLike], case: str
                         ) -> list[Path]:
    """Validation relative L² error (log) vs wall time, with the loss on a twin axis and the
    time-to-accuracy of each threshold marked."""
    log = load(train_log, "train_log")
    fig, ax = new_figure(6.4, 4.2)
    ax.set_title(f"{case}: PINN time to accuracy")
    total = log.attrs.get("train_seconds")
    if "val_wall_seconds" not in log.datasets or "val_rel_l2" not in log.datasets or \
            np.size(log["val_rel_l2"]) == 0:
        unavailable(ax, "train log has no validation error (val_rel_l2): the case has no "
                        "reference for the train stage's validation set", train_log)
        return save_figure(fig, out)
    seconds = np.asarray(log["val_wall_seconds"], dtype=np.float64)
    errors = np.asarray(log["val_rel_l2"], dtype=np.float64)
    keep = np.isfinite(errors) & (errors > 0)
    ax.semilogy(seconds[keep], errors[keep], "o-", color=PRIMARY_COLOR, ms=3, lw=1.2,
                label="validation relative L² error")
    ax.set_xlabel("training wall time [s]")
    ax.set_ylabel("relative L² error (max over nodes)", color=PRIMARY_COLOR)
    lines = []
    for threshold in THRESHOLDS:
        when = time_to_accuracy(seconds[keep], errors[keep], threshold)
        if when is None:
            lines.append(f"≤ {threshold:g}: not reached")
            continue
        lines.append(f"≤ {threshold:g}: {when:.3g} s")
        ax.axhline(threshold, color="0.8", lw=0.6, ls=":")
        ax.plot([when], [threshold], "v", color="0.3", ms=4)
    if total is not None:
        lines.append(f"total training: {float(total):.3g} s")
    ax.text(0.98, 0.97, "time to accuracy\n" + "\n".join(lines), transform=ax.transAxes,
            ha="right", va="top", fontsize=7, family="monospace",
            bbox={"facecolor": "white", "edgecolor": "0.8", "alpha": 0.9})
    if "wall_seconds" in log.datasets and "loss" in log.datasets and np.size(log["loss"]):
        loss_t = np.asarray(log["wall_seconds"], dtype=np.float64)
        loss = np.asarray(log["loss"], dtype=np.float64)
        good = np.isfinite(loss) & (loss > 0)
        twin = ax.twinx()
        twin.semilogy(loss_t[good], loss[good], color=SECONDARY_COLOR, lw=0.8, alpha=0.8,
                      label="training loss")
        twin.set_ylabel("training loss (eq. loss_terms)", color=SECONDARY_COLOR)
    ax.legend(loc="lower left", frameon=False)
    return save_figure(fig, out)
