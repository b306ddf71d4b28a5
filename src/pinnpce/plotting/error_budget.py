"""fig_error_budget_<case>: the terms of Theorem lem:pce_truncation, the bound, the measured error.

The Theorem (eq. total_error_simplified) bounds the surrogate error in L²(D × Ξ):

    ‖w − ŵ_P‖ ≤ C_r P^{-r} + sqrt(2 N_P) [ C_quad N_s^{-κ} + M_α E_p ].

Input: the ``validation`` artifact (``results/<case>/validation/validation.h5``)
whose ``budget_*`` entries (attributes or scalar datasets, written by the
validate stage from :class:`pinnpce.analysis.error_budget.ErrorBudget`) are
drawn as horizontal bars on a log axis, each term as it enters the bound:

* ``budget_truncation`` (measured tail ‖w − w_P‖) and ``budget_truncation_fit``
  (C_r (1+P)^{-r} with the fitted r);
* sqrt(2 N_P) × ``budget_quadrature_max`` (max_α ‖e_{q,α}‖);
* sqrt(2 N_P) × ``budget_pinn_term`` (Λ E_p, a valid constant) and
  sqrt(2 N_P) × ``budget_pinn_term_paper`` (the paper's M_α E_p);
* ``budget_bound``, ``budget_bound_paper``, ``budget_bound_measured_terms``;

with the measured error ``budget_measured`` as a vertical line, so a bound bar
that ends left of the line fails. N_P is ``budget_n_terms``. Missing entries
are skipped and listed in the figure. Two more panels show how the terms were
estimated: (b) the truncation tail T_P = ‖w − w_P‖ against P
(``budget_truncation_by_order``, P = 0..K−1) with C_r (1+P)^{-r} (``budget_c_r``,
``budget_r``); (c) the quadrature error max_α ‖e_q,α‖ against N_s
(``budget_quadrature_n_nodes``, ``budget_quadrature_max_error``) with the fitted
C_quad N_s^{-κ} (``budget_c_quad``, ``budget_kappa``); the operational P and N_s dotted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.io import Artifact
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

__all__ = ["budget_bars", "fig_error_budget"]

#: (entry, label, multiplied by sqrt(2 N_P), colour)
_BARS = (
    ("truncation", "truncation ‖w − w_P‖ (measured tail)", False, PRIMARY_COLOR),
    ("truncation_fit", "truncation C_r (1+P)^{-r} (fitted r)", False, PRIMARY_COLOR),
    ("quadrature_max", "√(2N_P) · max_α ‖e_q,α‖ (quadrature)", True, "tab:green"),
    ("pinn_term", "√(2N_P) · Λ E_p (PINN, valid constant)", True, SECONDARY_COLOR),
    ("pinn_term_paper", "√(2N_P) · M_α E_p (PINN, paper's constant)", True, SECONDARY_COLOR),
    ("bound", "bound (measured truncation, Λ)", False, "0.35"),
    ("bound_paper", "bound, paper's form (C_r P^{-r}, M_α)", False, "0.55"),
    ("bound_measured_terms", "bound with measured projection terms", False, "0.75"),
)


def budget_value(artifact: Artifact, name: str) -> float | None:
    """``budget_<name>`` from the attributes or a scalar dataset (``None`` if absent)."""
    return scalar_attr(artifact, f"budget_{name}")


def budget_bars(artifact: Artifact) -> tuple[list[tuple[str, float, str]], list[str]]:
    """``([(label, value, colour), ...], [missing entry names])`` in the order of _BARS."""
    n_terms = budget_value(artifact, "n_terms")
    factor = math.sqrt(2.0 * n_terms) if n_terms else None
    bars, missing = [], []
    for name, label, scaled, color in _BARS:
        value = budget_value(artifact, name)
        if value is None or (scaled and factor is None):
            missing.append(f"budget_{name}" if value is None else "budget_n_terms")
            continue
        bars.append((label, value * factor if scaled and factor else value, color))
    return bars, missing


def _sweep(artifact: Artifact, x_name: str, y_name: str) -> tuple[np.ndarray, np.ndarray] | None:
    if x_name not in artifact.datasets or y_name not in artifact.datasets:
        return None
    x = np.asarray(artifact[x_name], dtype=np.float64).reshape(-1)
    y = np.asarray(artifact[y_name], dtype=np.float64).reshape(-1)
    keep = np.isfinite(y) & (y > 0)
    return (x[keep], y[keep]) if x.shape == y.shape and np.any(keep) else None


def _truncation_panel(ax: Any, artifact: Artifact, source: PathLike) -> None:
    """T_P = ‖w − w_P‖ against P with the Theorem's C_r (1+P)^{-r} and the operational P."""
    tail = (np.asarray(artifact["budget_truncation_by_order"], dtype=np.float64).reshape(-1)
            if "budget_truncation_by_order" in artifact.datasets else None)
    if tail is None or not np.any(tail > 0):
        unavailable(ax, "no budget_truncation_by_order", source)
        return
    orders = np.arange(len(tail), dtype=np.float64)
    keep = tail > 0
    ax.semilogy(orders[keep], tail[keep], "o-", color=PRIMARY_COLOR, ms=4,
                label="measured tail ‖w − w_P‖")
    c_r, r = budget_value(artifact, "c_r"), budget_value(artifact, "r")
    if c_r is not None and r is not None:
        ax.semilogy(orders, c_r * (1.0 + orders) ** (-r), "--", color="0.4",
                    label=f"C_r (1+P)^-r, r = {r:.3g}")
    order = budget_value(artifact, "order")
    if order is not None:
        ax.axvline(order, color=SECONDARY_COLOR, ls=":", lw=1.0, label=f"P = {order:g}")
    ax.set_xlabel("PCE order P")
    ax.set_ylabel("truncation error, L²(D × Ξ)")
    ax.set_title("(b) truncation term")
    ax.legend(frameon=False, fontsize=7)


