"""Fitters that build a :class:`PolynomialChaos` from node evaluations.

``project`` is non-intrusive spectral projection (eq. projection):

    ĉ_α = Σ_{j=1}^{N_s} ω_j ŵ(ξ_j) Ψ_α(ξ_j),

with quadrature weights summing to 1. The paper's eq. coefficient_error
carries an extra factor 1/N_s; it is not used here (with probability weights
it would scale every coefficient by 1/N_s). ``regress`` is least squares
min_c Σ_j (Σ_α c_α Ψ_α(ξ_j) - w(ξ_j))² from arbitrary samples.
"""

from __future__ import annotations

import numpy as np

from .basis import Basis
from .chaos import PolynomialChaos
from .errors import PCEError
from .quadrature import QuadratureRule
from .validation import as_float64, require_finite

__all__ = ["check_exactness", "check_values", "project", "regress"]


def check_values(values: np.ndarray, n_nodes: int, argument: str = "values") -> np.ndarray:
    """Validate node evaluations ``values (N, *field)``; return them as float64 ``(N, F)``.

    Raises:
        PCEError: the leading axis is not ``n_nodes`` or some entry is NaN/inf
            (the message gives the count and the index of the first).
    """
    v = as_float64(values, argument, f"(N={n_nodes}, *field)")
    if v.ndim == 0 or v.shape[0] != n_nodes:
        raise PCEError(
            f"{argument}: leading axis must index the {n_nodes} nodes/samples, i.e. shape "
            f"(N={n_nodes}, *field); got shape {v.shape}"
        )
    require_finite(v, argument, "fix the model/solver evaluations at those nodes before "
                                "projecting")
    return v.reshape(n_nodes, -1)


def check_rule_and_basis(rule: object, basis: object) -> None:
    """Raise :class:`PCEError` unless ``rule`` is a QuadratureRule and ``basis`` a Basis."""
    if not isinstance(rule, QuadratureRule):
        raise PCEError(f"rule: expected a QuadratureRule (pce.gauss_rule or pce.smolyak_rule); "
                       f"got {type(rule).__name__}")
    check_basis(basis)


def check_basis(basis: object) -> None:
    """Raise :class:`PCEError` unless ``basis`` is a :class:`Basis`."""
    if not isinstance(basis, Basis):
        raise PCEError(f"basis: expected a Basis (pce.total_degree or Basis.from_multi_indices);"
                       f" got {type(basis).__name__}")


def check_exactness(rule: QuadratureRule, basis: Basis) -> None:
    """Refuse a rule that cannot integrate Ψ_α Ψ_β exactly for all α, β of ``basis``.

    With P_i = max α_i and P = max |α|, projection is alias-free when
    2 P_i <= d_i for every dimension and 2 P <= the rule's total degree (implied
    by the first for tensor rules). For a Gauss rule of N_s points
    d_i = 2 N_s - 1, i.e. 2P <= 2N_s - 1.

    Raises:
        PCEError: naming the order and the rule size that conflict (or the argument
            that is not a rule / basis).
    """
    check_rule_and_basis(rule, basis)
    if rule.family_names != basis.family_names:
        raise PCEError(
            f"rule/basis: the quadrature families {list(rule.family_names)} differ from the "
            f"basis families {list(basis.family_names)}; build both from the same list"
        )
    per_dim = basis.multi_indices.max(axis=0)
    order = basis.order
    if rule.points_per_dimension is None and 2 * order > rule.total_degree:
        raise PCEError(
            f"order P={order} needs a rule exact to total degree 2P={2 * order}; the "
            f"{rule.description} is exact to total degree {rule.total_degree}; raise its level"
        )
    for dim, (p_i, d_i) in enumerate(zip(per_dim, rule.degree_per_dimension, strict=True)):
        if 2 * int(p_i) > d_i:
            where = f" in dimension {dim}" if basis.dimension > 1 else ""
            if rule.points_per_dimension is not None:
                n_s = rule.points_per_dimension[dim]
                raise PCEError(
                    f"order P={int(p_i)}{where} needs 2P={2 * int(p_i)} <= 2N_s-1, i.e. at least "
                    f"N_s={int(p_i) + 1} Gauss nodes per dimension; got N_s={n_s} (exact to "
                    f"degree 2N_s-1={2 * n_s - 1}): raise n_nodes to {int(p_i) + 1} or lower the "
                    f"order to {n_s - 1}"
                )
            raise PCEError(
                f"order P={int(p_i)}{where} needs a rule exact to degree 2P={2 * int(p_i)}; the "
                f"{rule.description} is exact to degree {d_i} there; raise its level"
            )


