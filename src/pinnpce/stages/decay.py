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

import numpy as np
import torch

from pinnpce import pce
from pinnpce.analysis import (
    NORM_DESCRIPTION,
    AnalysisError,
    aliasing_safe,
    coefficient_norms_by_degree,
    fit_algebraic_decay,
    fit_geometric_decay,
    noise_floor_degree,
    project_coefficients,
    spacetime_weights,
)
from pinnpce.analysis.settings import DecaySettings
from pinnpce.analysis.stage_support import (
    case_components,
    load_checked_surrogate,
)
from pinnpce.config import fill_section
from pinnpce.io import write_artifact, write_json
from pinnpce.pdes import output_grid
from pinnpce.pdes.base import AmplitudeMode
from pinnpce.solvers import reference_solution

__all__ = ["ROUNDOFF", "run", "degree_norms"]

#: Norms at or below ROUNDOFF × ‖c_0‖ are round-off of the Gauss sums, not decay: the fits
#: leave them out (the Taylor–Green amplitude reaches it by degree ~8).
ROUNDOFF = 1e-12
#: ĉ_k under a Legendre basis orthonormal for dξ on [-1, 1] over ĉ_k under dξ/2 (one ξ).
LEBESGUE_FACTOR = float(np.sqrt(2.0))

def degree_norms(node_values: np.ndarray, rule: pce.QuadratureRule, basis: pce.Basis,
                 weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total and per-component ‖c_k‖_{L²(D)} of ``node_values (N_s, n_comp, nt, *space)``.

    Returns ``norms (K+1,)`` and ``component_norms (n_comp, K+1)``.
    """
    coefficients = project_coefficients(node_values, rule, basis)
    _, norms = coefficient_norms_by_degree(coefficients, basis, weights)
    per_component = np.stack([
        coefficient_norms_by_degree(coefficients[:, [c]], basis, weights)[1]
        for c in range(coefficients.shape[1])
    ])
    return norms, per_component


def _amplitude_norms(node_values: np.ndarray, grid: dict[str, np.ndarray], case: AmplitudeMode,
                     rule: pce.QuadratureRule, basis: pce.Basis) -> np.ndarray:
    """‖c_k‖_{L²(0,T)} of the mode amplitude A(t; ξ) (``case.mode_amplitude``, Taylor–Green:
    of the (u, v) node fields); node_values (N_s, n_comp, nt, *space) -> (K+1,)."""
    components = list(case.components)  # type: ignore[attr-defined]
    velocity = node_values[:, [components.index(c) for c in case.mode_components]]
    amplitude = case.mode_amplitude(velocity, grid)[:, None]  # (N_s, 1, nt)
    coefficients = project_coefficients(amplitude, rule, basis)
    return coefficient_norms_by_degree(coefficients, basis, spacetime_weights(
        {"t": grid["t"]}))[1]


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Coefficient decay of the PINN and the reference of ``case``; writes decay and metrics."""
    torch.set_num_threads(max(1, int(threads)))
    if "model" not in inputs:
        raise AnalysisError("decay stage: inputs lack 'model' (results/<case>/pinn/model.pt)")
    for key in ("decay", "metrics"):
        if key not in outputs:
            raise AnalysisError(f"decay stage: outputs lack {key!r} (need decay, metrics)")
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
    names = [pde_case.components[i] for i in comp]
    family = pde_case.parameter.pce_family
    grid = output_grid(pde_case, params.get("grid"))
    weights = spacetime_weights(grid)
    rule = pce.gauss_rule([family], n=n_nodes)
    basis = pce.total_degree([family], order=max_degree)

    pinn_nodes = surrogate.evaluate(grid, rule.nodes)
    nu = pde_case.parameter.from_standard(rule.nodes[:, 0])
    reference_nodes = reference_solution(pde_case, nu, grid, fill_section(
        "reference", params.get("reference"), where=f"{case}.reference"))
    pinn_norms, pinn_comp = degree_norms(pinn_nodes[:, comp], rule, basis, weights)
    ref_norms, ref_comp = degree_norms(reference_nodes[:, comp], rule, basis, weights)
    degrees = np.arange(max_degree + 1)

    fits = {}
    pinn_fit_note = ""
    pinn_min_degree = min_degree
    polynomial_degree = int(surrogate.pinn_settings.get("pce_output") or 0)
    for label, norms in (("pinn", pinn_norms), ("reference", ref_norms)):
        first, top = min_degree, max_degree
        if label == "pinn" and 0 < polynomial_degree < min_degree + 1:
            first, top = max(0, polynomial_degree - 1), polynomial_degree
            pinn_min_degree = first
            pinn_fit_note = (f"pinn.pce_output={polynomial_degree} makes the network a "
                             f"polynomial of degree {polynomial_degree} in xi (its coefficients "
                             f"above that degree vanish exactly), so its tail fit uses degrees "
                             f"{first}..{top}, not fit_min_degree={min_degree}..max_degree")
        kept = slice(0, top + 1)
        resolved = _above_roundoff(norms)[kept]
        fits[label] = (fit_algebraic_decay(degrees[kept], resolved, first),
                       fit_geometric_decay(degrees[kept], resolved, first))
    floor = noise_floor_degree(pinn_norms, ref_norms, float(cfg.noise_floor_factor))

    datasets: dict[str, np.ndarray] = {
        "degree": degrees, "pinn_norms": pinn_norms, "reference_norms": ref_norms,
        "pinn_component_norms": pinn_comp, "reference_component_norms": ref_comp,
        "nodes": rule.nodes, "weights": rule.weights,
    }
    if isinstance(pde_case, AmplitudeMode):
        datasets["pinn_amplitude_norms"] = _amplitude_norms(pinn_nodes, grid, pde_case,
                                                            rule, basis)
        datasets["reference_amplitude_norms"] = _amplitude_norms(reference_nodes, grid,
                                                                 pde_case, rule, basis)
    alg, geo = fits["pinn"]
    ref_alg, ref_geo = fits["reference"]
    attrs = {
        "case": case, "r_fit": alg.rate, "r_fit_constant": alg.constant,
        "r_fit_residual_rms": alg.residual_rms, "geometric_rate": geo.rate,
        "geometric_constant": geo.constant, "reference_r_fit": ref_alg.rate,
        "reference_geometric_rate": ref_geo.rate, "fit_min_degree": min_degree,
        "noise_floor_degree": floor, "n_nodes": n_nodes, "max_degree": max_degree,
        "components": names, "norm": NORM_DESCRIPTION + f"; components {names}",
        "pinn_fit_note": pinn_fit_note, "pinn_fit_min_degree": pinn_min_degree,
    }
    write_artifact(outputs["decay"], "decay", datasets, attrs=attrs,
                   provenance={"config": params, "seed": None})

    g = f"{case}.decay."
    metrics: dict[str, float] = {
        g + "r_fit": alg.rate, g + "r_fit_reference": ref_alg.rate,
        g + "r_fit_residual_rms": alg.residual_rms,
        g + "geometric_rate": geo.rate, g + "geometric_rate_reference": ref_geo.rate,
        g + "geometric_residual_rms": geo.residual_rms,
        g + "decades": _decades(pinn_norms), g + "decades_reference": _decades(ref_norms),
        g + "noise_floor_degree": float(floor), g + "r_fit_min_degree": float(pinn_min_degree),
    }
    ratio = np.divide(pinn_norms, ref_norms, out=np.full_like(pinn_norms, np.nan),
                      where=_above_roundoff(ref_norms) > 0)
    metrics[g + "norm_ratio_min"] = float(np.nanmin(ratio))
    metrics[g + "norm_ratio_max"] = float(np.nanmax(ratio))
    for k in degrees:
        metrics[g + f"norm_degree_{k}"] = float(pinn_norms[k])
        metrics[g + f"reference_norm_degree_{k}"] = float(ref_norms[k])
        if family == "legendre":
            metrics[g + f"norm_degree_{k}_lebesgue"] = LEBESGUE_FACTOR * float(pinn_norms[k])
    metrics[g + "seconds"] = time.perf_counter() - start
    write_json(outputs["metrics"], metrics)
    logging.getLogger("pinnpce").info(
        "decay %s: r_fit %.3g (reference %.3g), geometric rate %.3g (reference %.3g), "
        "noise floor at degree %d", case, alg.rate, ref_alg.rate, geo.rate, ref_geo.rate, floor)
    return metrics


def _above_roundoff(norms: np.ndarray) -> np.ndarray:
    """``norms`` with entries at or below ROUNDOFF × ‖c_0‖ set to 0 (the fits skip them)."""
    return np.where(norms > ROUNDOFF * norms[0], norms, 0.0)


def _decades(norms: np.ndarray) -> float:
    """log10(‖c_0‖ / ‖c_K‖) (orders of magnitude over the computed degrees)."""
    if norms[-1] <= 0 or norms[0] <= 0:
        return float("nan")
    return float(np.log10(norms[0] / norms[-1]))
