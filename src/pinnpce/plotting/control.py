"""Closed-loop figures of the 1D cases: fig:Burgers_control and fig:kdv_control.

The main axes show the piecewise-constant control input U(t) applied by the
receding-horizon SMPC. Insets at the paper's times (Burgers t = 1, 2, 3 s; KdV
t = 0.5, 1.0, 1.5 s) show, on the primary axis in blue, the mean of the
PINN-PCE solution E[u](x, t) with the reference u_ref(x, t) dashed, and on the
secondary axis in orange the pointwise relative error |(E[u] − u_ref)/E[u]|
(the paper's definition, on a log scale because it spikes at zeros of E[u]).

Input: the ``closed_loop`` artifact (``results/<case>/smpc/closed_loop.h5``,
layout in ``pinnpce.stages.smpc``): ``t (K+1,)``, ``x (nx,)``; the applied inputs
``control (K,)`` (or ``(K, m)`` for m distributed actuators, one curve each) held
from ``control_t (K,)`` (without it: from the first K grid times); the reference
``reference (K+1, nx)``; the closed-loop PINN-PCE mean ``mean (K+1, nx)`` (blue:
what the controller predicts, the paper's "mean of the PINN-PCE solution";
``predicted_mean`` when ``mean`` is absent); the mean of the controlled
high-fidelity plant over the quadrature nodes ``plant_mean`` (dotted green). The
relative error is that of the blue curve. A leading component axis of length 1 is
accepted. Where stored, ``open_loop_control (K,)`` or ``(K, m)`` (the best open-loop
input sequence over the whole horizon, the same actuators) is drawn dashed beside the
applied input: what that actuator can achieve at best (docs/ARCHITECTURE.md,
"Actuators are configurable").
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.io import Artifact, ArtifactError
from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    REFERENCE_COLOR,
    SECONDARY_COLOR,
    PathLike,
    first_present,
    load,
    nearest_time_indices,
    new_figure,
    save_figure,
    times_in_grid,
)

__all__ = ["control_state_figure", "control_steps", "fig_Burgers_control", "fig_kdv_control",
           "state_series"]

PREDICTED_NAMES = ("mean", "predicted_mean")
REFERENCE_NAMES = ("reference",)
PLANT_NAMES = ("plant_mean",)


def state_series(artifact: Artifact, names: Sequence[str], nt: int, nx: int) -> np.ndarray:
    """The first dataset of ``names`` as ``(nt, nx)`` (a leading length-1 component axis
    is squeezed). Raises :class:`ArtifactError` if none exists or its shape differs."""
    name = first_present(artifact, names)
    if name is None:
        raise ArtifactError(
            f"{artifact.path}: closed_loop artifact has none of the datasets {list(names)} "
            f"(has: {sorted(artifact.datasets)}); rerun the smpc rule "
            "(snakemake results/<case>/smpc/closed_loop.h5)"
        )
    values = np.asarray(artifact[name], dtype=np.float64)
    if values.ndim == 3 and values.shape[0] == 1:
        values = values[0]
    if values.shape != (nt, nx):
        raise ArtifactError(
            f"{artifact.path}: dataset {name!r} has shape {values.shape}, expected "
            f"(nt, nx) = ({nt}, {nx}) on the artifact's t and x"
        )
    return values


def control_steps(artifact: Artifact) -> tuple[np.ndarray, np.ndarray]:
    """``(edges (n+1,), values (n,) or (n, m))`` of the piecewise-constant applied input
    (``(n, m)`` for m distributed actuators).

    Hold starts are ``control_t`` when stored, else the first ``n`` entries of ``t``;
    the last hold ends one hold length later (or at ``t[-1]``, whichever is later).
    """
    values = np.asarray(artifact["control"], dtype=np.float64)
    values = values.reshape(-1) if values.ndim < 2 or values.shape[1] == 1 else values
    if "control_t" in artifact.datasets:
        starts = np.asarray(artifact["control_t"], dtype=np.float64).reshape(-1)
    else:
        t = np.asarray(artifact["t"], dtype=np.float64)
        if len(values) > len(t):
            raise ArtifactError(
                f"{artifact.path}: {len(values)} control values but only {len(t)} times "
                "and no 'control_t' dataset with the hold start times"
            )
        starts = t[: len(values)]
    if starts.shape[0] != values.shape[0]:
        raise ArtifactError(
            f"{artifact.path}: control_t {starts.shape} and control {values.shape} differ"
        )
    step = float(np.median(np.diff(starts))) if len(starts) > 1 else 1.0
    end = starts[-1] + step
    if "t" in artifact.datasets:
        end = max(end, float(np.asarray(artifact["t"])[-1]))
    return np.append(starts, end), values


def control_state_figure(closed_loop: PathLike, out: Sequence[PathLike],
                         times: Sequence[float], title: str) -> list[Path]:
    """The closed-loop figure of a field state (module docstring): the applied input, insets
    at ``times`` with E[u], u_ref, the plant's E[u] and the pointwise relative error."""
    artifact = load(closed_loop, "closed_loop", ("t", "x", "control"))
    t = np.asarray(artifact["t"], dtype=np.float64)
    x = np.asarray(artifact["x"], dtype=np.float64)
    reference = state_series(artifact, REFERENCE_NAMES, len(t), len(x))
    mean = state_series(artifact, PREDICTED_NAMES, len(t), len(x))
    plant = (state_series(artifact, PLANT_NAMES, len(t), len(x))
             if first_present(artifact, PLANT_NAMES) else None)
    edges, values = control_steps(artifact)

    fig, ax = new_figure(7.2, 4.6)
    values = _plot_inputs(fig, ax, edges, values, _open_loop_control(artifact, values))
    ax.axhline(0.0, color="0.7", lw=0.6)
    low, high = float(np.min(values)), float(np.max(values))
    span = (high - low) or max(abs(high), 1e-3)
    ax.set_ylim(low - 0.1 * span, high + 1.9 * span)  # the upper part holds the insets
    ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("control input U(t) (applied, piecewise constant)")
    ax.set_title(title)

    shown = times_in_grid(t, times, Path(closed_loop))
    indices = nearest_time_indices(t, shown, Path(closed_loop))
    width = 0.86 / len(indices)
    for k, i in enumerate(indices):
        bounds = (0.09 + k * width * 0.97, 0.50, width * 0.66, 0.42)
        _state_inset(ax, bounds, x, t[i], mean[i], reference[i],
                     None if plant is None else plant[i],
                     first=k == 0, last=k == len(indices) - 1)
        ax.axvline(t[i], color="0.6", lw=0.6, ls=":")
    return save_figure(fig, out)