def _quadrature_panel(ax: Any, artifact: Artifact, source: PathLike) -> None:
    """max_α ‖e_q,α‖ against N_s with the fitted C_quad N_s^{-κ} and the operational N_s."""
    sweep = _sweep(artifact, "budget_quadrature_n_nodes", "budget_quadrature_max_error")
    if sweep is None:
        unavailable(ax, "no budget_quadrature_n_nodes / budget_quadrature_max_error", source)
        return
    n_nodes, errors = sweep
    ax.loglog(n_nodes, errors, "o-", color="tab:green", ms=4, label="max_α ‖e_q,α‖ (measured)")
    c_quad, kappa = budget_value(artifact, "c_quad"), budget_value(artifact, "kappa")
    if c_quad is not None and kappa is not None:
        grid = np.geomspace(n_nodes.min(), n_nodes.max(), 30)
        ax.loglog(grid, c_quad * grid ** (-kappa), "--", color="0.4",
                  label=f"C_quad N_s^-κ, κ = {kappa:.3g}")
    operational = budget_value(artifact, "n_nodes")
    if operational is not None:
        ax.axvline(operational, color=SECONDARY_COLOR, ls=":", lw=1.0,
                   label=f"N_s = {operational:g}")
    ax.set_xticks(n_nodes, [f"{int(n)}" for n in n_nodes])
    ax.xaxis.set_minor_formatter("")
    ax.set_xlabel("Gauss nodes N_s")
    ax.set_ylabel("quadrature error, L²(D)")
    ax.set_title("(c) quadrature term")
    ax.legend(frameon=False, fontsize=7)


def fig_error_budget(validation: PathLike, out: Sequence[PathLike], case: str) -> list[Path]:
    """(a) horizontal log-scale bars of each term of the bound, the bounds and the measured
    L²(D × Ξ) error as a vertical line; (b) the truncation term against P; (c) the
    quadrature term against N_s (module docstring)."""
    artifact = load(validation, "validation")
    bars, missing = budget_bars(artifact)
    measured = budget_value(artifact, "measured")
    fig = new_figure(12.0, 4.6)[0]
    plt_close_first_axes(fig)
    grid = fig.add_gridspec(1, 3, width_ratios=(2.2, 1.0, 1.0))
    ax, ax_trunc, ax_quad = (fig.add_subplot(grid[0, k]) for k in range(3))
    order = budget_value(artifact, "order")
    n_nodes = budget_value(artifact, "n_nodes")
    title = f"{case}: error budget of Theorem lem:pce_truncation"
    if order is not None and n_nodes is not None:
        title += f" (P = {order:g}, N_s = {n_nodes:g})"
    fig.suptitle(title)
    ax.set_title("(a) terms, bounds and the measured error")
    _truncation_panel(ax_trunc, artifact, validation)
    _quadrature_panel(ax_quad, artifact, validation)
    positive = [(label, value, color) for label, value, color in bars if value > 0]
    if not positive:
        unavailable(ax, "validation artifact has no budget_* entries (run the validate stage "
                        "with the error budget enabled)", validation)
        return save_figure(fig, out)
    labels = [label for label, _, _ in positive][::-1]
    values = [value for _, value, _ in positive][::-1]
    colors = [color for _, _, color in positive][::-1]
    ax.barh(labels, values, color=colors, height=0.6)
    ax.set_xscale("log")
    for k, value in enumerate(values):
        ax.text(value, k, f" {value:.2e}", va="center", fontsize=7)
    if measured is not None and measured > 0:
        ax.axvline(measured, color=REFERENCE_COLOR, ls="--", lw=1.2,
                   label=f"measured ‖w − ŵ_P‖ = {measured:.2e}")
        ax.legend(loc="upper right", frameon=False, fontsize=7)
    low, high = min(values + [measured or min(values)]), max(values + [measured or 0])
    ax.set_xlim(low / 3.0, high * 30.0)
    ax.set_xlabel("L²(D × Ξ) norm")
    ax.grid(True, axis="x", which="both", lw=0.3, alpha=0.5)
    if missing:
        ax.text(0.99, 0.01, "not stored: " + ", ".join(missing), transform=ax.transAxes,
                ha="right", va="bottom", fontsize=6, color="0.4")
    return save_figure(fig, out)


def plt_close_first_axes(fig: Any) -> None:
    """Remove the single axes ``new_figure`` creates (the layout here is a gridspec)."""
    for axes in list(fig.axes):
        axes.remove()
