"""Decay of the PCE coefficient norms ‖c_α‖_{L²(D)} with the total degree |α| (fig:pce_decay).

Assumption assume:pce_regular asks Σ_α (1+|α|)^{2r} ‖c_α‖² < ∞; the paper checks
it by projecting with a refined Gauss rule (N_s = 15), grouping by |α| and
fitting a line to log ‖c‖ against log(|α|+1) on the tail |α| ≥ 2 (r_fit). For
the analytic parameter maps of the benchmarks the coefficients decay
*geometrically*, ‖c_k‖ ≈ C q^k, so we fit that model too; an algebraic fit to a
geometric sequence returns an r that grows with the fitted range.

Norm: the unnormalised space–time L²(D) of :mod:`pinnpce.analysis.spacetime_norms`
(periodic trapezoid in space, composite trapezoid in t).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinnpce import pce
from pinnpce.analysis.spacetime_norms import AnalysisError, l2_norm

__all__ = [
    "DecayFit",
    "aliasing_safe",
    "coefficient_norms_by_degree",
    "project_coefficients",
    "fit_algebraic_decay",
    "fit_geometric_decay",
    "noise_floor_degree",
]


def aliasing_safe(order: int, n_nodes: int) -> bool:
    """Whether N_s Gauss nodes integrate Ψ_α Ψ_β exactly for |α|, |β| ≤ P: 2P ≤ 2N_s − 1."""
    return 2 * int(order) <= 2 * int(n_nodes) - 1


def project_coefficients(
    node_values: np.ndarray, rule: pce.QuadratureRule, basis: pce.Basis
) -> np.ndarray:
    """Non-intrusive projection ĉ_α = Σ_j ω_j w(ξ_j) Ψ_α(ξ_j) (eq. projection, Σ ω_j = 1).

    Args:
        node_values: ``(N_s, *field)`` the field at ``rule.nodes``.

    Returns:
        ``(N_P, *field)`` coefficients in the row order of ``basis.multi_indices``.
    """
    values = np.asarray(node_values, dtype=np.float64)
    if values.shape[0] != rule.n_nodes:
        raise AnalysisError(
            f"node_values: leading axis must have the rule's {rule.n_nodes} nodes; "
            f"got {values.shape}"
        )
    return pce.project(values, rule, basis).coefficients


def coefficient_norms_by_degree(
    coefficients: np.ndarray, basis: pce.Basis, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """‖c_k‖ := sqrt(Σ_{|α| = k} ‖c_α‖²_{L²(D)}) for k = 0..P.

    Args:
        coefficients: ``(N_P, n_comp, nt, *space)``.
        basis: the basis the coefficients belong to.
        weights: ``(nt, *space)`` space–time weights (:func:`spacetime_weights`).

    Returns:
        ``degrees (P+1,)`` int and ``norms (P+1,)`` float64 (for M = 1 the
        group has one member, so ``norms[k] = ‖c_k‖_{L²(D)}``).
    """
    per_term = l2_norm(coefficients, weights)
    degree = basis.multi_indices.sum(axis=1)
    order = int(degree.max())
    energy = np.bincount(degree, weights=per_term**2, minlength=order + 1)
    return np.arange(order + 1), np.sqrt(energy)


@dataclass(frozen=True)
class DecayFit:
    """A least-squares fit of log ‖c_k‖ on the tail k ≥ ``min_degree``.

    Attributes:
        model: ``"algebraic"`` (‖c_k‖ ≈ C (k+1)^{-rate}) or ``"geometric"``
            (‖c_k‖ ≈ C exp(−rate·k), ratio q = exp(−rate) per degree).
        rate: r_fit or the geometric rate ρ.
        constant: C.
        min_degree, max_degree: the degrees used.
        residual_rms: RMS of the residual in log ‖c_k‖ (natural log).
    """

    model: str
    rate: float
    constant: float
    min_degree: int
    max_degree: int
    residual_rms: float

    def predict(self, degrees: np.ndarray) -> np.ndarray:
        """The fitted norms at ``degrees (n,)``."""
        k = np.asarray(degrees, dtype=np.float64)
        if self.model == "algebraic":
            return self.constant * (k + 1.0) ** (-self.rate)
        return self.constant * np.exp(-self.rate * k)


def _tail(degrees: np.ndarray, norms: np.ndarray, min_degree: int) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(degrees, dtype=np.float64)
    n = np.asarray(norms, dtype=np.float64)
    if k.shape != n.shape or k.ndim != 1:
        raise AnalysisError(f"degrees, norms: expected equal 1D shapes, got {k.shape}, {n.shape}")
    keep = (k >= min_degree) & np.isfinite(n) & (n > 0)
    if keep.sum() < 2:
        raise AnalysisError(
            f"min_degree={min_degree}: fewer than two positive norms at degrees >= {min_degree}; "
            "lower decay.fit_min_degree or raise decay.max_degree"
        )
    return k[keep], n[keep]


def _fit(model: str, abscissa: np.ndarray, k: np.ndarray, n: np.ndarray, min_degree: int
         ) -> DecayFit:
    design = np.stack([np.ones_like(abscissa), -abscissa], axis=1)
    (log_c, rate), *_ = np.linalg.lstsq(design, np.log(n), rcond=None)
    residual = np.log(n) - design @ np.array([log_c, rate])
    return DecayFit(model, float(rate), float(np.exp(log_c)), int(min_degree), int(k.max()),
                    float(np.sqrt(np.mean(residual**2))))


def fit_algebraic_decay(degrees: np.ndarray, norms: np.ndarray, min_degree: int = 2) -> DecayFit:
    """The paper's r_fit: least squares of log ‖c_k‖ = log C − r log(k + 1) over k ≥ ``min_degree``.

    ``degrees (K,)``, ``norms (K,)``; non-positive norms are skipped.
    """
    k, n = _tail(degrees, norms, min_degree)
    return _fit("algebraic", np.log(k + 1.0), k, n, min_degree)


def fit_geometric_decay(degrees: np.ndarray, norms: np.ndarray, min_degree: int = 2) -> DecayFit:
    """Geometric decay: least squares of log ‖c_k‖ = log C − ρ k over k ≥ ``min_degree``.

    ``degrees (K,)``, ``norms (K,)``; q = exp(−ρ) is the ratio per degree.
    """
    k, n = _tail(degrees, norms, min_degree)
    return _fit("geometric", k, k, n, min_degree)


def noise_floor_degree(surrogate_norms: np.ndarray, reference_norms: np.ndarray,
                       factor: float = 2.0) -> int:
    """First degree k where the surrogate's ‖ĉ_k‖ exceeds ``factor`` × the reference's ‖c_k‖.

    That is where the PINN's own error (its noise floor) bends the decay curve.
    Returns ``len(norms)`` (one past the last degree) when it never happens.
    ``surrogate_norms (K,)``, ``reference_norms (K,)``.
    """
    s = np.asarray(surrogate_norms, dtype=np.float64)
    r = np.asarray(reference_norms, dtype=np.float64)
    above = np.flatnonzero(s > factor * r)
    return int(above[0]) if above.size else int(s.size)
