"""Moments of the predicted state from node states (eqs. smpc_coeff_dyn–smpc_cov_dyn).

The SMPC never forms the covariance matrix: every quantity it needs is a
linear or quadratic function of "deviation vectors" d_α with
Σ = Σ_α d_α d_αᵀ. Two moment maps provide them from an ensemble of states:

* :class:`PCEMoments` — the paper's non-intrusive projection. With
  Π_{αj} = ω_j Ψ_α(ξ^(j)) (quadrature weights summing to 1),
  c_α = Σ_j Π_{αj} z^(j) (eq. smpc_coeff_dyn), μ = c_0 (eq. smpc_mean_dyn)
  and Σ = Σ_{0<|α|≤P} c_α c_αᵀ (eq. smpc_cov_dyn); d_α = c_α, |α| > 0.
* :class:`SampleMoments` — Monte Carlo over n equally weighted samples (the
  baseline): μ = mean, d_s = (z_s − μ)/√n, so Σ is the (biased) sample
  covariance.

Both are linear maps of the ensemble, so their adjoints (used for the exact
gradients of the cost) are their transposes. Arrays: ensemble
``z (..., n_members, n)``, deviations ``(..., n_dev, n)``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from pinnpce import pce

__all__ = ["MomentMap", "ProjectionMoments", "PCEMoments", "SampleMoments"]


class MomentMap(Protocol):
    """Mean and covariance factors of an ensemble, with their adjoints."""

    n_members: int

    def mean(self, z: np.ndarray) -> np.ndarray:
        """z (..., n_members, n) -> μ (..., n)."""
        ...

    def deviations(self, z: np.ndarray) -> np.ndarray:
        """z (..., n_members, n) -> d (..., n_dev, n) with Σ = Σ_α d_α d_αᵀ."""
        ...

    def mean_adjoint(self, g_mean: np.ndarray) -> np.ndarray:
        """g_mean (..., n) -> (..., n_members, n): the transpose of :meth:`mean`."""
        ...

    def deviations_adjoint(self, g_dev: np.ndarray) -> np.ndarray:
        """g_dev (..., n_dev, n) -> (..., n_members, n): the transpose of :meth:`deviations`."""
        ...


@runtime_checkable
class ProjectionMoments(Protocol):
    """A moment map that is an explicit projection on an orthonormal basis (PCE):
    the Gauss–Newton update and the fused objective of the ``discretized`` map need it.

    Attributes:
        projection: (N_P, n_members) Π with c_α = Σ_j Π_{αj} z^(j) (eq. smpc_coeff_dyn).
        basis: the basis (``basis.zero_index``: the row of the mean).
    """

    projection: np.ndarray
    basis: Any


class PCEMoments:
    """Projection on the total-degree chaos of order P at the nodes (eq. smpc_coeff_dyn).

    Args:
        nodes: (N_s, M) standard ξ of the quadrature rule.
        weights: (N_s,) quadrature weights (probability measure, summing to 1).
        multi_indices: (N_P, M) exponents; the zero index must be present.
        families: polynomial family per dimension (``["legendre"]``; a family object, e.g.
            the posterior's, for an unregistered measure).
        transform: optional ``(N_P, N_P)`` T, lower triangular with T[0, 0] = 1: the
            expansion is in φ = T ψ (ψ the basis of ``multi_indices``), a basis made
            orthonormal for a rule that is not a Gauss rule of ψ's measure (the M = 2
            posterior's conditional rule, :mod:`pinnpce.smpc.estimation.xi_posterior_nd`).
            ``None``: φ = ψ (M > 1 works the same way: ``nodes (N_s, M)``, the total-degree
            or any multi-index set).
    """

    def __init__(
        self,
        nodes: np.ndarray,
        weights: np.ndarray,
        multi_indices: np.ndarray,
        families: list[Any] | tuple[Any, ...],
        transform: np.ndarray | None = None,
    ) -> None:
        nodes = np.asarray(nodes, dtype=np.float64)
        weights = np.asarray(weights, dtype=np.float64)
        if nodes.ndim != 2 or weights.shape != (nodes.shape[0],):
            raise ValueError(
                f"nodes must be (N_s, M) and weights (N_s,), got {nodes.shape} and {weights.shape}"
            )
        if not np.isclose(weights.sum(), 1.0, rtol=1e-10):
            raise ValueError(f"quadrature weights must sum to 1, got {weights.sum():.12g}")
        basis = pce.Basis.from_multi_indices(list(families), np.asarray(multi_indices))
        zero = basis.zero_index
        if zero is None:
            raise ValueError("multi_indices must contain the zero index (the mean term)")
        psi = basis.evaluate(nodes)  # (N_s, N_P)
        projection = (weights[:, None] * psi).T  # (N_P, N_s): Π_{αj} = ω_j Ψ_α(ξ_j)
        if transform is not None:  # Π_{αj} = ω_j φ_α(ξ_j), φ = T ψ
            projection = np.asarray(transform, dtype=np.float64) @ projection
        self.basis = basis
        self.nodes = nodes
        self.weights = weights
        self.n_members = nodes.shape[0]
        self.projection = projection
        self._mean_row = projection[zero]
        self._dev_rows = np.delete(projection, zero, axis=0)  # (N_P − 1, N_s)

    def coefficients(self, z: np.ndarray) -> np.ndarray:
        """z (..., N_s, n) -> c (..., N_P, n) (eq. smpc_coeff_dyn)."""
        return np.einsum("aj,...jn->...an", self.projection, z)

    def mean(self, z: np.ndarray) -> np.ndarray:
        """z (..., N_s, n) -> μ = c_0 (..., n) (eq. smpc_mean_dyn)."""
        return np.einsum("j,...jn->...n", self._mean_row, z)

    def deviations(self, z: np.ndarray) -> np.ndarray:
        """z (..., N_s, n) -> d = c_α, |α| > 0, (..., N_P − 1, n) (eq. smpc_cov_dyn)."""
        return np.einsum("aj,...jn->...an", self._dev_rows, z)

    def mean_adjoint(self, g_mean: np.ndarray) -> np.ndarray:
        """g_mean (..., n) -> (..., N_s, n): the transpose of :meth:`mean`."""
        return self._mean_row[:, None] * g_mean[..., None, :]

    def deviations_adjoint(self, g_dev: np.ndarray) -> np.ndarray:
        """g_dev (..., N_P − 1, n) -> (..., N_s, n): the transpose of :meth:`deviations`."""
        return np.einsum("aj,...an->...jn", self._dev_rows, g_dev)


class SampleMoments:
    """Monte Carlo moments of ``n_members`` equally weighted samples (biased covariance, 1/n)."""

    def __init__(self, n_members: int) -> None:
        if n_members < 2:
            raise ValueError(f"SampleMoments needs n_members >= 2, got {n_members}")
        self.n_members = int(n_members)
        self._scale = 1.0 / np.sqrt(n_members)

    def mean(self, z: np.ndarray) -> np.ndarray:
        """z (..., n_members, n) -> the sample mean μ (..., n)."""
        return z.mean(axis=-2)

    def deviations(self, z: np.ndarray) -> np.ndarray:
        """z (..., n_members, n) -> d_s = (z_s − μ)/√n_members (..., n_members, n)."""
        return (z - z.mean(axis=-2, keepdims=True)) * self._scale

    def mean_adjoint(self, g_mean: np.ndarray) -> np.ndarray:
        """g_mean (..., n) -> (..., n_members, n) (a read-only broadcast view): the
        transpose of :meth:`mean`."""
        shape = (*g_mean.shape[:-1], self.n_members, g_mean.shape[-1])
        return np.broadcast_to(g_mean[..., None, :] / self.n_members, shape)

    def deviations_adjoint(self, g_dev: np.ndarray) -> np.ndarray:
        """g_dev (..., n_members, n) -> (..., n_members, n): the transpose of
        :meth:`deviations`."""
        return (g_dev - g_dev.mean(axis=-2, keepdims=True)) * self._scale
