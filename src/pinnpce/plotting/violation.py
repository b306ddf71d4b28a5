"""fig_violation_rates_<case>: closed-loop chance-constraint violations against δ and over time.

A chance constraint P[C_j z_k ≤ b_j] ≥ 1 − δ (tightened with the PCE moments,
eq. smpc_chance_tightened) holds in closed loop when, at every step k and for
every row j, the fraction of true-ξ plant trajectories with C_j z_k > b_j stays at
or below δ. That per-step fraction (max over rows) is what panel (a) draws over
time, for the closed loop with the tightened constraint and the one with the
nominal (untightened) constraint; the line at δ is what is allowed. Panel (b)
draws the violation rate, max over steps and rows of that fraction (the smpc
stage's ``violation_rate``, ``pinnpce.smpc.experiments.metrics.violation_rates``), against δ
with the diagonal rate = δ.

Input: the ``closed_loop`` artifact (``results/<case>/smpc/closed_loop.h5``,
layout in ``pinnpce.stages.smpc``): ``t (K+1,)``, ``constraint_bounds (q,)``,
``constrained_rows_true (B, K+1, q)`` (C z of every true draw) and the same with
suffix ``_untightened`` and, where the run had ε_P > 0, ``_eps0`` (the loop tightened
with ε_P = 0: Φ⁻¹(1 − δ)σ alone, so what the PINN error margin adds is visible);
attrs ``delta``, ``violation_rate``, ``violation_rate_untightened``,
``violation_rate_eps0``, ``n_plant_samples``, ``constraint_labels``. A δ sweep
is drawn from the datasets ``deltas (n_δ,)``, ``violation_rate (n_δ,)`` and
optionally ``violation_rate_untightened (n_δ,)`` when the artifact has them; without
a sweep panel (b) shows the configured δ and says so; a variant the sweep lacks (ε_P = 0)
is drawn as its one point at the configured δ. A case whose SMPC has no chance
constraint renders panels saying so.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.io import Artifact
from pinnpce.plotting.common import (
    PRIMARY_COLOR,
    REFERENCE_COLOR,
    SECONDARY_COLOR,
    TERTIARY_COLOR,
    PathLike,
    load,
    new_figure,
    save_figure,
    scalar_attr,
    unavailable,
)

__all__ = ["fig_violation_rates", "per_step_violation"]

_VARIANTS = (("", "tightened (PCE moments, eq. smpc_chance_tightened)", PRIMARY_COLOR, "o-"),
             ("_untightened", "untightened (nominal constraint)", SECONDARY_COLOR, "s--"),
             ("_eps0", "tightened with ε_P = 0 (no PINN error margin)", TERTIARY_COLOR, "^-."))


def per_step_violation(rows_true: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Fraction of draws with C_j z_k > b_j, max over rows j -> ``(K+1,)``.

    ``rows_true``: ``(B, K+1, q)`` the q constrained rows C z_k of B true-ξ draws at steps
    0..K; ``bounds``: ``(q,)`` the b_j.
    """
    violated = np.asarray(rows_true) > np.asarray(bounds)[None, None, :]
    return violated.mean(axis=0).max(axis=-1)


def _per_step_panel(ax: Any, art: Artifact, delta: float | None, source: PathLike) -> None:
    if "constraint_bounds" not in art.datasets or "constrained_rows_true" not in art.datasets:
        unavailable(ax, "closed_loop has no constrained_rows_true / constraint_bounds: the "
                        "SMPC of this case sets no chance constraint", source)
        return
    t = np.asarray(art["t"], dtype=np.float64)
    bounds = np.asarray(art["constraint_bounds"], dtype=np.float64).reshape(-1)
    for suffix, label, color, _ in _VARIANTS:
        name = f"constrained_rows_true{suffix}"
        if name not in art.datasets:
            continue
        fraction = per_step_violation(art[name], bounds)
        # t_0 is the measured initial state, not a prediction: the rate counts t_1..t_K
        ax.step(t[1:], fraction[1:], where="post", color=color, lw=1.2, label=label)
    if delta is not None:
        ax.axhline(delta, color=REFERENCE_COLOR, ls=":", lw=1.0, label=f"δ = {delta:g}")
    ax.set_xlabel("t")
    ax.set_ylabel("fraction of true-ξ draws violating (max over rows)")
    labels = art.attrs.get("constraint_labels")
    ax.set_title("(a) per-step violations" + (f": {', '.join(map(str, labels))}"
                                               if isinstance(labels, list) and labels else ""))
    low, high = ax.get_ylim()
    ax.set_ylim(-0.02 * max(high, 1e-3), high)  # a rate of 0 stays visible above the axis
    ax.legend(frameon=False, fontsize=7)


