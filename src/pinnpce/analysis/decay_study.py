"""The numerics of the ``decay`` stage: ‖ĉ_k‖_{L²(D)} by total degree, PINN beside reference.

fig:pce_decay and Assumption assume:pce_regular. :func:`decay_study` takes the settings
(:class:`DecaySettings`), the PINN and the reference at the nodes of the refined Gauss
rule (arrays) and returns a :class:`DecayStudy` (norms, fits, noise floor; its
``datasets``, ``attrs`` and ``metrics`` are what the stage writes, defined in
:mod:`pinnpce.stages.decay`).

Norm: ‖c_k‖ = sqrt(Σ_{|α|=k} Σ_c ∫_0^T ∫_Ω c_{α,c}(x,t)² dx dt), the unnormalised L²(D)
of :mod:`pinnpce.analysis.spacetime_norms`, summed over the selected components.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.analysis.coefficient_decay import (
    DecayFit,
    coefficient_norms_by_degree,
    fit_algebraic_decay,
    fit_geometric_decay,
    noise_floor_degree,
    project_coefficients,
)
from pinnpce.analysis.settings import DecaySettings
from pinnpce.analysis.spacetime_norms import NORM_DESCRIPTION, spacetime_weights
from pinnpce.pdes.base import AmplitudeMode

__all__ = ["LEBESGUE_FACTOR", "ROUNDOFF", "DecayStudy", "amplitude_norms", "decay_study",
           "degree_norms"]

#: Norms at or below ROUNDOFF × ‖c_0‖ are round-off of the Gauss sums, not decay: the fits
#: leave them out (the Taylor–Green amplitude reaches it by degree ~8).
ROUNDOFF = 1e-12
#: ĉ_k under a Legendre basis orthonormal for dξ on [-1, 1] over ĉ_k under dξ/2 (one ξ).
LEBESGUE_FACTOR = float(np.sqrt(2.0))


def degree_norms(node_values: np.ndarray, rule: pce.QuadratureRule, basis: pce.Basis,
                 weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total and per-component ‖c_k‖_{L²(D)} of ``node_values (N_s, n_comp, nt, *space)``.

    ``weights: (nt, *space)`` space–time weights (:func:`spacetime_weights`); ``rule`` the
    N_s-node Gauss rule, ``basis`` total degree K.

    Returns ``norms (K+1,)`` and ``component_norms (n_comp, K+1)``.
    """
    coefficients = project_coefficients(node_values, rule, basis)
    _, norms = coefficient_norms_by_degree(coefficients, basis, weights)
    per_component = np.stack([
        coefficient_norms_by_degree(coefficients[:, [c]], basis, weights)[1]
        for c in range(coefficients.shape[1])
    ])
    return norms, per_component


def amplitude_norms(node_values: np.ndarray, grid: Mapping[str, np.ndarray],
                    case: AmplitudeMode, rule: pce.QuadratureRule, basis: pce.Basis
                    ) -> np.ndarray:
    """‖c_k‖_{L²(0,T)} of the mode amplitude A(t; ξ) (``case.mode_amplitude``, Taylor–Green:
    of the (u, v) node fields); node_values (N_s, n_comp, nt, *space) -> (K+1,).

    ``grid: {"t": (nt,), "x": (nx,)[, "y": (ny,)]}``, the output grid of ``node_values``.
    """
    components = list(case.components)  # type: ignore[attr-defined]
    velocity = node_values[:, [components.index(c) for c in case.mode_components]]
    amplitude = case.mode_amplitude(velocity, grid)[:, None]  # (N_s, 1, nt)
    coefficients = project_coefficients(amplitude, rule, basis)
    return coefficient_norms_by_degree(coefficients, basis, spacetime_weights(
        {"t": grid["t"]}))[1]


def _above_roundoff(norms: np.ndarray) -> np.ndarray:
    """``norms`` with entries at or below ROUNDOFF × ‖c_0‖ set to 0 (the fits skip them)."""
    return np.where(norms > ROUNDOFF * norms[0], norms, 0.0)


