"""fig_sobol_<case>: Sobol indices of the field over time, PINN-PCE against pick-freeze.

Input: the ``validation`` artifact of a case with M > 1 uncertain parameters
(``results/<case>/validation/validation.h5``), written by the validate stage
(:mod:`pinnpce.analysis.sobol_study`): ``sobol_times (n_times,)``, ``sobol_pce_first``,
``sobol_pce_total``, ``sobol_reference_first``, ``sobol_reference_total``, ``sobol_mc_first``,
``sobol_mc_total`` and their ``_halfwidth`` ``(M, n_times)``, attribute ``sobol_parameters``.
Panel (a) the first-order indices S_i(t), (b) the total indices S_{T,i}(t): per parameter the
PINN-PCE index (line, markers), the closed form's projection (hollow markers) and the
pick-freeze Monte Carlo estimate of the closed form with its 95 % interval (error bars).
The indices are space-aggregated (share of Σ_c ∫_Ω Var w_c(x, t) dx).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinnpce.plotting.common import PathLike, load, new_figure, save_figure

__all__ = ["fig_sobol_case"]

_REQUIRED = ("sobol_times", "sobol_pce_first", "sobol_pce_total", "sobol_reference_first",
             "sobol_reference_total", "sobol_mc_first", "sobol_mc_total",
             "sobol_mc_first_halfwidth", "sobol_mc_total_halfwidth")


def fig_sobol_case(validation: PathLike, out: Sequence[PathLike], case: str) -> list[Path]:
    """Draw ``fig_sobol_<case>`` from ``validation.h5`` (module docstring) into ``out``."""
    art = load(validation, "validation", _REQUIRED)
    times = np.asarray(art["sobol_times"])
    names = list(art.attrs.get("sobol_parameters")
                 or [f"xi_{k + 1}" for k in range(art["sobol_pce_first"].shape[0])])
    fig, axes = new_figure(11.0, 3.8, ncols=2, sharey=True)
    colors = [f"C{k}" for k in range(len(names))]
    for ax, kind, title in zip(axes, ("first", "total"), ("(a) first-order S_i(t)",
                                                          "(b) total S_T,i(t)"), strict=True):
        pce_idx, ref_idx = art[f"sobol_pce_{kind}"], art[f"sobol_reference_{kind}"]
        mc_idx, half = art[f"sobol_mc_{kind}"], art[f"sobol_mc_{kind}_halfwidth"]
        shift = 0.01 * (float(np.ptp(times)) or 1.0)
        for k, (name, color) in enumerate(zip(names, colors, strict=True)):
            ax.plot(times, pce_idx[k], "o-", color=color, label=f"{name}: PINN-PCE")
            ax.plot(times, ref_idx[k], "s", mfc="none", color=color,
                    label=f"{name}: closed form, projected")
            ax.errorbar(times + shift, mc_idx[k], yerr=half[k], fmt="none", ecolor=color,
                        capsize=3, label=f"{name}: pick-freeze MC, 95 %")
        ax.set_xlabel("t")
        ax.set_title(title)
        ax.set_ylim(0.0, 1.05)
    axes[0].set_ylabel("share of ∫_Ω Var w dx")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="outside right upper")
    fig.suptitle(f"{case}: Sobol indices of the field (space-aggregated)")
    return save_figure(fig, out)