def fig_violation_rates(closed_loop: PathLike, out: Sequence[PathLike], case: str
                        ) -> list[Path]:
    """(a) per-step violation fraction over time, (b) violation rate vs δ (module docstring)."""
    art = load(closed_loop, "closed_loop", ("t",))
    fig, (ax_t, ax) = new_figure(10.0, 4.0, ncols=2)
    fig.suptitle(f"{case}: closed-loop chance-constraint violations")
    delta = scalar_attr(art, "delta")
    _per_step_panel(ax_t, art, delta, closed_loop)
    ax.set_title("(b) violation rate (max over steps and rows) vs δ")
    drawn = _rates_against_delta(ax, art, delta, case, closed_loop)
    if drawn is None:
        return save_figure(fig, out)
    deltas, note = drawn
    top = max(float(np.max(deltas)) * 1.25, 1e-3)
    ax.plot([0, top], [0, top], ":", color=REFERENCE_COLOR, lw=1.0, label="rate = δ (allowed)")
    ax.set_xlim(0, top)
    ax.set_ylim(-0.02 * max(ax.get_ylim()[1], top), None)
    ax.set_xlabel("risk level δ")
    ax.set_ylabel("violation rate")
    n_samples = art.attrs.get("n_plant_samples")
    if n_samples:
        note = (note + "; " if note else "") + f"{int(n_samples)} true-ξ plant draws"
    if note:
        ax.text(0.02, 0.97, note, transform=ax.transAxes, ha="left", va="top", fontsize=7,
                color="0.35")
    ax.legend(frameon=False, loc="center right", fontsize=7)
    return save_figure(fig, out)


def _rates_against_delta(ax: Any, art: Artifact, delta: float | None, case: str,
                         closed_loop: PathLike) -> tuple[np.ndarray, str] | None:
    """Panel (b)'s data: each loop variant's violation rate against the swept ``deltas``
    (or at the one configured ``delta``); returns ``(deltas (n_δ,), note)``, or None where
    nothing can be drawn (the panel then says why)."""
    note = ""
    if "deltas" in art.datasets and "violation_rate" in art.datasets:
        deltas = np.asarray(art["deltas"], dtype=np.float64).reshape(-1)
        for suffix, label, color, style in _VARIANTS:
            name = f"violation_rate{suffix}"
            if name not in art.datasets:
                value = scalar_attr(art, name)
                if value is not None and delta is not None:
                    ax.plot([delta], [value], style[0], color=color, ms=6,
                            label=f"{label}, configured δ")
                continue
            rates = np.asarray(art[name], dtype=np.float64).reshape(-1)
            if rates.shape != deltas.shape:
                unavailable(ax, f"{name} has shape {rates.shape}, deltas {deltas.shape}",
                            closed_loop)
                return None
            ax.plot(deltas, rates, style, color=color, ms=4, lw=1.2, label=label)
    else:
        rate = scalar_attr(art, "violation_rate")
        if delta is None or rate is None:
            unavailable(ax, f"closed_loop has no violation rates (delta/violation_rate): "
                            f"{case}.smpc sets no chance constraint", closed_loop)
            return None
        deltas = np.array([delta])
        for suffix, label, color, style in _VARIANTS:
            value = scalar_attr(art, f"violation_rate{suffix}")
            if value is not None:
                ax.plot([delta], [value], style[0], color=color, ms=6, label=label)
        note = f"one δ configured (no δ sweep in {case}.smpc)"
    return deltas, note
