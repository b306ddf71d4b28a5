"""Figures every case gets: its forward moments against the reference, its controlled state.

Not in the paper (the paper's cases have their own figures, fig:Burgers_analysis,
fig:NS_forward_mean, fig:Burgers_control, ...; these are drawn for every case, a new
one included, from the same artifacts):

* :func:`fig_forward_case` (``fig_forward_<case>``): the PINN-PCE mean E[w] and standard
  deviation Std[w] of the first component against the reference moments (the
  high-fidelity solutions at the same N_s Gauss nodes, same quadrature) at three times.
  A 1D case: (a) E[w](x) PINN-PCE (solid) with the band E ± 2 Std, reference mean
  (dotted); (b) Std[w](x) PINN-PCE (solid) and reference (dotted). A 2D case: rows E[w]
  PINN-PCE, E[w] reference, Std[w] PINN-PCE, Std[w] reference, one column per time.
  Inputs ``pce_fields`` and ``reference_fields`` (``t (nt,)``, ``x (nx,)``[, ``y (ny,)``],
  ``mean``, ``std`` ``(n_comp, nt, *space)``).
* :func:`fig_controlled_case` (``fig_controlled_<case>``): the closed loop of the smpc
  stage. A field state (``x`` and ``mean (K+1, nx)`` in the artifact): the applied input
  with insets of E[u] and u_ref at the report times (the layout of fig:Burgers_control,
  :mod:`pinnpce.plotting.control`). A mode-amplitude state (``amplitude_mean (K+1,)``):
  (a) E[A](t) ± 2 Std[A] controlled, the uncontrolled E[A] and the reference A_ref(t),
  (b) the applied input.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinnpce.io import ArtifactError
from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    REFERENCE_COLOR,
    SECONDARY_COLOR,
    PathLike,
    load,
    nearest_time_indices,
    new_figure,
    save_figure,
    times_in_grid,
)
from pinnpce.plotting.control import control_state_figure, control_steps
from pinnpce.plotting.field_panels import plot_field_grid
from pinnpce.plotting.forward import TIME_COLORS, relative_l2_over_space

__all__ = ["fig_controlled_case", "fig_forward_case", "forward_times"]

_MOMENTS = ("t", "x", "mean", "std")


def forward_times(t: np.ndarray) -> list[float]:
    """Three times of the forward figure: T/3, 2T/3 and T of the grid ``t (nt,)``."""
    t = np.asarray(t, dtype=np.float64)
    return [float(t[0] + (t[-1] - t[0]) * k / 3.0) for k in (1, 2, 3)]


def fig_forward_case(fields: PathLike, reference: PathLike, out: Sequence[PathLike],
                     case: str) -> list[Path]:
    """The forward figure of the module docstring for ``case``."""
    pce = load(fields, "pce_fields", _MOMENTS)
    ref = load(reference, "reference_fields", _MOMENTS)
    for name in ("t", "x", "y"):
        if (name in pce.datasets) != (name in ref.datasets) or (
                name in pce.datasets and (pce[name].shape != ref[name].shape
                                          or not np.allclose(pce[name], ref[name]))):
            raise ArtifactError(f"{fields} and {reference}: grids differ in {name!r}; rerun "
                                f"both with the same {case}.grid")
    component = str(list(pce.attrs.get("components", ["u"]))[0])
    t = np.asarray(pce["t"], dtype=np.float64)
    indices = nearest_time_indices(t, forward_times(t), Path(fields))
    mean, std = np.asarray(pce["mean"][0]), np.asarray(pce["std"][0])
    ref_mean, ref_std = np.asarray(ref["mean"][0]), np.asarray(ref["std"][0])
    error = relative_l2_over_space(mean, ref_mean)
    worst = f"max over t of the rel. L² error of the mean: {np.nanmax(error):.3g}" if np.any(
        np.isfinite(error)) else "rel. L² error of the mean: not defined (zero reference)"
    if "y" in pce.datasets:
        shown = t[indices]
        rows = [(f"E[{component}] PINN-PCE", mean[indices]),
                (f"E[{component}] reference", ref_mean[indices]),
                (f"Std[{component}] PINN-PCE", std[indices]),
                (f"Std[{component}] reference", ref_std[indices])]
        return plot_field_grid(np.asarray(pce["x"]), np.asarray(pce["y"]), shown, rows, out,
                               cmap="viridis",
                               suptitle=f"{case}: PINN-PCE moments vs reference moments "
                                        f"(same N_s Gauss nodes); {worst}")
    x = np.asarray(pce["x"], dtype=np.float64)
    fig, (ax_mean, ax_std) = new_figure(11.0, 4.2, ncols=2)
    for k, i in enumerate(indices):
        color = TIME_COLORS[k % len(TIME_COLORS)]
        ax_mean.fill_between(x, mean[i] - 2 * std[i], mean[i] + 2 * std[i], color=color,
                             alpha=0.15, lw=0)
        ax_mean.plot(x, mean[i], "-", color=color, lw=1.5, label=f"t = {t[i]:.3g}")
        ax_mean.plot(x, ref_mean[i], ":", color=REFERENCE_COLOR, lw=1.2,
                     label="reference (dotted)" if k == 0 else None)
        ax_std.plot(x, std[i], "-", color=color, lw=1.5, label=f"t = {t[i]:.3g}")
        ax_std.plot(x, ref_std[i], ":", color=REFERENCE_COLOR, lw=1.2,
                    label="reference (dotted)" if k == 0 else None)
    ax_mean.set_title(f"(a) E[{component}] PINN-PCE, band ± 2 Std", fontsize=9)
    ax_std.set_title(f"(b) Std[{component}]", fontsize=9)
    for ax, label in ((ax_mean, f"E[{component}]"), (ax_std, f"Std[{component}]")):
        ax.set_xlabel("x")
        ax.set_ylabel(label)
        ax.legend(frameon=False, fontsize=7)
    fig.suptitle(f"{case}: PINN-PCE moments vs reference moments (same N_s Gauss nodes); "
                 f"{worst}", fontsize=9)
    return save_figure(fig, out)


def fig_controlled_case(closed_loop: PathLike, out: Sequence[PathLike], case: str,
                        times: Sequence[float] | None = None) -> list[Path]:
    """The controlled-state figure of the module docstring; ``times``: the insets' times
    of a field state (``<case>.smpc.report_times``; default three times over the loop)."""
    art = load(closed_loop, "closed_loop", ("t", "control"))
    t = np.asarray(art["t"], dtype=np.float64)
    if "amplitude_mean" not in art.datasets:
        shown = times_in_grid(t, times, Path(closed_loop)) if times else forward_times(t)
        return control_state_figure(closed_loop, out, shown,
                               f"{case}: PINN-PCE SMPC closed loop (controlled state)")
    mean = np.asarray(art["amplitude_mean"], dtype=np.float64).reshape(-1)
    fig, (ax_state, ax_input) = new_figure(11.0, 4.2, ncols=2)
    if "amplitude_std" in art.datasets:
        std = np.asarray(art["amplitude_std"], dtype=np.float64).reshape(-1)
        ax_state.fill_between(t, mean - 2 * std, mean + 2 * std, color=PRIMARY_COLOR,
                              alpha=0.2, lw=0, label="± 2 Std[A]")
    ax_state.plot(t, mean, "-", color=PRIMARY_COLOR, lw=1.5, label="E[A] controlled")
    if "amplitude_uncontrolled" in art.datasets:
        ax_state.plot(t, np.asarray(art["amplitude_uncontrolled"]).reshape(-1), "-.",
                      color=SECONDARY_COLOR, lw=1.2, label="E[A] uncontrolled")
    if "amplitude_reference" in art.datasets:
        ax_state.plot(t, np.asarray(art["amplitude_reference"]).reshape(-1), "--",
                      color=REFERENCE_COLOR, lw=1.2, label="A_ref")
    ax_state.set_xlabel("t")
    ax_state.set_ylabel("mode amplitude A")
    ax_state.set_title("(a) controlled mode amplitude", fontsize=9)
    ax_state.legend(frameon=False, fontsize=7)
    edges, values = control_steps(art)
    columns = values.reshape(len(values), -1)
    for k in range(columns.shape[1]):
        ax_input.stairs(columns[:, k], edges, baseline=None, lw=1.2,
                        color=REFERENCE_COLOR if columns.shape[1] == 1 else f"C{k % 10}")
    ax_input.set_xlabel("t")
    ax_input.set_ylabel("applied input (piecewise constant)")
    ax_input.set_title("(b) control input", fontsize=9)
    fig.suptitle(f"{case}: PINN-PCE SMPC closed loop (controlled state)", fontsize=9)
    return save_figure(fig, out)
