"""Navier–Stokes (Taylor–Green) figures: fig:NS_pce_validation, fig:NS_control_performance,
fig:NS_controlled_mean, fig:NS_tracking_error_fields.

Inputs (docs/INTERFACES.md; dataset names below are what is read, first match wins):

* ``validation`` (``results/ns/validation/validation.h5``, ``pinnpce.stages.validate``):
  the Monte Carlo times ``amplitude_t (nt_mc,)`` and the Taylor–Green amplitude
  moments A(t) = ⟨(u, v), φ⟩/⟨φ, φ⟩ of the PINN-PCE and of Monte Carlo of the same
  PINN: ``amplitude_pce_mean``, ``amplitude_pce_std``, ``amplitude_mc_mean``,
  ``amplitude_mc_std`` (each ``(nt_mc,)``, MC seed-averaged), optionally the seeded
  runs ``amplitude_mc_mean_runs``/``amplitude_mc_std_runs (S, nt_mc)`` and the attrs
  ``mc_mean_rel``/``mc_std_rel`` (over the horizon, shown in the legend).
* ``decay`` (``results/ns/decay/decay.h5``): as for fig:pce_decay.
* ``closed_loop`` (``results/ns/smpc/closed_loop.h5``): ``t (nt,)``,
  ``amplitude_reference``, ``amplitude_mean`` (controlled mean),
  ``amplitude_uncontrolled`` (uncontrolled mean), optional ``amplitude_std`` and
  ``amplitude_uncontrolled_std``, the applied ``control (n_steps,)`` (held from
  ``control_t``), optional ``tracking_error`` / ``tracking_error_uncontrolled``
  ``(nt,)`` = E[(A − A_ref)²](t); for the field figures the grid ``x (nx,)``,
  ``y (ny,)`` (from the closed loop, else from ``results/ns/pce/fields.h5``) and
  either ``mean_fields (2, nt, nx, ny)`` (controlled E[u], E[v]) with
  ``reference_fields (2, nt, nx, ny)``, or, without them, the amplitudes times the
  Taylor–Green mode φ = (−sin y cos x, sin x cos y): exact for this forcing, which
  keeps the mode (eqs. NS_fx, NS_fy, NS_amplitude), and stated in the figure.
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
    scalar_attr,
    times_in_grid,
    unavailable,
)
from pinnpce.plotting.control import control_steps
from pinnpce.plotting.decay import DECAY_REQUIRED, draw_decay
from pinnpce.plotting.field_panels import plot_field_grid

__all__ = [
    "expected_tracking_error", "fig_NS_control_performance", "fig_NS_controlled_mean",
    "fig_NS_pce_validation", "fig_NS_tracking_error_fields", "input_bounds",
    "taylor_green_mode",
]

VALIDATION_SERIES = {
    "pce_mean": ("amplitude_pce_mean",),
    "mc_mean": ("amplitude_mc_mean",),
    "pce_std": ("amplitude_pce_std",),
    "mc_std": ("amplitude_mc_std",),
}


def taylor_green_mode(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """φ = (−sin y cos x, sin x cos y) on the grid, ``(2, nx, ny)`` (index order [x, y])."""
    xx, yy = np.meshgrid(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64),
                         indexing="ij")
    return np.stack([-np.sin(yy) * np.cos(xx), np.sin(xx) * np.cos(yy)])


def _series(artifact: Artifact, names: Sequence[str], nt: int) -> np.ndarray | None:
    name = first_present(artifact, names)
    if name is None:
        return None
    values = np.asarray(artifact[name], dtype=np.float64).reshape(-1)
    if values.shape != (nt,):
        raise ArtifactError(f"{artifact.path}: dataset {name!r} has shape {values.shape}, "
                            f"expected ({nt},) like 't'")
    return values


def expected_tracking_error(mean: np.ndarray, reference: np.ndarray,
                            std: np.ndarray | None) -> np.ndarray:
    """E[(A − A_ref)²](t) = (E[A] − A_ref)² + Var A (Var A taken 0 when ``std`` is None).

    ``mean``, ``reference``, ``std``: ``(nt,)`` E[A], A_ref and the std of A over time;
    returns ``(nt,)``.
    """
    variance = 0.0 if std is None else std**2
    return (mean - reference) ** 2 + variance


def _mc_samples(art: Artifact) -> int | None:
    """Monte Carlo samples per run: attr ``mc_samples`` or the producing config's
    ``validate.mc_samples`` (provenance)."""
    value = art.attrs.get("mc_samples")
    if value is None:
        config = art.provenance.get("config") if isinstance(art.provenance, dict) else None
        validate = config.get("validate") if isinstance(config, dict) else None
        value = validate.get("mc_samples") if isinstance(validate, dict) else None
    try:
        return int(value) if value is not None else None
    except (TypeError, ValueError):
        return None


def fig_NS_pce_validation(validation: PathLike, decay: PathLike, out: Sequence[PathLike],
                          order: int | None = None) -> list[Path]:
    """fig:NS_pce_validation: (a) mean amplitude PCE vs MC, (b) std PCE vs MC, (c) relative
    PCE-vs-MC discrepancies |PCE − MC|/|MC| over t (each seeded MC run thin, their average
    bold), (d) coefficient-norm decay with the operational order P dashed."""
    art = load(validation, "validation")
    time_name = first_present(art, ("amplitude_t", "mc_t", "t"))
    if time_name is None:
        raise ArtifactError(f"{art.path}: validation artifact has no amplitude_t/mc_t/t; "
                            "rerun the validate rule (snakemake results/ns/validation/"
                            "validation.h5)")
    t = np.asarray(art[time_name], dtype=np.float64).reshape(-1)
    series = {key: _series(art, names, len(t)) for key, names in VALIDATION_SERIES.items()}
    n_mc = _mc_samples(art)
    fig, axes = new_figure(9.0, 6.6, nrows=2, ncols=2)
    (ax_a, ax_b), (ax_c, ax_d) = axes
    _moment_panels(ax_a, ax_b, t, series, n_mc, validation)
    _discrepancy_panel(ax_c, art, t, series, validation)
    decay_art = load(decay, "decay", DECAY_REQUIRED)
    draw_decay(ax_d, decay_art, order=order)
    ax_d.set_title("(d) decay of the PCE coefficient norms")
    return save_figure(fig, out)


def _moment_panels(ax_a: Any, ax_b: Any, t: np.ndarray,
                   series: dict[str, np.ndarray | None], n_mc: int | None,
                   validation: PathLike) -> None:
    """Panels (a) and (b): the PCE and Monte Carlo mean and std of the amplitude, each
    ``(nt,)`` over ``t (nt,)``."""
    for ax, moment, label in ((ax_a, "mean", "E[A](t)"), (ax_b, "std", "Std[A](t)")):
        pce_values, mc_values = series[f"pce_{moment}"], series[f"mc_{moment}"]
        if pce_values is None or mc_values is None:
            unavailable(ax, f"validation artifact lacks amplitude_pce_{moment} / "
                            f"amplitude_mc_{moment} (a Taylor–Green case only)", validation)
            continue
        ax.plot(t, pce_values, "-", color=PRIMARY_COLOR, lw=1.5, label="PINN-PCE")
        ax.plot(t, mc_values, "--", color=REFERENCE_COLOR, lw=1.1,
                label="Monte Carlo of the same PINN"
                + (f" ({n_mc:,} samples)" if n_mc else ""))
        ax.set_xlabel("t")
        ax.set_ylabel(label)
        ax.legend(frameon=False)
    ax_a.set_title("(a) mean amplitude")
    ax_b.set_title("(b) standard deviation of the amplitude")


def _discrepancy_panel(ax: Any, art: Artifact, t: np.ndarray,
                       series: dict[str, np.ndarray | None], validation: PathLike) -> None:
    """Panel (c): |PCE − MC|/|MC| of the amplitude mean and std over ``t (nt,)``, thin for
    each seeded run (``amplitude_mc_<moment>_runs (n_runs, nt)``), bold for their average."""
    drawn = False
    for moment, color in (("mean", PRIMARY_COLOR), ("std", SECONDARY_COLOR)):
        pce_values, mc_values = series[f"pce_{moment}"], series[f"mc_{moment}"]
        if pce_values is None or mc_values is None:
            continue
        runs_name = f"amplitude_mc_{moment}_runs"
        if runs_name in art.datasets:
            runs = np.asarray(art[runs_name], dtype=np.float64)
            if runs.ndim == 2 and runs.shape[1] == len(t):
                with np.errstate(divide="ignore", invalid="ignore"):
                    per_run = np.abs(pce_values[None] - runs) / np.abs(runs)
                for row in per_run:
                    keep = np.isfinite(row) & (row > 0)
                    ax.semilogy(t[keep], row[keep], color=color, lw=0.4, alpha=0.35)
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = np.abs(pce_values - mc_values) / np.abs(mc_values)
        keep = np.isfinite(relative) & (relative > 0)
        overall = scalar_attr(art, f"mc_{moment}_rel")
        ax.semilogy(t[keep], relative[keep], color=color, lw=1.4,
                    label=f"{moment}, seed-averaged MC"
                    + (f" (over the horizon: {overall:.3g})" if overall is not None else ""))
        drawn = True
    if drawn:
        ax.set_xlabel("t")
        ax.set_ylabel("|PCE − MC| / |MC|")
        ax.legend(frameon=False, fontsize=7)
    else:
        unavailable(ax, "no PCE and MC amplitude series to compare", validation)
    ax.set_title("(c) relative PCE-vs-MC discrepancy (thin: each seeded run)")


def _closed_loop_series(art: Artifact) -> dict[str, Any]:
    t = np.asarray(art["t"], dtype=np.float64)
    names = {
        "reference": ("amplitude_reference",), "controlled": ("amplitude_mean",),
        "uncontrolled": ("amplitude_uncontrolled",), "controlled_std": ("amplitude_std",),
        "uncontrolled_std": ("amplitude_uncontrolled_std",),
        "error": ("tracking_error",), "error_uncontrolled": ("tracking_error_uncontrolled",),
    }
    return {"t": t, **{key: _series(art, candidates, len(t))
                       for key, candidates in names.items()}}


def input_bounds(art: Artifact) -> list[float]:
    """The input bounds [lower, upper] from attrs ``settings.input_bounds`` (or the attrs
    ``control_lower``/``control_upper``); ``[]`` when unbounded."""
    settings = art.attrs.get("settings")
    bounds = settings.get("input_bounds") if isinstance(settings, dict) else None
    if isinstance(bounds, list | tuple) and len(bounds) == 2:
        return [float(b) for b in bounds if b is not None and np.isfinite(float(b))]
    return [v for v in (scalar_attr(art, "control_lower"), scalar_attr(art, "control_upper"))
            if v is not None]


def fig_NS_control_performance(closed_loop: PathLike, out: Sequence[PathLike]) -> list[Path]:
    """fig:NS_control_performance: (a) reference, uncontrolled mean and controlled mean
    amplitude (±1 std bands where stored), (b) receding-horizon input a(t), (c) expected
    tracking error E[(A − A_ref)²](t) with and without control (log scale)."""
    art = load(closed_loop, "closed_loop", ("t", "control", "amplitude_reference",
                                            "amplitude_mean"))
    s = _closed_loop_series(art)
    fig, (ax_a, ax_b, ax_c) = new_figure(11.0, 3.5, ncols=3)
    _amplitude_panel(ax_a, s)
    edges, values = control_steps(art)
    ax_b.stairs(values, edges, color=PRIMARY_COLOR, lw=1.3, baseline=None)
    ax_b.axhline(0.0, color="0.7", lw=0.6)
    for value in input_bounds(art):
        ax_b.axhline(value, color="0.4", ls=":", lw=0.9)
    ax_b.set_xlabel("t")
    ax_b.set_ylabel("a(t)")
    ax_b.set_title(f"(b) control input, range [{values.min():.3g}, {values.max():.3g}]")
    _tracking_error_panel(ax_c, s)
    return save_figure(fig, out)


def _amplitude_panel(ax: Any, s: dict[str, Any]) -> None:
    """Panel (a): A_ref and the uncontrolled and controlled mean amplitude of the
    :func:`_closed_loop_series` ``s`` (±1 std bands where stored)."""
    t = s["t"]
    ax.plot(t, s["reference"], "-", color=REFERENCE_COLOR, lw=1.2, label="A_ref")
    for key, color, label in (("uncontrolled", SECONDARY_COLOR, "uncontrolled mean"),
                              ("controlled", PRIMARY_COLOR, "controlled mean")):
        if s[key] is None:
            continue
        ax.plot(t, s[key], "--" if key == "uncontrolled" else "-", color=color, lw=1.3,
                label=label)
        std = s[f"{key}_std"]
        if std is not None:
            ax.fill_between(t, s[key] - std, s[key] + std, color=color, alpha=0.2, lw=0)
    ax.set_xlabel("t")
    ax.set_ylabel("vortex amplitude A(t)")
    ax.set_title("(a) amplitude")
    ax.legend(frameon=False)


def _tracking_error_panel(ax: Any, s: dict[str, Any]) -> None:
    """Panel (c): E[(A − A_ref)²](t) with and without control (stored, else
    :func:`expected_tracking_error` of the :func:`_closed_loop_series` ``s``), log scale."""
    t = s["t"]
    errors = {
        "with control": s["error"] if s["error"] is not None else expected_tracking_error(
            s["controlled"], s["reference"], s["controlled_std"]),
        "without control": s["error_uncontrolled"] if s["error_uncontrolled"] is not None
        else (expected_tracking_error(s["uncontrolled"], s["reference"], s["uncontrolled_std"])
              if s["uncontrolled"] is not None else None),
    }
    for (label, error), color in zip(errors.items(), (PRIMARY_COLOR, SECONDARY_COLOR),
                                     strict=True):
        if error is None:
            continue
        keep = error > 0
        ax.semilogy(t[keep], error[keep], color=color, lw=1.3, label=label)
    ax.set_xlabel("t")
    ax.set_ylabel("E[(A − A_ref)²]")
    ax.set_title("(c) expected tracking error")
    ax.legend(frameon=False)


def _controlled_fields(art: Artifact, indices: list[int], x: np.ndarray, y: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, str]:
    """Controlled mean and reference velocity ``(2, n_times, nx, ny)`` at ``indices``."""
    if "mean_fields" in art.datasets and "reference_fields" in art.datasets:
        mean = np.asarray(art["mean_fields"], dtype=np.float64)[:2, indices]
        reference = np.asarray(art["reference_fields"], dtype=np.float64)[:2, indices]
        return mean, reference, ""
    phi = taylor_green_mode(x, y)
    amplitude = np.asarray(art["amplitude_mean"], dtype=np.float64)[indices]
    amplitude_ref = np.asarray(art["amplitude_reference"], dtype=np.float64)[indices]
    mean = amplitude[None, :, None, None] * phi[:, None]
    reference = amplitude_ref[None, :, None, None] * phi[:, None]
    return mean, reference, "fields = amplitude × Taylor–Green mode (the forcing keeps the mode)"


def _ns_field_figure(closed_loop: PathLike, fields: PathLike | None, out: Sequence[PathLike],
                     times: Sequence[float], error: bool) -> list[Path]:
    art = load(closed_loop, "closed_loop", ("t",))
    if not ("mean_fields" in art.datasets and "reference_fields" in art.datasets):
        missing = [n for n in ("amplitude_mean", "amplitude_reference") if n not in art.datasets]
        if missing:
            raise ArtifactError(
                f"{art.path}: closed_loop has neither mean_fields/reference_fields nor the "
                f"amplitudes {missing}; rerun the smpc rule (snakemake "
                "results/ns/smpc/closed_loop.h5)")
    if "x" in art.datasets and "y" in art.datasets:
        x, y = np.asarray(art["x"]), np.asarray(art["y"])
    elif fields is not None:
        grid = load(fields, "pce_fields", ("x", "y"))
        x, y = np.asarray(grid["x"]), np.asarray(grid["y"])
    else:
        raise ArtifactError(f"{art.path}: closed_loop has no x/y grid and no fields artifact "
                            "was given to take it from")
    t = np.asarray(art["t"], dtype=np.float64)
    indices = nearest_time_indices(t, times_in_grid(t, times, Path(closed_loop)),
                                   Path(closed_loop))
    mean, reference, note = _controlled_fields(art, indices, x, y)
    if error:
        rows = [("|E[u] − u_ref|", np.abs(mean[0] - reference[0])),
                ("|E[v] − v_ref|", np.abs(mean[1] - reference[1]))]
        cmap = "magma"
    else:
        rows = [("E[u] controlled", mean[0]), ("E[v] controlled", mean[1])]
        cmap = "RdBu_r"
    return plot_field_grid(x, y, t[indices], rows, out, cmap=cmap,
                           symmetric=None if not error else False, suptitle=note or None)


def fig_NS_controlled_mean(closed_loop: PathLike, out: Sequence[PathLike],
                           times: Sequence[float] = (1.0, 3.0, 5.0),
                           fields: PathLike | None = None) -> list[Path]:
    """fig:NS_controlled_mean: controlled E[u] (top row) and E[v] (bottom) at t = 1, 3, 5;
    the grid from ``fields`` (``fields.h5``) when the closed loop stores none."""
    return _ns_field_figure(closed_loop, fields, out, times, error=False)


def fig_NS_tracking_error_fields(closed_loop: PathLike, out: Sequence[PathLike],
                                 times: Sequence[float] = (1.0, 3.0, 5.0),
                                 fields: PathLike | None = None) -> list[Path]:
    """fig:NS_tracking_error_fields: |E[u] − u_ref| (top) and |E[v] − v_ref| (bottom) at
    t = 1, 3, 5 (absolute errors: the velocities have zero crossings)."""
    return _ns_field_figure(closed_loop, fields, out, times, error=True)