def project(
    values: np.ndarray, rule: QuadratureRule, basis: Basis, allow_aliasing: bool = False
) -> PolynomialChaos:
    """Non-intrusive spectral projection (eq. projection).

    One matrix product: coefficients (N_P, F) = (Ψᵀ diag ω) (N_P, N_s) @ values (N_s, F).

    Args:
        values: ``(N_s, *field)`` evaluations at ``rule.nodes``.
        rule: the quadrature rule (weights summing to 1).
        basis: the expansion basis; its families must match the rule's.
        allow_aliasing: skip :func:`check_exactness` (deliberately
            under-integrated projections only).

    Returns:
        :class:`PolynomialChaos` with coefficients ``(N_P, *field)``.

    Raises:
        PCEError: ``rule``/``basis`` of the wrong type or of other families, a rule too
            small for the basis (unless ``allow_aliasing``), or ``values`` of the wrong
            shape, complex or holding NaN/inf.
    """
    check_rule_and_basis(rule, basis)
    if not isinstance(allow_aliasing, bool | np.bool_):
        raise PCEError(f"allow_aliasing: expected True or False; got {allow_aliasing!r}")
    if rule.family_names != basis.family_names:
        raise PCEError(
            f"rule/basis: the quadrature families {list(rule.family_names)} differ from the "
            f"basis families {list(basis.family_names)}; build both from the same list"
        )
    if not allow_aliasing:
        check_exactness(rule, basis)
    v = as_float64(values, "values", f"(N={rule.n_nodes}, *field)")
    flat = check_values(v, rule.n_nodes)
    projector = basis.evaluate(rule.nodes).T * rule.weights       # (N_P, N_s)
    coefficients = projector @ flat                               # (N_P, F)
    return PolynomialChaos(coefficients.reshape(len(basis), *v.shape[1:]), basis)


def regress(xi: np.ndarray, values: np.ndarray, basis: Basis) -> PolynomialChaos:
    """Least-squares PCE from arbitrary samples.

    Args:
        xi: ``(n, M)`` standard variables, n >= N_P.
        values: ``(n, *field)`` evaluations at ``xi``.
        basis: the expansion basis.

    Returns:
        :class:`PolynomialChaos` with coefficients ``(N_P, *field)`` minimising
        the sum of squared residuals at the samples.

    Raises:
        PCEError: ``basis`` not a Basis, bad ``xi`` (shape, support, NaN), fewer samples
            than terms, bad ``values``, or a rank-deficient design.
    """
    check_basis(basis)
    psi = basis.evaluate(xi)                                       # (n, N_P)
    if psi.shape[0] < len(basis):
        raise PCEError(
            f"xi: least squares for N_P={len(basis)} terms needs at least {len(basis)} samples "
            f"(2-3 times more is advisable); got {psi.shape[0]}"
        )
    v = as_float64(values, "values", f"(n={psi.shape[0]}, *field)")
    flat = check_values(v, psi.shape[0])
    coefficients, _, rank, _ = np.linalg.lstsq(psi, flat, rcond=None)
    if rank < len(basis):
        raise PCEError(
            f"xi: the samples make the regression rank-deficient (rank {rank} < N_P="
            f"{len(basis)}); use more or better-spread samples"
        )
    return PolynomialChaos(coefficients.reshape(len(basis), *v.shape[1:]), basis)
