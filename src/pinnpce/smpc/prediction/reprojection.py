"""Moments under the posterior of ξ: re-projection of a prior-basis PCE on the posterior basis.

The PINN-PCE surrogate is an expansion in the prior's orthonormal basis,
w_P(ξ) = Σ_{k≤P} c_k ψ_k(ξ). Under the posterior p(ξ | y_0:k) (with its N_s-point
Gauss rule ξ^(j), ω_j and orthonormal basis φ_k, :mod:`pinnpce.smpc.estimation.xi_posterior`)
the SMPC needs

    z^(j) = w_P(ξ^(j))                           (node values, j = 1..N_s),
    ĉ_k   = Σ_j ω_j z^(j) φ_k(ξ^(j))            (eq. smpc_coeff_dyn in the posterior basis),
    μ = ĉ_0 (eq. smpc_mean_dyn),   Σ = Σ_{k≥1} ĉ_k ĉ_kᵀ (eq. smpc_cov_dyn).

For a field of degree P and a posterior basis of order P' the integrand z φ_k has
degree P + P' <= 2N_s − 1 when N_s >= (P + P' + 1)/2 (N_s >= P + 1 for P' = P): then
the ĉ_k are the exact posterior projections, μ the exact posterior mean E[w_P | y] and
Σ the exact posterior covariance of the degree-P polynomial (exact with respect to
the grid measure that represents the posterior).

:func:`anchor_node_states` re-anchors node states to a measured state estimate (the
``discretized`` map: the nodes keep the surrogate's spread around the estimate).
"""

from __future__ import annotations

import numpy as np

from pinnpce import pce

__all__ = ["anchor_node_states", "node_values", "reproject"]


def node_values(coefficients: np.ndarray, basis: pce.Basis, nodes: np.ndarray) -> np.ndarray:
    """w_P(ξ^(j)) = Σ_k c_k ψ_k(ξ^(j)) of a prior-basis PCE at new nodes.

    Args:
        coefficients: ``(N_P, *field)`` in the order of ``basis.multi_indices``.
        basis: the expansion's basis (M = 1 or any M; ``nodes`` must match).
        nodes: ``(N_s,)`` (M = 1) or ``(N_s, M)`` standard variables.

    Returns:
        ``(N_s, *field)`` node values.
    """
    return pce.PolynomialChaos(coefficients, basis)(nodes)


def reproject(
    coefficients: np.ndarray, basis: pce.Basis, rule: pce.QuadratureRule,
    posterior_basis: pce.Basis,
) -> tuple[np.ndarray, pce.PolynomialChaos]:
    """Node values at the posterior nodes and the expansion in the posterior basis.

    Args:
        coefficients: ``(N_P, *field)`` prior-basis coefficients (the surrogate's PCE).
        basis: their basis (prior family, order P).
        rule: the posterior's Gauss rule (``XiPosterior.rule``, N_s nodes).
        posterior_basis: the posterior-orthonormal basis (``XiPosterior.basis``, order P').

    Returns:
        ``values (N_s, *field)`` = w_P at ``rule.nodes`` and the posterior
        :class:`~pinnpce.pce.PolynomialChaos` (coefficients ``(P' + 1, *field)``; its
        ``mean()``, ``var()``, ``cov()`` are the posterior moments).

    Raises:
        ValueError: the projection would alias (2P' > 2N_s − 1), or the rule cannot
            integrate the degree-(P + P') products exactly (the moments would not be exact).
    """
    order, target = basis.order, posterior_basis.order
    exact_to = min(rule.degree_per_dimension)
    if order + target > exact_to:
        raise ValueError(
            f"rule: the posterior rule is exact to degree {exact_to}, but a degree-{order} field "
            f"projected on order {target} needs degree {order + target}: raise N_s to "
            f"{(order + target) // 2 + 1} or lower the orders"
        )
    values = node_values(coefficients, basis, rule.nodes)
    return values, pce.project(values, rule, posterior_basis)


def anchor_node_states(node_states: np.ndarray, weights: np.ndarray, estimate: np.ndarray
                       ) -> np.ndarray:
    """Shift node states so that their quadrature mean is the state estimate.

    z^(j) ← z^(j) − Σ_i ω_i z^(i) + ẑ: the nodes keep the surrogate's spread (their
    deviations from the mean, hence Σ of eq. smpc_cov_dyn) and take the mean from the
    measurement-based estimate ẑ (eq. smpc_initial: μ_{k|t} = μ_t from the estimate).

    Args:
        node_states: ``(N_s, *state)``.
        weights: ``(N_s,)`` quadrature weights ω_j (sum 1).
        estimate: ``(*state,)`` ẑ.

    Returns:
        ``(N_s, *state)`` anchored node states.
    """
    z = np.asarray(node_states, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    target = np.asarray(estimate, dtype=np.float64)
    if w.shape != (z.shape[0],) or target.shape != z.shape[1:]:
        raise ValueError(
            f"estimate/weights: expected weights ({z.shape[0]},) and estimate {z.shape[1:]} for "
            f"node states {z.shape}; got {w.shape} and {target.shape}"
        )
    if not np.all(np.isfinite(target)):
        raise ValueError("estimate: non-finite state estimate; keep the previous one instead")
    mean = np.tensordot(w, z, axes=(0, 0))
    return z - mean + target
