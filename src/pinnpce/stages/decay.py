"""Stage ``decay``: PCE coefficient norms ‖ĉ_k‖_{L²(D)} by total degree, PINN beside reference.

fig:pce_decay and Assumption assume:pce_regular. The PINN and the reference
solver (:func:`pinnpce.solvers.reference_solution`, settings ``<case>.reference``)
are evaluated at the nodes of a refined Gauss rule (``decay.n_nodes``, the
paper's N_s = 15) on the output grid and projected (eq. projection, weights
summing to 1) onto the total-degree basis up to ``decay.max_degree`` (10).

Norm: ‖c_k‖ = sqrt(Σ_{|α|=k} Σ_c ∫_0^T ∫_Ω c_{α,c}(x,t)² dx dt), the
unnormalised L²(D) of :mod:`pinnpce.analysis.spacetime_norms` (periodic
trapezoid in space, composite trapezoid in t on the output grid), summed over
``decay.components`` (default all). For M = 1 each degree has one α.

The numerics are :func:`pinnpce.analysis.decay_study`; this stage evaluates the PINN and
the reference at the refined rule, calls it and writes the artifact and the metrics.

params: ``{pde, decay, grid, reference}``; input ``model``; outputs ``decay``
(``decay.h5``, kind ``decay``) and ``metrics``.

``decay.h5`` datasets: ``degree (K+1,)``, ``pinn_norms (K+1,)``,
``reference_norms (K+1,)``, ``pinn_component_norms (n_comp, K+1)``,
``reference_component_norms``, ``nodes (N_s, 1)``, ``weights (N_s,)``, and for a
case with an :class:`~pinnpce.pdes.base.AmplitudeMode` (Taylor–Green)
``pinn_amplitude_norms``/``reference_amplitude_norms`` (‖c_k‖ of the scalar
amplitude A(t), L²(0, T) by the trapezoid rule). Attrs: ``r_fit``,
``r_fit_constant``, ``r_fit_residual_rms``, ``geometric_rate``,
``geometric_constant``, ``reference_r_fit``, ``reference_geometric_rate``,
``fit_min_degree``, ``noise_floor_degree``, ``n_nodes``, ``max_degree``,
``components``, ``norm`` (text: the L²(D) quadrature), ``case``.

Metrics (all from the arrays above):

* ``<case>.decay.r_fit``: the paper's r_fit, least squares of log ‖ĉ_k‖ against
  log(k+1) over k = fit_min_degree..max_degree, PINN norms (norms below
  ``ROUNDOFF`` × ‖ĉ_0‖ = 1e-12 × ‖ĉ_0‖ are round-off and left out). When the
  network is by construction a polynomial of degree P in ξ (``pinn.pce_output: P``)
  with fewer than two degrees in fit_min_degree..P (its coefficients above P vanish
  exactly), the PINN fit uses degrees max(0, P−1)..P instead and says so (attr
  ``pinn_fit_note``); ``<case>.decay.r_fit_min_degree`` is the first degree the PINN
  fit used;
  ``<case>.decay.r_fit_reference``: the same of the reference norms;
* ``<case>.decay.geometric_rate`` (ρ of ‖ĉ_k‖ ≈ C e^{−ρk}, same degrees) and
  ``..._reference``; ``<case>.decay.r_fit_residual_rms`` / ``geometric_residual_rms``:
  RMS residual in ln ‖ĉ_k‖ of each fit (which model fits better);
* ``<case>.decay.norm_degree_<k>`` (PINN) and ``reference_norm_degree_<k>``, k = 0..K;
  for a Legendre variable also ``norm_degree_<k>_lebesgue`` = √2 × ``norm_degree_<k>``:
  the same norm for a basis orthonormal under dξ on [-1, 1] (mass 2) instead of the
  probability measure dξ/2, ψ_k^Leb = ψ_k/√2, hence ĉ_k^Leb = ∫ w ψ_k^Leb dξ = √2 ĉ_k —
  the normalisation the paper's quoted norms (0.24 at |α| = 0) are consistent with;
* ``<case>.decay.decades``: log10(‖ĉ_0‖/‖ĉ_K‖) of the PINN; ``decades_reference``;
* ``<case>.decay.noise_floor_degree``: first k with PINN norm > ``noise_floor_factor`` ×
  reference norm (K+1 when none): where the PINN error bends the curve;
* ``<case>.decay.norm_ratio_min`` / ``norm_ratio_max``: min / max over degrees of
  ‖ĉ_k‖_PINN / ‖c_k‖_reference (degrees where the reference norm is above round-off): a
  ratio ≫ 1 is the PINN's error floor, ≪ 1 a PINN that misses the parameter dependence
  (then its r_fit over-states the regularity);
* ``<case>.decay.seconds``: wall time of the stage.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import torch

from pinnpce import pce
from pinnpce.analysis import AnalysisError, aliasing_safe
from pinnpce.analysis.decay_study import LEBESGUE_FACTOR, ROUNDOFF, decay_study, degree_norms
from pinnpce.analysis.settings import DecaySettings
from pinnpce.analysis.stage_support import case_components, load_checked_surrogate
from pinnpce.config import check_stage_paths, fill_section
from pinnpce.io import write_artifact, write_json
from pinnpce.pdes import output_grid
from pinnpce.solvers import reference_solution

__all__ = ["LEBESGUE_FACTOR", "ROUNDOFF", "run", "degree_norms"]


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Coefficient decay of the PINN and the reference of ``case``; writes decay and metrics."""
    torch.set_num_threads(max(1, int(threads)))
    check_stage_paths("decay", inputs, outputs)
    start = time.perf_counter()
    cfg = DecaySettings.from_section(
        fill_section("decay", params.get("decay"), where=f"{case}.decay"), f"{case}.decay")
    n_nodes, max_degree = int(cfg.n_nodes), int(cfg.max_degree)
    min_degree = int(cfg.fit_min_degree)
    if not aliasing_safe(max_degree, n_nodes):
        raise AnalysisError(f"{case}.decay.max_degree={max_degree} needs n_nodes >= "
                            f"{max_degree + 1} (2P <= 2N_s - 1), got n_nodes={n_nodes}")
    if min_degree > max_degree - 1:
        raise AnalysisError(f"{case}.decay.fit_min_degree={min_degree}: the fit needs two "
                            f"degrees <= max_degree={max_degree}")
    surrogate = load_checked_surrogate(inputs["model"], case, params.get("pde"), "decay")
    pde_case = surrogate.case
    comp = case_components(pde_case, cfg.components, f"{case}.decay.components")
    grid = output_grid(pde_case, params.get("grid"))
    rule = pce.gauss_rule([pde_case.parameter.pce_family], n=n_nodes)

    pinn_nodes = surrogate.evaluate(grid, rule.nodes)
    nu = pde_case.parameter.from_standard(rule.nodes[:, 0])
    reference_nodes = reference_solution(pde_case, nu, grid, fill_section(
        "reference", params.get("reference"), where=f"{case}.reference"))
    study = decay_study(case, pde_case, grid, cfg, rule, pinn_nodes, reference_nodes, comp,
                        polynomial_degree=int(surrogate.pinn_settings.get("pce_output") or 0))
    write_artifact(outputs["decay"], "decay", study.datasets(),
                   attrs=study.attrs(n_nodes, max_degree),
                   provenance={"config": params, "seed": None})
    metrics = study.metrics()
    metrics[f"{case}.decay.seconds"] = time.perf_counter() - start
    write_json(outputs["metrics"], metrics)
    alg, geo = study.fits["pinn"]
    ref_alg, ref_geo = study.fits["reference"]
    logging.getLogger("pinnpce").info(
        "decay %s: r_fit %.3g (reference %.3g), geometric rate %.3g (reference %.3g), "
        "noise floor at degree %d", case, alg.rate, ref_alg.rate, geo.rate, ref_geo.rate,
        study.noise_floor)
    return metrics
