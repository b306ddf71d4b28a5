"""fig_time_to_accuracy_<case>: PINN validation error against training wall time.

Input: the ``train_log`` artifact (``results/<case>/pinn/train_log.h5``,
docs/INTERFACES.md): ``val_wall_seconds``, ``val_rel_l2`` (the validation
relative L² error, defined in ``pinnpce.stages.train``: max over the Gauss
nodes of the discrete relative L² error over D = Ω × [0, T]) and, on a second
axis, ``wall_seconds``/``loss`` (total training loss, eq. loss_terms). The
time-to-accuracy for each threshold of :data:`THRESHOLDS` (the first logged
wall time at which the validation error is at or below it) is marked and
listed; a threshold never reached is listed as such.

Phases: where the log has ``val_phase`` (index into the attr ``phases``, e.g.
first-order, LM, L-BFGS) each validation point is drawn in its phase's colour and
the start of every later phase is marked by a vertical line. An optional second
``train_log`` (``comparison``, e.g. the ablation's Adam + L-BFGS run) is drawn
beside it in grey with its own phases and time-to-accuracy.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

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

__all__ = ["THRESHOLDS", "fig_time_to_accuracy", "time_to_accuracy", "phase_runs"]

#: Relative L² validation errors whose first-reach time is reported.
THRESHOLDS = (1e-1, 5e-2, 2e-2, 1e-2, 1e-3)
#: Marker per phase index (first-order, LM, L-BFGS, ...).
_PHASE_MARKERS = ("o", "s", "^", "D")
_PHASE_COLORS = (PRIMARY_COLOR, TERTIARY_COLOR, "tab:purple", "tab:brown")
_COMPARISON_COLOR = "0.55"


def time_to_accuracy(wall_seconds: np.ndarray, errors: np.ndarray, threshold: float
                     ) -> float | None:
    """First ``wall_seconds[i]`` with ``errors[i] <= threshold`` (``None`` if never);
    ``wall_seconds``, ``errors``: both ``(n,)`` in logging order."""
    reached = np.flatnonzero(np.asarray(errors) <= threshold)
    return float(np.asarray(wall_seconds)[reached[0]]) if reached.size else None


def phase_runs(phases: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs of equal phase, ``phases (n,)`` -> ``[(phase, first, stop), ...]``."""
    phases = np.asarray(phases)
    runs: list[tuple[int, int, int]] = []
    for i, value in enumerate(phases):
        if runs and runs[-1][0] == int(value):
            runs[-1] = (runs[-1][0], runs[-1][1], i + 1)
        else:
            runs.append((int(value), i, i + 1))
    return runs


def _phase_names(log: Any) -> list[str]:
    names = log.attrs.get("phase_labels", log.attrs.get("phases"))
    if isinstance(names, str):
        names = names.split(",")
    return [str(n) for n in names] if names is not None else ["training"]