def _open_loop_control(artifact: Artifact, values: np.ndarray) -> np.ndarray | None:
    """The artifact's ``open_loop_control`` shaped as the applied ``values`` ``(n_steps[,
    n_inputs])``, or None (absent, of another size, or not finite)."""
    open_loop = (np.asarray(artifact["open_loop_control"], dtype=np.float64)
                 if "open_loop_control" in artifact.datasets else None)
    if open_loop is not None:
        open_loop = open_loop.reshape(values.shape) if open_loop.size == values.size else None
    if open_loop is not None and not np.all(np.isfinite(open_loop)):
        open_loop = None
    return open_loop


def _plot_inputs(fig: Any, ax: Any, edges: np.ndarray, values: np.ndarray,
                 open_loop: np.ndarray | None) -> np.ndarray:
    """Stairs of each actuator's applied input ``values (n_steps[, n_inputs])`` over the step
    ``edges (n_steps + 1,)`` (dashed: the best open-loop sequence ``open_loop``, same shape);
    returns every plotted value (the y range)."""
    columns = values.reshape(len(values), -1)
    for k in range(columns.shape[1]):
        several = columns.shape[1] > 1
        color = f"C{k % 10}" if several else REFERENCE_COLOR
        ax.stairs(columns[:, k], edges, color=color, lw=1.1 if several else 1.3, baseline=None,
                  label=f"actuator {k + 1}" if several else "closed loop (receding horizon)")
        if open_loop is not None:
            ax.stairs(open_loop.reshape(len(values), -1)[:, k], edges,
                      color=color if several else "0.55", lw=1.0, ls="--", baseline=None,
                      label="dashed: best open-loop sequence (same actuators, whole horizon)"
                      if k == 0 else None)
    if open_loop is not None:
        values = np.concatenate([values.reshape(-1), open_loop.reshape(-1)])
    if open_loop is not None or columns.shape[1] > 1:
        fig.legend(loc="outside lower center", ncols=min(3, columns.shape[1] + 1),
                   frameon=False, fontsize=7)
    return values


