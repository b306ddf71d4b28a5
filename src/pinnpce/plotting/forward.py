"""Forward-UQ figures: PINN-PCE moments against the reference (fig:Burgers_analysis,
fig:kdv_analysis, fig:NS_forward_mean, fig:NS_forward_std).

Inputs are the fixed layouts of docs/INTERFACES.md: ``pce_fields`` (``fields.h5``:
``t (nt,)``, ``x (nx,)``[, ``y (ny,)``], ``mean``, ``std`` ``(n_comp, nt, *space)``) and
``reference_fields`` (``reference.h5``, the same grid and datasets from the
high-fidelity solver at the same quadrature nodes).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinnpce.io import Artifact, ArtifactError
from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    SECONDARY_COLOR,
    PathLike,
    component_index,
    load,
    nearest_time_indices,
    new_figure,
    save_figure,
    times_in_grid,
)
from pinnpce.plotting.field_panels import plot_field_grid

__all__ = [
    "fig_Burgers_analysis", "fig_kdv_analysis", "fig_NS_forward_mean", "fig_NS_forward_std",
    "inset_error", "relative_l2_over_space",
]

FIELDS_REQUIRED = ("t", "x", "mean", "std")

#: Colours of the profiles at the shown times (not orange: the inset's error is orange).
TIME_COLORS = ("tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:cyan")


def relative_l2_over_space(estimate: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """‖e(t) − r(t)‖₂ / ‖r(t)‖₂ over space for each time -> ``(nt,)`` (NaN where r(t) = 0).

    ``estimate``, ``reference``: ``(nt, *space)`` one component on the same grid.

    The grid is uniform, so the ratio of discrete 2-norms equals the ratio of L²(Ω) norms
    by the (periodic) rectangle rule.
    """
    axes = tuple(range(1, estimate.ndim))
    numerator = np.sqrt(np.sum((estimate - reference) ** 2, axis=axes))
    denominator = np.sqrt(np.sum(reference**2, axis=axes))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(denominator > 0, numerator / denominator, np.nan)


def _check_same_grid(a: Artifact, b: Artifact, names: Sequence[str]) -> None:
    for name in names:
        if a[name].shape != b[name].shape or not np.allclose(a[name], b[name]):
            raise ArtifactError(
                f"{a.path} and {b.path}: grids differ in {name!r} "
                f"({a[name].shape} vs {b[name].shape}); rerun both with the same <case>.grid"
            )


def inset_error(t: np.ndarray, pce_mean: np.ndarray, ref_mean: np.ndarray,
                validation: PathLike | None) -> tuple[np.ndarray, str]:
    """The inset's relative L² error of the mean over space, ``(nt,)``, and its source.

    ``t``: ``(nt,)`` the fields' time grid; ``pce_mean``, ``ref_mean``: ``(nt, *space)`` the
    PINN-PCE and reference means of one component.

    The validate stage's ``mean_rel_l2_t`` (the metric ``<case>.pce.mean_rel_l2_max`` is its
    max: reference mean by the validate stage's fine Gauss rule) when ``validation`` is given
    and on the same time grid; otherwise :func:`relative_l2_over_space` against the
    reference artifact's N_s-node mean.
    """
    if validation is not None:
        art = load(validation, "validation")
        if "mean_rel_l2_t" in art.datasets and "t" in art.datasets:
            series = np.asarray(art["mean_rel_l2_t"], dtype=np.float64).reshape(-1)
            v_t = np.asarray(art["t"], dtype=np.float64).reshape(-1)
            if v_t.shape == t.shape and np.allclose(v_t, t):
                return series, "validate stage, fine Gauss rule"
    return relative_l2_over_space(pce_mean, ref_mean), "against the N_s-node reference mean"


def _forward_analysis(
    fields: PathLike, reference: PathLike, out: Sequence[PathLike], times: Sequence[float],
    title: str, component: str = "u", validation: PathLike | None = None,
) -> list[Path]:
    """Mean profiles of PINN-PCE (solid) and reference (dotted) at ``times``; inset: the
    relative L² error of the mean over space as a function of time (:func:`inset_error`)."""
    pce = load(fields, "pce_fields", FIELDS_REQUIRED)
    ref = load(reference, "reference_fields", ("t", "x", "mean"))
    _check_same_grid(pce, ref, ("t", "x"))
    comp = component_index(pce, component)
    t, x = pce["t"], pce["x"]
    pce_mean, ref_mean = pce["mean"][comp], ref["mean"][comp]
    indices = nearest_time_indices(t, times_in_grid(t, times, Path(fields)), Path(fields))
    fig, ax = new_figure(6.4, 4.6)
    colors = [TIME_COLORS[k % len(TIME_COLORS)] for k in range(len(indices))]
    for k, (i, color) in enumerate(zip(indices, colors, strict=True)):
        ax.plot(x, pce_mean[i], "-", color=color, lw=1.6,
                label=f"PINN-PCE mean, t = {t[i]:.3g}" if k == 0 else f"t = {t[i]:.3g}")
        ax.plot(x, ref_mean[i], ":", color=color, lw=1.6,
                label="reference mean (dotted, same colour)" if k == 0 else None)
    ax.set_xlabel("x")
    ax.set_ylabel(f"E[{component}]")
    ax.set_title(title)
    # room above the profiles for the inset (the paper's layout), so it hides no data
    low, high = ax.get_ylim()
    ax.set_ylim(low, high + 0.9 * (high - low))
    ax.legend(loc="upper left", frameon=False, fontsize=7)
    error, source = inset_error(t, pce_mean, ref_mean, validation)
    inset = ax.inset_axes((0.60, 0.60, 0.37, 0.30))
    inset.plot(t, 100 * error, color=SECONDARY_COLOR, lw=1.2)
    if np.any(np.isfinite(error)):
        worst = int(np.nanargmax(error))
        inset.plot(t[worst], 100 * error[worst], "o", color=PRIMARY_COLOR, ms=3)
        inset.annotate(f"max {100 * error[worst]:.3g} %", (t[worst], 100 * error[worst]),
                       textcoords="offset points", xytext=(-40, -12), fontsize=7)
    inset.set_xlabel("t", fontsize=7)
    inset.set_ylabel("rel. L² error [%]", fontsize=7)
    inset.set_title(f"rel. L² error of the mean over x\n({source})", fontsize=6, pad=2)
    inset.tick_params(labelsize=6)
    return save_figure(fig, out)


def fig_Burgers_analysis(
    fields: PathLike, reference: PathLike, out: Sequence[PathLike],
    times: Sequence[float] = (1.0, 3.0, 5.0), validation: PathLike | None = None,
) -> list[Path]:
    """fig:Burgers_analysis: PINN-PCE mean vs analytical (Cole–Hopf) mean at t = 1, 3, 5 s;
    inset: time evolution of the relative L² error of the mean."""
    return _forward_analysis(fields, reference, out, times,
                             "Burgers: PINN-PCE mean vs reference mean", validation=validation)


def fig_kdv_analysis(
    fields: PathLike, reference: PathLike, out: Sequence[PathLike],
    times: Sequence[float] = (0.5, 1.0, 1.5), validation: PathLike | None = None,
) -> list[Path]:
    """fig:kdv_analysis: PINN-PCE mean vs reference mean at t = 0.5, 1.0, 1.5 s; inset: the
    relative L² error of the mean over time."""
    return _forward_analysis(fields, reference, out, times, "KdV: PINN-PCE mean vs reference mean",
                             validation=validation)


def _ns_moment_grid(
    fields: PathLike, out: Sequence[PathLike], times: Sequence[float], moment: str,
    label: str, cmap: str,
) -> list[Path]:
    pce = load(fields, "pce_fields", ("t", "x", "y", moment))
    indices = nearest_time_indices(pce["t"], times_in_grid(pce["t"], times, Path(fields)),
                                   Path(fields))
    rows = []
    for name in ("u", "v"):
        comp = component_index(pce, name)
        rows.append((f"{label}[{name}]", pce[moment][comp][indices]))
    return plot_field_grid(pce["x"], pce["y"], pce["t"][indices], rows, out, cmap=cmap)


def fig_NS_forward_mean(
    fields: PathLike, out: Sequence[PathLike], times: Sequence[float] = (1.0, 3.0, 5.0),
) -> list[Path]:
    """fig:NS_forward_mean: E[u] (top row) and E[v] (bottom row) at t = 1, 3, 5 (2×3 panels)."""
    return _ns_moment_grid(fields, out, times, "mean", "E", "RdBu_r")


def fig_NS_forward_std(
    fields: PathLike, out: Sequence[PathLike], times: Sequence[float] = (1.0, 3.0, 5.0),
) -> list[Path]:
    """fig:NS_forward_std: Std[u] (top row) and Std[v] (bottom row) at t = 1, 3, 5 (2×3)."""
    return _ns_moment_grid(fields, out, times, "std", "Std", "viridis")
