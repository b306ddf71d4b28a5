"""Mode-amplitude moments for M > 1 (Taylor–Green): PINN-PCE against the closed form.

For a case with an :class:`~pinnpce.pdes.base.AmplitudeMode` (Taylor–Green: the state is
A(t) of the mode φ, eq. NS_amplitude; unforced A = A_0 e^{−2νt} when the initial amplitude
A_0 is uncertain too) the amplitude is linear in the velocity, so the PCE coefficients of A
are the amplitudes of the coefficient fields: â_α(t) = A(c_α(·, t)), E[Â] = â_0 and
Std[Â] = (Σ_{α ≠ 0} â_α²)^{1/2} (orthonormal basis). The closed form's moments are the
tensor Gauss rule of ``validate.fine_nodes`` points per dimension over ξ ∈ R^M of the
closed form's amplitude (for A_0 e^{−2νt} exact to round-off at 15 points):

* ``amplitude.mean_rel_max`` / ``amplitude.std_rel_max``: max over every output time t of
  |E[Â](t) − E[A](t)| / |E[A](t)| and |Std[Â](t) − Std[A](t)| / Std[A](t);
* ``amplitude.mean_rel_at_t<time>`` / ``amplitude.std_rel_at_t<time>`` at ``validate.times``
  (nearest output times, '.' written 'p');
* ``amplitude.within_1pct``: 1 when both maxima are <= 0.01, else 0.

Shapes: coefficient fields ``(N_P, n_comp, nt, *space)``; amplitude curves ``(nt,)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce import pce

__all__ = ["AmplitudeMoments", "amplitude_moments"]

#: Closed-form evaluations per call of the fine rule (memory: chunk x n_comp x nt x space).
_CHUNK = 16


@dataclass(frozen=True)
class AmplitudeMoments:
    """E and Std of A(t), PINN-PCE and closed form, each ``(nt,)``; report_times ``(n,)``."""

    case: str
    t: np.ndarray
    pce_mean: np.ndarray
    pce_std: np.ndarray
    exact_mean: np.ndarray
    exact_std: np.ndarray
    report_times: np.ndarray

    def _relative(self) -> tuple[np.ndarray, np.ndarray]:
        mean_rel = np.abs(self.pce_mean - self.exact_mean) / np.abs(self.exact_mean)
        return mean_rel, np.abs(self.pce_std - self.exact_std) / self.exact_std

    def metrics(self) -> dict[str, float]:
        """``<case>.amplitude.*`` (module docstring)."""
        mean_rel, std_rel = self._relative()
        c = self.case
        out = {f"{c}.amplitude.mean_rel_max": float(np.max(mean_rel)),
               f"{c}.amplitude.std_rel_max": float(np.max(std_rel))}
        out[f"{c}.amplitude.within_1pct"] = float(max(out.values()) <= 0.01)
        for when in self.report_times:
            k = int(np.argmin(np.abs(self.t - when)))
            label = f"{float(self.t[k]):g}".replace(".", "p")
            out[f"{c}.amplitude.mean_rel_at_t{label}"] = float(mean_rel[k])
            out[f"{c}.amplitude.std_rel_at_t{label}"] = float(std_rel[k])
        return out

    def datasets(self) -> dict[str, np.ndarray]:
        """``validation.h5`` datasets, each ``(nt,)``: ``amplitude_full_t``, ``..._{pce,exact}_*``.

        ``full``: every output time, not the 1-D path's ``amplitude_*`` of the Monte Carlo
        times; ``*`` is ``mean`` or ``std``.
        """
        return {"amplitude_full_t": self.t, "amplitude_full_pce_mean": self.pce_mean,
                "amplitude_full_pce_std": self.pce_std,
                "amplitude_full_exact_mean": self.exact_mean,
                "amplitude_full_exact_std": self.exact_std}


def amplitude_moments(case: str, pde_case: Any, grid: Mapping[str, np.ndarray],
                      fields: Mapping[str, np.ndarray], reference_settings: Any,
                      fine_nodes: int, report_times: Sequence[float]) -> AmplitudeMoments:
    """Every quantity of the module docstring.

    Args:
        pde_case: an AmplitudeMode case with M > 1 uncertain parameters and a closed form.
        grid: the output grid ``{"t": (nt,), "x": (nx,), "y": (ny,)}``.
        fields: ``fields.h5`` datasets, ``coefficients (N_P, n_comp, nt, *space)`` and
            ``multi_indices (N_P, M)``.
        reference_settings: the closed form's reference settings; fine_nodes: Gauss points
            per dimension of the exact moments; report_times: ``validate.times``.
    """
    from pinnpce.pdes.base import parameter_values, uncertain_parameters
    from pinnpce.solvers import reference_solution

    mode = [pde_case.components.index(c) for c in pde_case.mode_components]
    coefficients = np.asarray(fields["coefficients"])[:, mode]
    amplitude_coefficients = pde_case.mode_amplitude(coefficients, grid)  # (N_P, nt)
    constant = np.all(np.asarray(fields["multi_indices"]) == 0, axis=1)
    pce_mean = amplitude_coefficients[constant].sum(axis=0)
    pce_std = np.sqrt(np.sum(amplitude_coefficients[~constant] ** 2, axis=0))
    parameters = uncertain_parameters(pde_case)
    rule = pce.gauss_rule([p.pce_family for p in parameters], n=int(fine_nodes))
    first_moment = np.zeros_like(pce_mean)
    second_moment = np.zeros_like(pce_mean)
    for start in range(0, rule.n_nodes, _CHUNK):
        xi, w = rule.nodes[start:start + _CHUNK], rule.weights[start:start + _CHUNK]
        first, extra = parameter_values(parameters, xi)
        values = reference_solution(pde_case, first, grid, reference_settings, extra=extra)
        a = pde_case.mode_amplitude(np.asarray(values)[:, mode], grid)  # (b, nt)
        first_moment += w @ a
        second_moment += w @ a**2
    exact_std = np.sqrt(np.maximum(second_moment - first_moment**2, 0.0))
    return AmplitudeMoments(case=case, t=np.asarray(grid["t"], dtype=np.float64),
                            pce_mean=pce_mean, pce_std=pce_std, exact_mean=first_moment,
                            exact_std=exact_std,
                            report_times=np.asarray(report_times or (), dtype=np.float64))