def _decades(norms: np.ndarray) -> float:
    """log10(‖c_0‖ / ‖c_K‖) (orders of magnitude over the computed degrees)."""
    if norms[-1] <= 0 or norms[0] <= 0:
        return float("nan")
    return float(np.log10(norms[0] / norms[-1]))


@dataclass(frozen=True)
class DecayStudy:
    """Coefficient norms by degree and their fits, PINN and reference.

    Attributes:
        case: the case name (metric keys); family: ξ's pce family.
        degrees ``(K+1,)``; pinn_norms, reference_norms ``(K+1,)``; pinn_component_norms,
        reference_component_norms ``(n_comp, K+1)``; nodes ``(N_s, 1)``, weights ``(N_s,)``;
        amplitude: ``{"pinn_amplitude_norms", "reference_amplitude_norms"}`` (K+1,) for an
        :class:`AmplitudeMode` case, else empty.
        fits: ``{"pinn"|"reference": (algebraic, geometric)}``; noise_floor: the degree;
        fit_min_degree, pinn_fit_min_degree, pinn_fit_note: the fits' first degrees (the
        note says why the PINN's differs); components: the names in the norm.
    """

    case: str
    family: str
    degrees: np.ndarray
    pinn_norms: np.ndarray
    reference_norms: np.ndarray
    pinn_component_norms: np.ndarray
    reference_component_norms: np.ndarray
    nodes: np.ndarray
    weights: np.ndarray
    amplitude: dict[str, np.ndarray]
    fits: dict[str, tuple[DecayFit, DecayFit]]
    noise_floor: int
    fit_min_degree: int
    pinn_fit_min_degree: int
    pinn_fit_note: str
    components: list[str]

    def datasets(self) -> dict[str, np.ndarray]:
        """The arrays the stage writes (:mod:`pinnpce.stages.decay`).

        Returns:
            ``{"degree": (K+1,), "pinn_norms", "reference_norms": (K+1,),
            "pinn_component_norms", "reference_component_norms": (n_comp, K+1),
            "nodes": (N_s, 1), "weights": (N_s,)}`` plus, for an :class:`AmplitudeMode`
            case, ``"pinn_amplitude_norms", "reference_amplitude_norms": (K+1,)``.
        """
        return {"degree": self.degrees, "pinn_norms": self.pinn_norms,
                "reference_norms": self.reference_norms,
                "pinn_component_norms": self.pinn_component_norms,
                "reference_component_norms": self.reference_component_norms,
                "nodes": self.nodes, "weights": self.weights, **self.amplitude}

    def attrs(self, n_nodes: int, max_degree: int) -> dict[str, Any]:
        alg, geo = self.fits["pinn"]
        ref_alg, ref_geo = self.fits["reference"]
        return {
            "case": self.case, "r_fit": alg.rate, "r_fit_constant": alg.constant,
            "r_fit_residual_rms": alg.residual_rms, "geometric_rate": geo.rate,
            "geometric_constant": geo.constant, "reference_r_fit": ref_alg.rate,
            "reference_geometric_rate": ref_geo.rate, "fit_min_degree": self.fit_min_degree,
            "noise_floor_degree": self.noise_floor, "n_nodes": n_nodes,
            "max_degree": max_degree, "components": self.components,
            "norm": NORM_DESCRIPTION + f"; components {self.components}",
            "pinn_fit_note": self.pinn_fit_note,
            "pinn_fit_min_degree": self.pinn_fit_min_degree,
        }

    def metrics(self) -> dict[str, float]:
        """Every metric except the stage's wall time (``decay.seconds``)."""
        alg, geo = self.fits["pinn"]
        ref_alg, ref_geo = self.fits["reference"]
        pinn_norms, ref_norms = self.pinn_norms, self.reference_norms
        g = f"{self.case}.decay."
        metrics: dict[str, float] = {
            g + "r_fit": alg.rate, g + "r_fit_reference": ref_alg.rate,
            g + "r_fit_residual_rms": alg.residual_rms,
            g + "geometric_rate": geo.rate, g + "geometric_rate_reference": ref_geo.rate,
            g + "geometric_residual_rms": geo.residual_rms,
            g + "decades": _decades(pinn_norms), g + "decades_reference": _decades(ref_norms),
            g + "noise_floor_degree": float(self.noise_floor),
            g + "r_fit_min_degree": float(self.pinn_fit_min_degree),
        }
        ratio = np.divide(pinn_norms, ref_norms, out=np.full_like(pinn_norms, np.nan),
                          where=_above_roundoff(ref_norms) > 0)
        metrics[g + "norm_ratio_min"] = float(np.nanmin(ratio))
        metrics[g + "norm_ratio_max"] = float(np.nanmax(ratio))
        for k in self.degrees:
            metrics[g + f"norm_degree_{k}"] = float(pinn_norms[k])
            metrics[g + f"reference_norm_degree_{k}"] = float(ref_norms[k])
            if self.family == "legendre":
                metrics[g + f"norm_degree_{k}_lebesgue"] = LEBESGUE_FACTOR * float(
                    pinn_norms[k])
        return metrics


