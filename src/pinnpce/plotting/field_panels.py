"""Rows × times panels of 2D fields (the Navier–Stokes figures' 2×3 layout)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinnpce.plotting.common import PathLike, new_figure, save_figure

__all__ = ["plot_field_grid"]


def plot_field_grid(
    x: np.ndarray, y: np.ndarray, times: np.ndarray,
    rows: Sequence[tuple[str, np.ndarray]], out: Sequence[PathLike], cmap: str = "RdBu_r",
    symmetric: bool | None = None, suptitle: str | None = None,
) -> list[Path]:
    """One row per field, one column per time, a shared colour bar per row.

    Args:
        x: ``(nx,)``, y: ``(ny,)`` grid; times: ``(n_times,)`` column titles.
        rows: ``(label, values (n_times, nx, ny))`` with spatial index order ``[x, y]``.
        symmetric: colour limits ±max|values| (default: when a row has both signs).
        suptitle: a line above the panels (e.g. how the fields were obtained).
    """
    n_rows, n_cols = len(rows), len(times)
    fig, axes = new_figure(3.0 * n_cols + 0.8, 2.7 * n_rows, nrows=n_rows, ncols=n_cols,
                           squeeze=False, sharex=True, sharey=True)
    for r, (label, values) in enumerate(rows):
        values = np.asarray(values, dtype=np.float64)
        both_signs = bool(np.nanmin(values) < 0 < np.nanmax(values))
        if symmetric if symmetric is not None else both_signs:
            limit = float(np.nanmax(np.abs(values))) or 1.0
            vmin, vmax = -limit, limit
        else:
            vmin, vmax = float(np.nanmin(values)), float(np.nanmax(values))
            if vmin == vmax:
                vmax = vmin + 1e-12
        mesh = None
        for c in range(n_cols):
            ax = axes[r, c]
            mesh = ax.pcolormesh(x, y, values[c].T, shading="auto", cmap=cmap,
                                 vmin=vmin, vmax=vmax, rasterized=True)
            ax.set_aspect("equal")
            ax.set_title(f"{label}, t = {times[c]:.3g}")
            if r == n_rows - 1:
                ax.set_xlabel("x")
            if c == 0:
                ax.set_ylabel("y")
        fig.colorbar(mesh, ax=list(axes[r]), shrink=0.9, label=label)
    if suptitle:
        fig.suptitle(suptitle, fontsize=8)
    return save_figure(fig, out)
