"""The error budget of Theorem lem:pce_truncation, each term estimated and the bound checked.

The Theorem (eq. total_error_simplified) bounds the surrogate error in
L²(D × Ξ), D = Ω × [0, T], μ the probability measure of ξ:

    ‖w − ŵ_P‖ ≤ C_r P^{-r} + sqrt(2 N_P) [ C_quad N_s^{-κ} + M_α E_p ],   N_P = C(M+P, P).

Its proof splits ‖w − ŵ_P‖ ≤ ‖w − w_P‖ + ‖w_P − ŵ_P‖ and

    c_α − ĉ_α = e_{q,α} + Σ_j ω_j e_{p,j} Ψ_α(ξ_j),
    e_{q,α} = ∫ w Ψ_α dμ − Σ_j ω_j w(ξ_j) Ψ_α(ξ_j)          (eq. pinn_pce_error_26),
    e_{p,j} = w(ξ_j) − ŵ(ξ_j)                               (eq. pinn_pce_error_27).

What we compute (every norm the unnormalised L²(D) of
:mod:`pinnpce.analysis.spacetime_norms`; Ξ integrals by a refined Gauss rule):

* truncation, measured: T_P = ‖w − w_P‖ = sqrt(Σ_{|α|>P} ‖c_α‖²) (Parseval,
  exact coefficients from the refined rule, degrees up to its ``max_degree``);
  the Theorem's form C_r (1+P)^{-r} with r the fitted rate and
  C_r = sqrt(Σ_k (1+k)^{2r} ‖c_k‖²) over the available degrees (the H^r_Ψ
  norm of Assumption assume:pce_regular, truncated);
* quadrature: ε_q = sqrt(Σ_{|α|≤P} ‖e_{q,α}‖²) and the per-term
  max_α ‖e_{q,α}‖, the value of C_quad N_s^{-κ} at the configured N_s; C_quad and κ
  are fitted from the refinement over N_s (for analytic maps Gauss rules
  converge faster than any power, so the fitted κ depends on the range);
* PINN: ε_p = sqrt(Σ_α ‖Σ_j ω_j e_{p,j} Ψ_α(ξ_j)‖²) measured, and the
  Theorem's factor. **Weights.** The paper's eq. coefficient_error carries a
  stray 1/N_s; with weights summing to 1 (used here and in ``pinnpce.pce``)
  it is dropped. Then ‖Σ_j ω_j e_{p,j} Ψ_α(ξ_j)‖ ≤ Λ_α E_p with
  Λ_α = Σ_j |ω_j Ψ_α(ξ_j)|, while the paper's M_α = max_j |ω_j Ψ_α(ξ_j)| is
  only a valid constant *with* the 1/N_s (Λ_α ≤ N_s M_α). We report both
  ``pinn_term = Λ E_p`` (Λ = max_α Λ_α, a valid bound; Λ_α ≤ 1 by
  Cauchy–Schwarz whenever 2P ≤ 2N_s − 1) and ``pinn_term_paper = M_α E_p``
  (the paper's literal term, which is *not* a bound in general);
* bound = T_P + sqrt(2 N_P) (max_α ‖e_{q,α}‖ + Λ E_p)  (the Theorem with the
  corrected weight constant and the measured truncation) and
  bound_paper = C_r(1+P)^{-r} + sqrt(2 N_P)(max_α ‖e_{q,α}‖ + M_α E_p);
* measured = ‖w − ŵ_P‖_{L²(D×Ξ)} against the reference, and the L¹ error
  ∫_{D×Ξ} |w − ŵ_P| beside the Corollary's bound sqrt(μ(Y)) × bound,
  μ(Y) = |D| (μ is a probability measure).

A bound may be loose (sqrt(2 N_P) and the sup-type E_p overestimate a
measured error dominated by one term) or fail (the paper's M_α form, or a
truncation estimate from too few degrees); :func:`bound_verdict` says which.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from math import comb

import numpy as np

from pinnpce import pce
from pinnpce.analysis.coefficient_decay import fit_algebraic_decay, fit_geometric_decay
from pinnpce.analysis.spacetime_norms import AnalysisError, l1_norm, l2_norm, l2_norm_squared

__all__ = [
    "ErrorBudget",
    "budget_table",
    "QuadratureRefinement",
    "bound_verdict",
    "evaluate_expansion",
    "measured_surrogate_error",
    "node_errors",
    "pinn_projection_error",
    "projection_weight_constants",
    "quadrature_coefficient_errors",
    "quadrature_refinement",
    "quadrature_sum",
    "truncation_fit_bound",
    "truncation_tail",
]

FieldFunction = Callable[[np.ndarray], np.ndarray]


def quadrature_sum(node_values: np.ndarray, rule: pce.QuadratureRule, basis: pce.Basis
                   ) -> np.ndarray:
    """Σ_j ω_j w(ξ_j) Ψ_α(ξ_j) for every α, aliased or not (no exactness check).

    ``node_values (N_s, *field)`` -> ``(N_P, *field)``. Used for the quadrature
    error of small rules; the projection of record is :func:`pinnpce.pce.project`.
    """
    values = np.asarray(node_values, dtype=np.float64)
    psi = basis.evaluate(rule.nodes)  # (N_s, N_P)
    return np.tensordot(psi * rule.weights[:, None], values, axes=(0, 0))


def evaluate_expansion(coefficients: np.ndarray, basis: pce.Basis, xi: np.ndarray) -> np.ndarray:
    """ŵ_P(ξ) = Σ_α c_α Ψ_α(ξ) (eq. pinn_pce_surrogate); ``coefficients (N_P, *field)``,
    ``xi (n, M)`` -> ``(n, *field)``."""
    psi = basis.evaluate(xi)
    return np.tensordot(psi, np.asarray(coefficients, dtype=np.float64), axes=(1, 0))


def truncation_tail(degree_norms: np.ndarray, order: int) -> float:
    """T_P = sqrt(Σ_{k>P} ‖c_k‖²) from ``degree_norms (K+1,)`` (degree-grouped norms).

    Exact up to the neglected degrees > K (Parseval, eq. lemma_3_1_pinn_2).
    """
    norms = np.asarray(degree_norms, dtype=np.float64)
    if order + 1 >= norms.size:
        raise AnalysisError(
            f"order P={order}: the truncation tail needs coefficient norms beyond degree P; "
            f"got degrees 0..{norms.size - 1} (raise the refined max_degree)"
        )
    return float(np.sqrt(np.sum(norms[order + 1:] ** 2)))


def truncation_fit_bound(degree_norms: np.ndarray, order: int, rate: float) -> tuple[float, float]:
    """The Theorem's C_r (1+P)^{-r} with C_r = sqrt(Σ_k (1+k)^{2r} ‖c_k‖²) over the given degrees.

    Returns ``(bound, C_r)``. ``degree_norms (K+1,)``.
    """
    norms = np.asarray(degree_norms, dtype=np.float64)
    k = np.arange(norms.size, dtype=np.float64)
    c_r = float(np.sqrt(np.sum((1.0 + k) ** (2.0 * rate) * norms**2)))
    return c_r * (1.0 + order) ** (-rate), c_r


def quadrature_coefficient_errors(
    exact_coefficients: np.ndarray, node_values: np.ndarray, rule: pce.QuadratureRule,
    basis: pce.Basis, weights: np.ndarray,
) -> np.ndarray:
    """‖e_{q,α}‖_{L²(D)} (eq. pinn_pce_error_26) for every α of ``basis``.

    Args:
        exact_coefficients: ``(N_P, n_comp, nt, *space)`` ∫ w Ψ_α dμ (from a refined rule).
        node_values: ``(N_s, n_comp, nt, *space)`` the exact w at ``rule.nodes``.
        weights: ``(nt, *space)`` space–time weights.

    Returns:
        ``(N_P,)``.
    """
    approx = quadrature_sum(node_values, rule, basis)
    return l2_norm(np.asarray(exact_coefficients) - approx, weights)


@dataclass(frozen=True)
class QuadratureRefinement:
    """max_α ‖e_{q,α}‖ over a sweep of Gauss sizes N_s, and its fits.

    Attributes:
        n_nodes: ``(S,)`` the N_s values.
        max_error: ``(S,)`` max_α ‖e_{q,α}‖_{L²(D)} (the quantity C_quad N_s^{-κ} bounds).
        total_error: ``(S,)`` ε_q = sqrt(Σ_α ‖e_{q,α}‖²).
        kappa, c_quad: least squares of log max_error = log C_quad − κ log N_s.
        geometric_rate: ρ of max_error ≈ C exp(−ρ N_s) (the natural model for Gauss
            quadrature of analytic integrands).
        floor: errors below it were left out of the fits (round-off of the refined rule).
    """

    n_nodes: np.ndarray
    max_error: np.ndarray
    total_error: np.ndarray
    kappa: float
    c_quad: float
    geometric_rate: float
    floor: float


def quadrature_refinement(
    field_fn: FieldFunction, rule_factory: Callable[[int], pce.QuadratureRule],
    n_nodes: Sequence[int], exact_coefficients: np.ndarray, basis: pce.Basis,
    weights: np.ndarray, floor: float,
) -> QuadratureRefinement:
    """Sweep N_s and measure e_{q,α} of the exact field (Assumption assume:number_2).

    Args:
        field_fn: ξ ``(n, M)`` -> w ``(n, n_comp, nt, *space)``, the exact/reference field.
        rule_factory: N_s -> Gauss rule (e.g. ``lambda n: pce.gauss_rule(["legendre"], n)``).
        n_nodes: the sweep, ascending.
        exact_coefficients: ``(N_P, n_comp, nt, *space)`` from a refined rule.
        basis: the N_P-term basis of ``exact_coefficients``.
        weights: ``(nt, *space)`` space–time weights (:func:`spacetime_weights`).
        floor: absolute error below which points are excluded from the fits.
    """
    counts = np.asarray(sorted(set(int(n) for n in n_nodes)), dtype=np.int64)
    if counts.size < 2 or counts[0] < 1:
        raise AnalysisError(f"n_nodes: need >= 2 distinct Gauss sizes >= 1; got {list(n_nodes)}")
    max_err = np.empty(counts.size)
    tot_err = np.empty(counts.size)
    for i, n in enumerate(counts):  # a handful of rule sizes, each one vectorised
        rule = rule_factory(int(n))
        per_alpha = quadrature_coefficient_errors(
            exact_coefficients, field_fn(rule.nodes), rule, basis, weights
        )
        max_err[i] = per_alpha.max()
        tot_err[i] = np.sqrt(np.sum(per_alpha**2))
    keep = max_err > floor
    kappa = c_quad = rho = float("nan")
    if keep.sum() >= 2:
        # the algebraic fit is in log(k + 1); passing k = N_s - 1 makes it log N_s
        fit = fit_algebraic_decay(counts[keep] - 1, max_err[keep], min_degree=0)
        kappa, c_quad = fit.rate, fit.constant
        rho = fit_geometric_decay(counts[keep], max_err[keep], min_degree=0).rate
    return QuadratureRefinement(counts, max_err, tot_err, kappa, c_quad, rho, float(floor))


def projection_weight_constants(rule: pce.QuadratureRule, basis: pce.Basis) -> tuple[float, float]:
    """``(M_alpha, Lambda)``: the paper's M_α = max_{α,j} |ω_j Ψ_α(ξ_j)| and the valid
    Λ = max_α Σ_j |ω_j Ψ_α(ξ_j)| (weights summing to 1, see the module docstring)."""
    table = np.abs(basis.evaluate(rule.nodes) * rule.weights[:, None])  # (N_s, N_P)
    return float(table.max()), float(table.sum(axis=0).max())


def node_errors(reference_nodes: np.ndarray, surrogate_nodes: np.ndarray, weights: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """‖e_{p,j}‖_{L²(D)} and ‖e_{p,j}‖/‖w(ξ_j)‖ per node (Assumption assume:pinn_accuracy).

    ``reference_nodes``, ``surrogate_nodes``: ``(N, n_comp, nt, *space)``; returns two ``(N,)``.
    ``weights``: ``(nt, *space)`` space–time weights (:func:`spacetime_weights`).
    E_p = max of the first.
    """
    ref = np.asarray(reference_nodes, dtype=np.float64)
    err = l2_norm(ref - np.asarray(surrogate_nodes, dtype=np.float64), weights)
    return err, err / l2_norm(ref, weights)


def pinn_projection_error(reference_nodes: np.ndarray, surrogate_nodes: np.ndarray,
                          rule: pce.QuadratureRule, basis: pce.Basis, weights: np.ndarray
                          ) -> float:
    """ε_p = sqrt(Σ_{|α|≤P} ‖Σ_j ω_j e_{p,j} Ψ_α(ξ_j)‖²_{L²(D)}) (eq. before_sqrt without 1/N_s).

    ``reference_nodes``, ``surrogate_nodes``: ``(N_s, n_comp, nt, *space)`` at ``rule.nodes``.
    ``weights``: ``(nt, *space)`` space–time weights (:func:`spacetime_weights`).
    """
    diff = np.asarray(reference_nodes, dtype=np.float64) - np.asarray(surrogate_nodes)
    return float(np.sqrt(np.sum(l2_norm_squared(quadrature_sum(diff, rule, basis), weights))))


def measured_surrogate_error(
    reference_values: np.ndarray, surrogate_values: np.ndarray, fine_rule: pce.QuadratureRule,
    weights: np.ndarray,
) -> tuple[float, float, float]:
    """‖w − ŵ_P‖ in L²(D × Ξ) and L¹(D × Ξ), and ‖w‖_{L²(D×Ξ)}, Ξ by ``fine_rule``.

    Args:
        reference_values, surrogate_values: ``(N_f, n_comp, nt, *space)`` at ``fine_rule.nodes``.
        weights: ``(nt, *space)`` space–time weights (:func:`spacetime_weights`).

    Returns:
        ``(l2, l1, reference_l2)``. The L¹ integrand |e|₂ is not smooth in ξ where
        e changes sign, so its Gauss value is an approximation (the L² one is
        exact up to the degree of the rule).
    """
    ref = np.asarray(reference_values, dtype=np.float64)
    diff = ref - np.asarray(surrogate_values, dtype=np.float64)
    l2 = float(np.sqrt(fine_rule.weights @ l2_norm_squared(diff, weights)))
    l1 = float(fine_rule.weights @ l1_norm(diff, weights))
    ref_l2 = float(np.sqrt(fine_rule.weights @ l2_norm_squared(ref, weights)))
    return l2, l1, ref_l2


@dataclass(frozen=True)
class ErrorBudget:
    """Every term of eq. total_error_simplified for one surrogate (see module docstring).

    All norms are unnormalised L²(D × Ξ) (L¹ where named).
    """

    order: int
    n_nodes: int
    n_terms: int
    truncation: float
    truncation_fit: float
    c_r: float
    r: float
    quadrature_max: float
    quadrature_total: float
    c_quad: float
    kappa: float
    quadrature_geometric_rate: float
    Ep: float
    M_alpha: float
    Lambda: float
    pinn_term: float
    pinn_term_paper: float
    pinn_projection: float
    bound: float
    bound_paper: float
    bound_measured_terms: float
    measured: float
    measured_coefficients: float
    reference_norm: float
    measured_l1: float
    l1_bound: float
    domain_measure: float

    @classmethod
    def assemble(cls, *, order: int, n_nodes: int, n_terms: int, truncation: float,
                 truncation_fit: float, c_r: float, r: float,
                 refinement: QuadratureRefinement, quadrature_max: float,
                 quadrature_total: float, Ep: float, M_alpha: float, Lambda: float,
                 pinn_projection: float, measured: float, measured_coefficients: float,
                 reference_norm: float, measured_l1: float, domain_measure: float
                 ) -> ErrorBudget:
        """Combine the terms into the bounds (eqs. final_error and total_error_simplified)."""
        factor = np.sqrt(2.0 * n_terms)
        bound = truncation + factor * (quadrature_max + Lambda * Ep)
        bound_paper = truncation_fit + factor * (quadrature_max + M_alpha * Ep)
        bound_measured_terms = truncation + np.sqrt(2.0) * (quadrature_total + pinn_projection)
        return cls(
            order=order, n_nodes=n_nodes, n_terms=n_terms, truncation=truncation,
            truncation_fit=truncation_fit, c_r=c_r, r=r, quadrature_max=quadrature_max,
            quadrature_total=quadrature_total, c_quad=refinement.c_quad,
            kappa=refinement.kappa, quadrature_geometric_rate=refinement.geometric_rate,
            Ep=Ep, M_alpha=M_alpha, Lambda=Lambda, pinn_term=Lambda * Ep,
            pinn_term_paper=M_alpha * Ep, pinn_projection=pinn_projection,
            bound=float(bound), bound_paper=float(bound_paper),
            bound_measured_terms=float(bound_measured_terms), measured=measured,
            measured_coefficients=measured_coefficients, reference_norm=reference_norm,
            measured_l1=measured_l1, l1_bound=float(np.sqrt(domain_measure) * bound),
            domain_measure=domain_measure,
        )

    @staticmethod
    def n_terms_for(dimension: int, order: int) -> int:
        """N_P = C(M+P, P) (eq. number_of_terms)."""
        return comb(dimension + order, order)

    def as_dict(self) -> dict[str, float]:
        """Flat ``{name: float}``."""
        return {k: float(v) for k, v in asdict(self).items()}


def bound_verdict(budget: ErrorBudget) -> str:
    """A plain sentence: does each bound hold, how loose is it, and which term dominates."""
    parts = []
    for name, value in (("bound", budget.bound), ("bound_paper", budget.bound_paper),
                        ("bound_measured_terms", budget.bound_measured_terms)):
        if budget.measured <= 0:
            parts.append(f"{name}={value:.3e} (measured error is 0)")
        elif value >= budget.measured:
            parts.append(f"{name}={value:.3e} holds, {value / budget.measured:.1f}x the measured "
                         f"{budget.measured:.3e}")
        else:
            parts.append(f"{name}={value:.3e} FAILS: below the measured {budget.measured:.3e} "
                         f"({budget.measured / value:.2f}x)")
    factor = np.sqrt(2.0 * budget.n_terms)
    terms = {"truncation": budget.truncation, "quadrature": factor * budget.quadrature_max,
             "pinn": factor * budget.pinn_term}
    dominant = max(terms, key=terms.get)  # type: ignore[arg-type]
    parts.append(
        f"dominant term: {dominant} ({terms[dominant]:.3e}); looseness comes from the factor "
        f"sqrt(2 N_P)={factor:.2f} and from E_p being a max over nodes"
    )
    if budget.bound_paper < budget.measured:
        parts.append("the paper's M_alpha*E_p form omits the N_s factor of the stray 1/N_s and "
                     "is not a valid bound with weights summing to 1")
    if budget.measured_l1 > 0:
        holds = "holds" if budget.l1_bound >= budget.measured_l1 else "FAILS"
        parts.append(
            f"L1 (Corollary cor:pinn_pce_l1_error): bound {budget.l1_bound:.3e} {holds}, "
            f"{budget.l1_bound / budget.measured_l1:.1f}x the measured {budget.measured_l1:.3e} "
            f"(Cauchy-Schwarz alone gives sqrt(mu(D)) x measured L2 = "
            f"{np.sqrt(budget.domain_measure) * budget.measured:.3e})")
    if budget.truncation > 0 and np.isfinite(budget.truncation_fit):
        parts.append(
            f"truncation: the fitted algebraic C_r(1+P)^-r = {budget.truncation_fit:.3e} is "
            f"{budget.truncation_fit / budget.truncation:.1f}x the measured tail "
            f"{budget.truncation:.3e} (C_r weights every degree by (1+k)^r)")
    return "; ".join(parts)


def budget_table(budget: ErrorBudget, case: str) -> str:
    """The budget as a Markdown table: each term of eq. total_error_simplified, the bounds,
    the measured errors, each with how it was obtained (norms: unnormalised L²(D × Ξ))."""
    factor = float(np.sqrt(2.0 * budget.n_terms))
    rows = [
        ("truncation ‖w − w_P‖ (measured tail)", budget.truncation,
         "Parseval over exact coefficients of degree > P"),
        ("truncation C_r (1+P)^-r (fitted)", budget.truncation_fit,
         f"r = {budget.r:.3g}, C_r = {budget.c_r:.3g}"),
        ("sqrt(2 N_P) · C_quad N_s^-κ", factor * budget.quadrature_max,
         f"max_α ‖e_q,α‖ = {budget.quadrature_max:.3g} at N_s = {budget.n_nodes}; "
         f"fit κ = {budget.kappa:.3g}"),
        ("sqrt(2 N_P) · Λ E_p", factor * budget.pinn_term,
         f"E_p = {budget.Ep:.3g}, Λ = {budget.Lambda:.3g} (valid constant)"),
        ("sqrt(2 N_P) · M_α E_p (paper)", factor * budget.pinn_term_paper,
         f"M_α = {budget.M_alpha:.3g} (the paper's literal constant)"),
        ("bound = ε_P", budget.bound, "measured tail + valid terms"),
        ("bound (paper form)", budget.bound_paper, "fitted tail + M_α E_p"),
        ("bound (measured terms)", budget.bound_measured_terms,
         "tail + √2 (ε_q + ε_p), the proof with measured terms"),
        ("measured ‖w − ŵ_P‖", budget.measured, "Gauss rule over Ξ, PINN-PCE vs reference"),
        ("L¹ bound sqrt(μ(D)) · bound", budget.l1_bound,
         f"μ(D) = T·Π L_i = {budget.domain_measure:.4g}"),
        ("measured ‖w − ŵ_P‖_L¹", budget.measured_l1, "Gauss rule over Ξ"),
    ]
    lines = [f"Error budget of Theorem lem:pce_truncation, case {case} "
             f"(P = {budget.order}, N_s = {budget.n_nodes}, N_P = {budget.n_terms})", "",
             "| term | value | how |", "|---|---|---|"]
    lines += [f"| {name} | {value:.3e} | {how} |" for name, value, how in rows]
    lines += ["", bound_verdict(budget)]
    return "\n".join(lines)