def decay_study(case: str, pde_case: Any, grid: Mapping[str, np.ndarray],
                settings: DecaySettings, rule: pce.QuadratureRule, pinn_nodes: np.ndarray,
                reference_nodes: np.ndarray, components: Sequence[int],
                polynomial_degree: int = 0) -> DecayStudy:
    """Norms by degree up to ``settings.max_degree`` and their algebraic/geometric fits.

    Args:
        case: the case name (metric keys); pde_case: its :class:`PDECase` (components,
            ξ's family, the mode amplitude of an :class:`AmplitudeMode` case).
        grid: the output grid ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}``; settings:
            ``<case>.decay``.
        rule: the refined Gauss rule (``settings.n_nodes`` nodes of ξ's family).
        pinn_nodes, reference_nodes: ``(N_s, n_comp, nt, *space)`` at ``rule.nodes``.
        components: indices of the components in the norm.
        polynomial_degree: P when the network is by construction a polynomial of degree P
            in ξ (``pinn.pce_output``; 0: not): with fewer than two degrees in
            fit_min_degree..P, the PINN fit uses degrees max(0, P−1)..P and says so.
    """
    comp = list(components)
    family = pde_case.parameter.pce_family
    max_degree, min_degree = int(settings.max_degree), int(settings.fit_min_degree)
    weights = spacetime_weights(grid)
    basis = pce.total_degree([family], order=max_degree)
    pinn_norms, pinn_comp = degree_norms(pinn_nodes[:, comp], rule, basis, weights)
    ref_norms, ref_comp = degree_norms(reference_nodes[:, comp], rule, basis, weights)
    degrees = np.arange(max_degree + 1)

    fits, pinn_min_degree, pinn_fit_note = _decay_fits(
        {"pinn": pinn_norms, "reference": ref_norms}, degrees, min_degree, max_degree,
        polynomial_degree)
    floor = noise_floor_degree(pinn_norms, ref_norms, float(settings.noise_floor_factor))
    amplitude = {}
    if isinstance(pde_case, AmplitudeMode):
        amplitude = {
            "pinn_amplitude_norms": amplitude_norms(pinn_nodes, grid, pde_case, rule, basis),
            "reference_amplitude_norms": amplitude_norms(reference_nodes, grid, pde_case, rule,
                                                         basis)}
    return DecayStudy(case, family, degrees, pinn_norms, ref_norms, pinn_comp, ref_comp,
                      rule.nodes, rule.weights, amplitude, fits, floor, min_degree,
                      pinn_min_degree, pinn_fit_note,
                      [pde_case.components[i] for i in comp])


def _decay_fits(norms_by_label: dict[str, np.ndarray], degrees: np.ndarray, min_degree: int,
                max_degree: int, polynomial_degree: int
                ) -> tuple[dict[str, tuple[Any, Any]], int, str]:
    """The algebraic and geometric tail fits of each label's norms ``(max_degree + 1,)`` over
    ``degrees (max_degree + 1,)`` from ``min_degree`` (the PINN's over max(0, P−1)..P when
    ``polynomial_degree`` P leaves fewer than two degrees): ``(fits, pinn_min_degree, note)``."""
    fits = {}
    pinn_fit_note = ""
    pinn_min_degree = min_degree
    for label, norms in norms_by_label.items():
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
    return fits, pinn_min_degree, pinn_fit_note