def _validation_curve(log: Any, clock: str = "wall"
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(seconds, errors, phases)`` of the finite validation points, or None."""
    key = f"val_{clock}_seconds"
    if key not in log.datasets or "val_rel_l2" not in log.datasets or \
            np.size(log["val_rel_l2"]) == 0:
        return None
    seconds = np.asarray(log[key], dtype=np.float64)
    errors = np.asarray(log["val_rel_l2"], dtype=np.float64)
    phases = (np.asarray(log["val_phase"], dtype=np.int64) if "val_phase" in log.datasets
              else np.zeros(len(errors), dtype=np.int64))
    keep = np.isfinite(errors) & (errors > 0)
    return seconds[keep], errors[keep], phases[keep]


def _draw_phases(ax: Any, curve: tuple[np.ndarray, np.ndarray, np.ndarray], names: list[str],
                 label: str, color: str | None) -> None:
    """The validation curve, each phase in its colour/marker, later phases' starts marked."""
    seconds, errors, phases = curve
    ax.semilogy(seconds, errors, "-", color=color or "0.35", lw=1.0, alpha=0.8)
    for phase, first, stop in phase_runs(phases):
        name = names[phase] if 0 <= phase < len(names) else f"phase {phase}"
        ax.semilogy(seconds[first:stop], errors[first:stop],
                    _PHASE_MARKERS[phase % len(_PHASE_MARKERS)], ms=3.5,
                    color=color or _PHASE_COLORS[phase % len(_PHASE_COLORS)],
                    mfc="none" if color else None, label=f"{label}: {name}")
        if first > 0:
            ax.axvline(seconds[first], color=color or _PHASE_COLORS[phase % len(_PHASE_COLORS)],
                       lw=0.7, ls="--", alpha=0.7)


def _reach_lines(curve: tuple[np.ndarray, np.ndarray, np.ndarray], ax: Any | None
                 ) -> list[str]:
    lines = []
    for threshold in THRESHOLDS:
        when = time_to_accuracy(curve[0], curve[1], threshold)
        if when is None:
            lines.append(f"≤ {threshold:g}: not reached")
            continue
        lines.append(f"≤ {threshold:g}: {when:.3g} s")
        if ax is not None:
            ax.axhline(threshold, color="0.8", lw=0.6, ls=":")
            ax.plot([when], [threshold], "v", color="0.3", ms=4)
    return lines


def fig_time_to_accuracy(train_log: PathLike, out: Sequence[PathLike], case: str,
                         comparison: PathLike | None = None,
                         comparison_label: str = "ablation", clock: str = "wall"
                         ) -> list[Path]:
    """Validation relative L² error (log) vs training time, each training phase marked, with
    the loss on a twin axis, the time-to-accuracy of each threshold marked, and optionally a
    ``comparison`` train log (module docstring). ``clock``: ``"wall"`` (wall seconds) or
    ``"cpu"`` (process CPU seconds, ``val_cpu_seconds``/``cpu_seconds`` of the logs)."""
    if clock not in ("wall", "cpu"):
        raise ValueError(f"fig_time_to_accuracy: clock {clock!r} is not 'wall' or 'cpu'")
    log = load(train_log, "train_log")
    fig, ax = new_figure(6.4, 4.2)
    ax.set_title(f"{case}: PINN time to accuracy")
    total = log.attrs.get("train_seconds" if clock == "wall" else "train_cpu_seconds")
    curve = _validation_curve(log, clock)
    if curve is None:
        unavailable(ax, f"train log has no validation error (val_rel_l2, val_{clock}_seconds):"
                        " the case has no reference for the train stage's validation set",
                    train_log)
        return save_figure(fig, out)
    _draw_phases(ax, curve, _phase_names(log), "this run", None)
    ax.set_xlabel(f"training {'wall' if clock == 'wall' else 'CPU'} time [s]")
    ax.set_ylabel("relative L² error (max over nodes)", color=PRIMARY_COLOR)
    lines = _reach_lines(curve, ax)
    if total is not None:
        lines.append(f"total training: {float(total):.3g} s")
    if comparison is not None:
        other = load(comparison, "train_log")
        other_curve = _validation_curve(other, clock)
        if other_curve is not None:
            _draw_phases(ax, other_curve, _phase_names(other), comparison_label,
                         _COMPARISON_COLOR)
            lines += [f"{comparison_label}:"] + _reach_lines(other_curve, None)
            other_total = other.attrs.get("train_seconds" if clock == "wall"
                                          else "train_cpu_seconds")
            if other_total is not None:
                lines.append(f"total training: {float(other_total):.3g} s")
    ax.text(0.98, 0.97, "time to accuracy\n" + "\n".join(lines), transform=ax.transAxes,
            ha="right", va="top", fontsize=7, family="monospace",
            bbox={"facecolor": "white", "edgecolor": "0.8", "alpha": 0.9})
    if f"{clock}_seconds" in log.datasets and "loss" in log.datasets and np.size(log["loss"]):
        loss_t = np.asarray(log[f"{clock}_seconds"], dtype=np.float64)
        loss = np.asarray(log["loss"], dtype=np.float64)
        good = np.isfinite(loss) & (loss > 0)
        twin = ax.twinx()
        twin.semilogy(loss_t[good], loss[good], color=SECONDARY_COLOR, lw=0.8, alpha=0.8,
                      label="training loss")
        twin.set_ylabel("training loss (eq. loss_terms)", color=SECONDARY_COLOR)
    ax.legend(loc="lower left", frameon=False, fontsize=7)
    return save_figure(fig, out)