def _state_inset(ax: Any, bounds: tuple[float, float, float, float], x: np.ndarray,
                 time: float, mean: np.ndarray, reference: np.ndarray,
                 plant: np.ndarray | None, *, first: bool, last: bool) -> None:
    """One inset at ``bounds`` of ``ax``: E[u], u_ref and the plant's E[u] (each ``(nx,)`` on
    ``x (nx,)``) at ``time``, with the pointwise relative error |(E[u] − u_ref)/E[u]| on a
    log axis; ``first`` labels the state axis, ``last`` the error axis."""
    inset = ax.inset_axes(bounds)
    inset.plot(x, mean, "-", color=PRIMARY_COLOR, lw=1.2, label="E[u] PINN-PCE")
    inset.plot(x, reference, "--", color=REFERENCE_COLOR, lw=0.9, label="u_ref")
    if plant is not None:
        inset.plot(x, plant, ":", color="tab:green", lw=1.0, label="E[u] plant")
    inset.set_title(f"t = {time:.3g} s", fontsize=7, pad=2)
    inset.tick_params(labelsize=6, colors=PRIMARY_COLOR, axis="y")
    inset.tick_params(labelsize=6, axis="x")
    inset.set_xlabel("x", fontsize=6, labelpad=1)
    if first:
        inset.set_ylabel("E[u]", fontsize=6, color=PRIMARY_COLOR, labelpad=1)
        inset.legend(fontsize=5, frameon=False, loc="lower left")
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.abs((mean - reference) / mean)
    # A second inset on the same bounds (not twinx: a twin of an inset axes becomes a
    # figure-level axes drawn over the inset).
    secondary = ax.inset_axes(bounds, sharex=inset)
    secondary.patch.set_visible(False)
    secondary.yaxis.tick_right()
    secondary.yaxis.set_label_position("right")
    secondary.xaxis.set_visible(False)
    finite = np.isfinite(relative) & (relative > 0)
    if np.any(finite):
        secondary.semilogy(x[finite], relative[finite], color=SECONDARY_COLOR, lw=0.8)
    secondary.tick_params(labelsize=5, colors=SECONDARY_COLOR, which="both")
    if last:
        secondary.set_ylabel("|(E[u] − u_ref)/E[u]|", fontsize=6, color=SECONDARY_COLOR,
                             labelpad=1)


def fig_Burgers_control(closed_loop: PathLike, out: Sequence[PathLike],
                        times: Sequence[float] = (1.0, 2.0, 3.0)) -> list[Path]:
    """fig:Burgers_control: U(t); insets at t = 1, 2, 3 s with E[u] (blue) and the relative
    error to the reference (orange)."""
    return control_state_figure(closed_loop, out, times, "Burgers: PINN-PCE SMPC closed loop")


def fig_kdv_control(closed_loop: PathLike, out: Sequence[PathLike],
                    times: Sequence[float] = (0.5, 1.0, 1.5)) -> list[Path]:
    """fig:kdv_control: U(t); insets at t = 0.5, 1.0, 1.5 s with E[u] (blue) and the relative
    error to the reference (orange, log scale)."""
    return control_state_figure(closed_loop, out, times, "KdV: PINN-PCE SMPC closed loop")
