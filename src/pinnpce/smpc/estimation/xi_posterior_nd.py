"""Online learning of M = 2 uncertain parameters ξ = (ξ_1, ξ_2) on a tensor grid.

The posterior is that of :mod:`pinnpce.smpc.estimation.xi_posterior`,

    log p(ξ | y_0:k) = Σ_k log p_k(ξ_k) + sᵀψ̃(ξ) − ½ ψ̃(ξ)ᵀ Q ψ̃(ξ) (+ const),

with ψ̃ the non-constant functions of the prior's M-dimensional basis (the rows of the
surrogate's sensor PCE, ``model_indices``) and the same sufficient statistics (s, Q)
(:class:`~pinnpce.smpc.estimation.xi_posterior.LikelihoodStatistics`, M-agnostic).

Grid (:func:`_zoomed_grid`). G_1^M nodes (``grid_points`` per dimension): first the tensor
Gauss–Legendre grid on the prior's box (U[−1, 1]; N(0, 1) on ±(√(2T) + 1)), then a grid
that follows the posterior, correlated or not: the GL tensor grid of u ∈ [−R, R]^M mapped
to ξ = m + L u, with m and L (C = L Lᵀ) the mean and Cholesky factor of the covariance of
the previous grid's weighted nodes (the first from the previous update's frame), repeated
until (m, L) change by < 2 % (< 10 % with enough effective samples). R = 8 posterior
standard deviations (density e^{−32}), widened while the density on the grid's edge is
above max − 20; each line of the grid is cut to the prior's box (a posterior truncated by
U[−1, 1] stays a smooth integrand on every line). Weights = GL weight × Jacobian ×
exp(log p − max). (An axis-aligned box fails here: the bounding box of a thin correlated ridge is
wide, and its effective sample size falls to a few points.) The polynomial-root search of
M = 1 has no analogue (the superlevel set is a 2-D region).

The controller's rule from the *joint* posterior (a tensor rule of the marginals has no
correlation at all: ``marginal_rule``, kept for the comparison). With posterior mean m
``(M,)`` and covariance C = L Lᵀ (Cholesky) on the grid, the whitened coordinates
η = L⁻¹(ξ − m) are uncorrelated under the posterior. Per η_k the discrete marginal on the
grid gives recurrence coefficients by Stieltjes
(:func:`~pinnpce.pce.discrete_measure.stieltjes_recurrence`), an orthonormal family and its
N_s,1-point Gauss rule; their tensor rule (N_s,1^M nodes η_j, weights ω_j) mapped back,
ξ_j = m + L η_j, is the posterior's rule (``rule``, ξ coordinates), and the total-degree
basis of those families in η (``basis``, ``moment_nodes`` = η_j) is the moment map's:
its degree-1 functions are orthonormal under the joint posterior exactly (η uncorrelated,
unit variance), so the linear part of the predicted covariance is the joint one; for an
uncorrelated posterior (L diagonal) the rule is the marginal tensor rule. Where a whitened
node falls outside the prior's support (a wide posterior, correlated, near a corner of the
box: the surrogate is not defined there), that update takes the conditional Gauss rule of
the joint posterior instead (:func:`_conditional_rule`: Gauss nodes of the ξ_1 marginal,
and on each of their lines those of p(ξ_2 | ξ_1); every node in the box; ``rule_kind ==
"conditional"``), with the same basis in η (the families' support is the box in η) made
orthonormal for that rule's weights (``basis_transform``; the conditional rule is not a
Gauss rule of the η families' product measure).
Measured against the marginal tensor rule (``tests/smpc/test_xi_posterior_nd.py``,
``benchmarks/posterior_rule_m2.py``): Burgers M = 2 (quick-size surrogate, 5 × 5 nodes,
P = 3), 13 point measurements (4 sensors, σ_y = 0.003) give a posterior of correlation
0.88; against its fine grid, the joint rule reproduces the covariance of ξ to 3e-16 and
the controller's predicted std of u at t = 1, 3, 5 within 4.9 %, its 95 % PCE quantile
within 1.1 %; the marginal tensor rule has the covariance wrong by 64 % (correlation 0),
the std by 185 % and the quantile by 21 %.

Cost (``benchmarks/update_time_m.py --config paper``: Burgers, closed-form fields at 5 x 5
nodes, P = 3, the paper's horizon 100 and grid nx 256, one core, CPU clock, medians of 8
rounds at load ~12): the whole M = 2 update is about 2.0 x the M = 1 update of the same case
(9.0 ms against 4.4 ms; about half of it this posterior's update, the shift map at its 25
nodes taking its moments from the PCE coefficients,
:func:`~pinnpce.smpc.estimation.posterior_maps.coefficient_moments`); the conditional rule's
lines take one log-density evaluation and one batched Stieltjes / Golub–Welsch
(:func:`_line_gauss_rules`).

M > 2: refused (:class:`TensorPosteriorSettings`). A tensor grid costs G_1^M points; the
method there would be a Laplace approximation at the maximum (Newton on the polynomial log
density) refined by a Smolyak or importance-sampled particle set in the whitened
coordinates — not implemented.

Robustness as M = 1: non-finite measurements are skipped, an update whose weights are
non-finite or whose effective sample size is below ``min_ess`` falls back to the previous
posterior (``n_fallbacks``, ``last_event``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from pinnpce import pce
from pinnpce.smpc.estimation.xi_posterior import (
    LikelihoodStatistics,
    PosteriorFailure,
    as_batch,
    gauss_legendre_reference,
    int_at_least,
    positive_finite,
    prior_log_density,
)

__all__ = ["IDENTIFIED_STD_RATIO", "MAX_DIMENSION", "MAX_ZOOMS", "TensorPosteriorSettings",
           "TensorXiPosterior", "parameter_metrics", "prior_std", "rule_moment_errors",
           "tensor_prior_posterior", "update_tensor_posterior"]

LOG = logging.getLogger(__name__)

#: The tensor-grid posterior is implemented up to this many parameters.
MAX_DIMENSION = 2
#: The prior's box grid is kept while its effective sample size is this fraction of G.
BOX_ESS_FRACTION = 0.25
#: Zoom passes of the adaptive grid (:func:`_zoomed_grid`).
MAX_ZOOMS = 12
#: Half-width of the whitened grid in posterior standard deviations (density e^{-R²/2}).
WHITENED_RADIUS = 8.0
#: Widened up to this (a non-Gaussian tail).
MAX_WHITENED_RADIUS = 30.0
#: The log density on the grid's edge must be this far below its maximum.
EDGE_DROP = 20.0


@dataclass(frozen=True, eq=False)
class TensorPosteriorSettings:
    """How the M = 2 posterior is represented (validated; a ValueError names the field).

    Attributes:
        noise_std: σ_y > 0 of the measurement.
        priors: the M prior families (names or family objects; ``legendre`` or ``hermite``).
        n_nodes: N_s,1, Gauss nodes per dimension of the controller's rule (N_s,1^M in all).
        order: P, total degree of the posterior basis (<= N_s,1 − 1).
        model_indices: ``(N_m, M)`` multi-indices of the model rows in the prior basis
            (row 0 the zero index); ``None``: the total-degree basis of order ``order``.
        model_error_std: σ_m >= 0 added in quadrature to σ_y.
        grid_points: G_1 per dimension of the fine grid (>= 4 N_s,1).
        min_ess: fall back below this effective sample size; ``None``: 2 N_s,1^M.
        log_density_floor: T of the superlevel set.
    """

    noise_std: float
    priors: tuple[str | pce.OrthonormalFamily, ...]
    n_nodes: int
    order: int
    model_indices: np.ndarray | None = None
    model_error_std: float = 0.0
    grid_points: int = 64
    min_ess: float | None = None
    log_density_floor: float = 50.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "noise_std", positive_finite(self.noise_std, "noise_std", "σ_y"))
        set_(self, "model_error_std", positive_finite(
            self.model_error_std, "model_error_std", "σ_m", allow_zero=True))
        priors = tuple(self.priors) if isinstance(self.priors, list | tuple) else (self.priors,)
        if not 2 <= len(priors) <= MAX_DIMENSION:
            raise ValueError(f"priors: the tensor-grid posterior takes M = 2 parameters; got "
                             f"M = {len(priors)} (M = 1: PosteriorSettings; M > 2 is not "
                             "implemented: a tensor grid costs G^M points)")
        try:
            families = tuple(pce.get_family(p) for p in priors)
        except pce.PCEError as exc:
            raise ValueError(f"priors: {exc}") from None
        for fam in families:
            if prior_log_density(fam) is None:
                raise ValueError(f"priors: the tensor-grid posterior needs each prior's "
                                 f"density (legendre, hermite); {fam.name!r} has none here")
        set_(self, "priors", families)
        n = int_at_least(self.n_nodes, "n_nodes", 1, "N_s per dimension")
        order = int_at_least(self.order, "order", 0, "the posterior basis order P")
        if order > n - 1:
            raise ValueError(f"order: P={order} needs n_nodes >= {order + 1} per dimension")
        set_(self, "model_indices", _model_indices(self.model_indices, families, order))
        set_(self, "grid_points", int_at_least(self.grid_points, "grid_points", 4 * n,
                                                "grid_points per dimension (>= 4 N_s)"))
        min_ess = 2.0 * n ** len(families) if self.min_ess is None else self.min_ess
        set_(self, "min_ess", positive_finite(min_ess, "min_ess", "the minimum ESS"))
        set_(self, "log_density_floor", positive_finite(
            self.log_density_floor, "log_density_floor", "T (log-density floor)"))

    @property
    def dimension(self) -> int:
        return len(self.priors)

    @property
    def likelihood_variance(self) -> float:
        """σ² = σ_y² + σ_m²."""
        return self.noise_std**2 + self.model_error_std**2

    @cached_property
    def model_basis(self) -> pce.Basis:
        """The prior basis of the model rows (``model_indices`` order)."""
        return pce.Basis.from_multi_indices(list(self.priors), self.model_indices)


def _model_indices(indices: object, families: tuple[pce.OrthonormalFamily, ...], order: int
                   ) -> np.ndarray:
    if indices is None:
        return pce.total_degree(list(families), order).multi_indices
    out = np.asarray(indices, dtype=np.int64)
    if out.ndim != 2 or out.shape[1] != len(families) or np.any(out[0] != 0):
        raise ValueError(f"model_indices: expected (N_m, M={len(families)}) multi-indices with "
                         f"the zero index first; got shape {out.shape}")
    return out


def _prior_box(family: pce.OrthonormalFamily, floor: float) -> tuple[float, float]:
    lower, upper = family.support
    radius = np.sqrt(2.0 * floor) + 1.0
    return max(float(lower), -radius), min(float(upper), radius)


def _tensor_grid(box: np.ndarray, points: int) -> tuple[np.ndarray, np.ndarray]:
    """GL tensor grid on ``box (M, 2)``: nodes ``(G^M, M)``, weights ``(G^M,)`` (box volume)."""
    t, w = gauss_legendre_reference(points)
    axes = [0.5 * (lo + hi) + 0.5 * (hi - lo) * t for lo, hi in box]
    scales = [0.5 * (hi - lo) * w for lo, hi in box]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, box.shape[0])
    weights = np.prod(np.stack(np.meshgrid(*scales, indexing="ij"), axis=-1), axis=-1).ravel()
    return nodes, weights


def _log_density(settings: TensorPosteriorSettings, statistics: LikelihoodStatistics,
                 xi: np.ndarray) -> np.ndarray:
    """log prior + log-likelihood (+ const) at ``xi (n, M)`` -> ``(n,)``."""
    tail = settings.model_basis.evaluate(xi)[:, 1:]
    # sᵀψ̃ − ½ ψ̃ᵀQψ̃ (LikelihoodStatistics.log_likelihood, as one matrix product)
    value = tail @ statistics.linear - 0.5 * np.sum((tail @ statistics.quadratic) * tail, axis=1)
    for k, fam in enumerate(settings.priors):
        log_prior = prior_log_density(fam)
        if np.any(log_prior):  # Legendre: log p(ξ_k) = 0
            value = value + np.polynomial.polynomial.polyval(xi[:, k], log_prior)
    return value


def _grid_moments(nodes: np.ndarray, weights: np.ndarray, spacing: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Mean ``(M,)`` and Cholesky factor ``(M, M)`` of the weighted grid, the covariance
    floored by (spacing/2)² per dimension (a posterior the grid does not resolve yet)."""
    w = weights / np.sum(weights)
    mean = w @ nodes
    centred = nodes - mean
    cov = (w[:, None] * centred).T @ centred + np.diag((0.5 * spacing) ** 2)
    return mean, np.linalg.cholesky(cov)


def _weighted_log_density(settings: TensorPosteriorSettings, statistics: LikelihoodStatistics,
                          nodes: np.ndarray, inside: np.ndarray) -> np.ndarray:
    log_p = np.full(nodes.shape[0], -np.inf)
    log_p[inside] = _log_density(settings, statistics, nodes[inside])
    if not np.all(np.isfinite(log_p[inside])) or not np.any(inside):
        raise PosteriorFailure("non-finite log density on the grid")
    return log_p


def _whitened_grid(mean: np.ndarray, chol: np.ndarray, radius: float, box: np.ndarray,
                   points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """GL grid of ξ = m + L u (M = 2, L lower triangular), u_1 ∈ [−R, R] and, per u_1 node,
    u_2 ∈ [−R, R], each cut to the prior's ``box (2, 2)`` (the box in u is a parallelogram:
    the cut keeps the truncated integrand smooth on every line). Returns nodes ``(G², 2)``,
    weights ``(G²,)`` (GL weight × Jacobian; 0 on an empty line) and the edge mask ``(G²,)``
    (nodes at an end set by R, not by the box)."""
    t, w = gauss_legendre_reference(points)
    (l11, _), (l21, l22) = chol
    a1 = max(-radius, (box[0, 0] - mean[0]) / l11)
    b1 = min(radius, (box[0, 1] - mean[0]) / l11)
    if not b1 > a1:
        raise PosteriorFailure("the posterior's grid left the prior's support")
    u1 = 0.5 * (a1 + b1) + 0.5 * (b1 - a1) * t
    base = mean[1] + l21 * u1                                          # (G,)
    a2 = np.maximum(-radius, (box[1, 0] - base) / l22)
    b2 = np.minimum(radius, (box[1, 1] - base) / l22)
    half2 = np.maximum(0.5 * (b2 - a2), 0.0)
    u2 = 0.5 * (a2 + b2)[:, None] + half2[:, None] * t[None, :]        # (G, G)
    weights = (0.5 * (b1 - a1) * w)[:, None] * half2[:, None] * w[None, :] * l11 * l22
    xi1 = np.broadcast_to((mean[0] + l11 * u1)[:, None], u2.shape)
    nodes = np.stack([xi1, base[:, None] + l22 * u2], axis=-1).reshape(-1, 2)
    edge = np.zeros(u2.shape, dtype=bool)
    edge[0, :], edge[-1, :] = a1 == -radius, b1 == radius
    edge[:, 0] |= a2 == -radius
    edge[:, -1] |= b2 == radius
    return nodes, weights.ravel(), edge.ravel() & (weights.ravel() > 0)


def _zoomed_grid(settings: TensorPosteriorSettings, statistics: LikelihoodStatistics,
                 start: tuple[np.ndarray, np.ndarray] | None
                 ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """The adaptive grid of the module docstring: nodes ``(G, M)``, weights ``(G,)`` and the
    frame (m, L) it was built in (None: the prior's box).

    ``start``: the previous posterior's frame (None: begin on the prior's box; kept when its
    effective sample size is >= :data:`BOX_ESS_FRACTION` G). Then, until the mean and the
    Cholesky factor L of the grid's covariance change by < 2 % (of L), or by < 10 % with an
    effective sample size >= ``min_ess`` (the frame covers the posterior), at most
    :data:`MAX_ZOOMS` passes: the GL grid u ∈ [−R, R]^M mapped to ξ = m + L u and cut to
    the prior's box (:func:`_whitened_grid`; R = :data:`WHITENED_RADIUS`, widened ×1.5 while
    the density on the grid's edge is above max − :data:`EDGE_DROP`), weights GL weight ×
    Jacobian × exp(log p − max)."""
    g, dim = settings.grid_points, settings.dimension
    prior_box = np.array([_prior_box(f, settings.log_density_floor) for f in settings.priors])
    if start is None:
        nodes, weights = _tensor_grid(prior_box, g)
        log_p = _weighted_log_density(settings, statistics, nodes, np.ones(g**dim, bool))
        weights = weights * np.exp(log_p - np.max(log_p))
        if pce.effective_sample_size(weights / np.sum(weights)) >= BOX_ESS_FRACTION * g**dim:
            return nodes, weights, None
        start = _grid_moments(nodes, weights, (prior_box[:, 1] - prior_box[:, 0]) / g)
    mean, chol = start
    radius = WHITENED_RADIUS
    for _ in range(MAX_ZOOMS):
        nodes, weights, edge = _whitened_grid(mean, chol, radius, prior_box, g)
        inside = weights > 0
        log_p = _weighted_log_density(settings, statistics, nodes, inside)
        peak = float(np.max(log_p))
        weights = weights * np.exp(log_p - peak)
        if np.any(edge) and np.max(log_p[edge]) > peak - EDGE_DROP \
                and radius < MAX_WHITENED_RADIUS:
            radius *= 1.5
            continue
        frame = (mean, chol)
        spacing = np.abs(chol).sum(axis=1) * 2.0 * radius / g
        new_mean, new_chol = _grid_moments(nodes, weights, 0.05 * spacing)
        change = (np.linalg.norm(new_chol - chol) + np.linalg.norm(new_mean - mean)
                  ) / np.linalg.norm(chol)
        ess = pce.effective_sample_size(weights / np.sum(weights))
        if change < 0.02 or (change < 0.1 and ess >= settings.min_ess):  # type: ignore[operator]
            break
        mean, chol, radius = new_mean, new_chol, WHITENED_RADIUS  # widening: per frame
    return nodes, weights, frame


@dataclass(frozen=True, eq=False)
class TensorXiPosterior:
    """The M = 2 posterior after some measurements, its joint rule and moment basis.

    Attributes:
        settings, statistics: as :class:`~pinnpce.smpc.estimation.xi_posterior.XiPosterior`.
        grid_nodes: ``(G, M)`` the fine grid ξ_g; grid_weights: ``(G,)`` (sum 1).
        mean: ``(M,)``; covariance: ``(M, M)``; std: ``(M,)`` per parameter.
        cholesky: ``(M, M)`` L with covariance = L Lᵀ (the whitening, module docstring).
        families: the M orthonormal families of the whitened marginals η_k (support: the
            prior's box in η).
        rule: the joint rule in ξ (``rule.nodes (N_s, M)``, ``rule.weights (N_s,)``).
        moment_nodes: ``(N_s, M)`` the same nodes in η (where ``basis`` is evaluated).
        basis: total-degree basis of order P in ``families``.
        ess: effective sample size of the grid weights.
        n_updates, n_skipped, n_fallbacks, last_event: as M = 1.
        rule_kind: ``"whitened"`` (the whitened tensor rule) or ``"conditional"`` (the
            conditional Gauss rule, where a whitened node left the prior's support).
        basis_transform: ``(N_P, N_P)`` T of the conditional rule: the moment basis is
            φ = T ψ(η), orthonormal for the rule's weights (Cholesky of their Gram matrix);
            ``None`` for the whitened tensor rule (a Gauss rule of ψ's measure).
        frame: (m ``(M,)``, L ``(M, M)``) the fine grid was built in (None: the prior's
            box); the next update starts its grid there.
    """

    settings: TensorPosteriorSettings
    statistics: LikelihoodStatistics
    grid_nodes: np.ndarray
    grid_weights: np.ndarray
    mean: np.ndarray
    covariance: np.ndarray
    cholesky: np.ndarray
    families: tuple[pce.OrthonormalFamily, ...]
    rule: pce.QuadratureRule
    moment_nodes: np.ndarray
    basis: pce.Basis
    ess: float
    n_updates: int = 0
    n_skipped: int = 0
    n_fallbacks: int = 0
    last_event: str = "prior"
    rule_kind: str = "whitened"
    basis_transform: np.ndarray | None = field(default=None, repr=False)
    frame: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def std(self) -> np.ndarray:
        """``(M,)`` the posterior standard deviation of each ξ_k."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def correlation(self) -> float:
        """The posterior correlation of ξ_1 and ξ_2."""
        s = self.std
        return float(self.covariance[0, 1] / (s[0] * s[1])) if np.all(s > 0) else 0.0

    @property
    def nodes(self) -> np.ndarray:
        """``(N_s, M)`` the joint rule's nodes ξ_j."""
        return self.rule.nodes

    @property
    def weights(self) -> np.ndarray:
        """``(N_s,)`` its weights (sum 1)."""
        return self.rule.weights

    def whiten(self, xi: np.ndarray) -> np.ndarray:
        """η = L⁻¹(ξ − m) of ``xi (n, M)`` -> ``(n, M)``."""
        centred = np.asarray(xi, dtype=np.float64) - self.mean
        return np.linalg.solve(self.cholesky, centred.T).T

    def moment_basis(self, xi: np.ndarray) -> np.ndarray:
        """The moment basis φ_α at ``xi (n, M)`` -> ``(n, N_P)`` (ψ(η), or T ψ(η))."""
        psi = self.basis.evaluate(self.whiten(xi))
        return psi if self.basis_transform is None else psi @ self.basis_transform.T

    def basis_coordinates(self, xi: np.ndarray) -> np.ndarray:
        """``xi (n, M)`` in the coordinates ``basis`` takes (η) -> ``(n, M)``."""
        return self.whiten(xi)

    def marginal_rule(self) -> pce.QuadratureRule:
        """The tensor Gauss rule of the ξ marginals (no correlation; for the comparison)."""
        if "marginal" not in self._cache:
            fams = [_discrete_family(self.grid_nodes[:, k], self.grid_weights,
                                     self.settings.n_nodes, f"marginal{k}")
                    for k in range(self.settings.dimension)]
            self._cache["marginal"] = pce.gauss_rule(fams, self.settings.n_nodes)
        return self._cache["marginal"]


def _discrete_family(values: np.ndarray, weights: np.ndarray, n_nodes: int, name: str,
                     support: tuple[float, float] | None = None) -> pce.OrthonormalFamily:
    """Orthonormal family of the discrete measure Σ_g w_g δ(values_g), by Stieltjes;
    ``support`` (default the values' range): where its polynomials may be evaluated."""
    try:
        a, b = pce.stieltjes_recurrence(values, weights, n_nodes + 1)
    except ValueError as exc:
        raise PosteriorFailure(str(exc)) from None
    if support is None:
        support = (float(values.min()), float(values.max()))

    def sampler(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        return rng.choice(values, size=shape, p=weights)

    return pce.family_from_recurrence(a, b, name=name, distribution=f"posterior {name}",
                                      support=support, sampler=sampler)


def _whitened_box(settings: TensorPosteriorSettings, mean: np.ndarray, chol: np.ndarray
                  ) -> list[tuple[float, float]]:
    """Per η_k the range of the prior's box (its corners) under η = L⁻¹(ξ − m): where the
    posterior's whitened coordinates live."""
    box = np.array([_prior_box(f, settings.log_density_floor) for f in settings.priors])
    corners = np.stack(np.meshgrid(*box, indexing="ij"), axis=-1).reshape(-1, box.shape[0])
    eta = np.linalg.solve(chol, (corners - mean).T).T
    return [(float(lo), float(hi)) for lo, hi in zip(eta.min(axis=0), eta.max(axis=0),
                                                      strict=True)]


def _line_gauss_rules(lines: np.ndarray, weights: np.ndarray, n: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The n-point Gauss rules of L discrete measures at once: ``lines (L, G)`` points and
    ``weights (L, G)`` (each row normalised here). Per row, as
    :func:`~pinnpce.pce.discrete_measure.stieltjes_recurrence` and
    :func:`~pinnpce.pce.quadrature.gauss_rule_1d` (Golub–Welsch, Christoffel weights
    ω_j = 1 / Σ_{k<n} ψ_k(t_j)²) in the coordinate t of the row scaled to [−1, 1], batched:
    Stieltjes on the (L, G) table, the eigenvalues of the L Jacobi matrices in one call.
    Returns nodes ``(L, n)`` ascending and weights ``(L, n)`` (rows summing to 1).

    Raises:
        PosteriorFailure: a row with non-finite or no positive weights, or supporting fewer
            than n orthogonal polynomials.
    """
    w = weights / np.sum(weights, axis=1, keepdims=True)
    if not (np.all(np.isfinite(w)) and np.all(w >= 0)):
        raise PosteriorFailure("a conditional line's weights are not a measure")
    lo = np.min(np.where(w > 0, lines, np.inf), axis=1, keepdims=True)
    hi = np.max(np.where(w > 0, lines, -np.inf), axis=1, keepdims=True)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    scale = np.where(half > 0, half, 1.0)
    t = (lines - centre) / scale
    a, b = np.empty((len(t), n)), np.ones((len(t), n))
    q_prev, q = np.zeros_like(t), np.ones_like(t)
    for k in range(n):
        a[:, k] = np.sum(w * t * q * q, axis=1)
        if k + 1 == n:
            break
        r = (t - a[:, k:k + 1]) * q - np.sqrt(b[:, k:k + 1]) * q_prev
        b[:, k + 1] = np.sum(w * r * r, axis=1)
        if not np.all(b[:, k + 1] > 0):
            raise PosteriorFailure(f"a conditional line supports only {k + 1} orthogonal "
                                   "polynomials")
        q_prev, q = q, r / np.sqrt(b[:, k + 1:k + 2])
    off = np.sqrt(b[:, 1:])
    jacobi = np.zeros((len(t), n, n))
    jacobi[:, np.arange(n), np.arange(n)] = a
    jacobi[:, np.arange(1, n), np.arange(n - 1)] = off
    nodes = np.linalg.eigvalsh(jacobi)                                        # (L, n)
    psi_prev, psi, christoffel = np.zeros_like(nodes), np.ones_like(nodes), np.ones_like(nodes)
    for k in range(n - 1):
        psi_prev, psi = psi, ((nodes - a[:, k:k + 1]) * psi - np.sqrt(b[:, k:k + 1]) * psi_prev
                              ) / off[:, k:k + 1]
        christoffel = christoffel + psi * psi
    rule_weights = 1.0 / christoffel
    return centre + scale * nodes, rule_weights / np.sum(rule_weights, axis=1, keepdims=True)


def _conditional_rule(settings: TensorPosteriorSettings, statistics: LikelihoodStatistics,
                      grid: tuple[np.ndarray, np.ndarray], mean: np.ndarray,
                      covariance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The conditional Gauss rule of the joint posterior (M = 2), inside the prior's box:
    the N_s,1 Gauss nodes x_i (weights v_i) of the ξ_1 marginal on the grid, then on each
    line ξ_1 = x_i the N_s,1 Gauss nodes y_ij (weights v_ij) of p(ξ_2 | x_i) (a GL line of G_1
    points over its Gaussian-approximation range ± R σ, cut to the box, weighted by the
    density; the N_s,1 lines' densities in one evaluation, their rules at once,
    :func:`_line_gauss_rules`). Returns nodes ``(N_s, 2)`` (x_i, y_ij) and weights
    ``(N_s,)`` v_i v_ij."""
    n, g = settings.n_nodes, settings.grid_points
    nodes, weights = grid
    first_nodes, first_weights = pce.gauss_rule_1d(
        _discrete_family(nodes[:, 0], weights, n, "xi1"), n)
    box = np.array([_prior_box(f, settings.log_density_floor) for f in settings.priors])
    slope = covariance[1, 0] / covariance[0, 0]
    spread = WHITENED_RADIUS * np.sqrt(max(covariance[1, 1] - slope * covariance[1, 0], 0.0))
    t, w = gauss_legendre_reference(g)
    centre = mean[1] + slope * (first_nodes - mean[0])                      # (N_s,1,)
    lo, hi = np.maximum(box[1, 0], centre - spread), np.minimum(box[1, 1], centre + spread)
    if not np.all(hi > lo):
        raise PosteriorFailure("a conditional line of the posterior is empty")
    lines = 0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * t[None, :]  # (N_s,1, G_1)
    points = np.column_stack([np.repeat(first_nodes, g), lines.ravel()])
    log_p = _log_density(settings, statistics, points).reshape(n, g)
    line_w = w[None, :] * np.exp(log_p - np.max(log_p, axis=1, keepdims=True))
    second_nodes, second_weights = _line_gauss_rules(lines, line_w, n)       # (N_s,1, N_s,1)
    out_nodes = np.stack([np.repeat(first_nodes, n), second_nodes.ravel()], axis=1)
    return out_nodes, (first_weights[:, None] * second_weights).ravel()


def _build(settings: TensorPosteriorSettings, statistics: LikelihoodStatistics,
           counters: dict[str, object], start: tuple[np.ndarray, np.ndarray] | None = None
           ) -> TensorXiPosterior:
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        nodes, weights, frame = _zoomed_grid(settings, statistics, start)
    if not (np.all(np.isfinite(weights)) and np.sum(weights) > 0):
        raise PosteriorFailure("non-finite or zero grid weights")
    weights = weights / np.sum(weights)
    ess = pce.effective_sample_size(weights)
    if ess < settings.min_ess:  # type: ignore[operator]
        raise PosteriorFailure(f"effective sample size {ess:.3g} < min_ess "
                                f"{settings.min_ess:g} on the tensor grid")
    mean = weights @ nodes
    centred = nodes - mean
    covariance = (weights[:, None] * centred).T @ centred
    try:
        chol = np.linalg.cholesky(covariance)
    except np.linalg.LinAlgError:
        raise PosteriorFailure("singular posterior covariance") from None
    eta = np.linalg.solve(chol, centred.T).T
    accepted = statistics.n_measurements
    families = tuple(_discrete_family(eta[:, k], weights, settings.n_nodes,
                                      f"posterior@{accepted}.eta{k + 1}", support=support)
                     for k, support in enumerate(_whitened_box(settings, mean, chol)))
    eta_rule = pce.gauss_rule(list(families), settings.n_nodes)
    xi_nodes = mean + eta_rule.nodes @ chol.T
    rule = replace(eta_rule, nodes=xi_nodes,
                   description=f"joint posterior rule (whitened tensor of {eta_rule.description})")
    rule_kind = "whitened"
    lower, upper = np.array([f.support for f in settings.priors]).T
    if np.any(xi_nodes < lower) or np.any(xi_nodes > upper):
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):
            cond_nodes, cond_weights = _conditional_rule(settings, statistics, (nodes, weights),
                                                         mean, covariance)
        rule = replace(eta_rule, nodes=cond_nodes, weights=cond_weights,
                       description="joint posterior rule (conditional Gauss rule)")
        rule_kind = "conditional"
    moment_nodes = np.linalg.solve(chol, (rule.nodes - mean).T).T
    basis = pce.total_degree(list(families), settings.order)
    transform = None
    if rule_kind == "conditional":
        psi = basis.evaluate(moment_nodes)
        gram = (rule.weights[:, None] * psi).T @ psi
        try:
            transform = np.linalg.inv(np.linalg.cholesky(gram))
        except np.linalg.LinAlgError:
            raise PosteriorFailure("the conditional rule does not resolve the basis") from None
    return TensorXiPosterior(settings, statistics, nodes, weights, mean, covariance, chol,
                             families, rule, moment_nodes, basis, ess, rule_kind=rule_kind,
                             basis_transform=transform, frame=frame, **counters)  # type: ignore[arg-type]


def tensor_prior_posterior(settings: TensorPosteriorSettings) -> TensorXiPosterior:
    """The M = 2 posterior before any measurement (the prior on the tensor grid)."""
    if not isinstance(settings, TensorPosteriorSettings):
        raise ValueError(f"settings: expected TensorPosteriorSettings, got "
                         f"{type(settings).__name__}")
    n_terms = settings.model_indices.shape[0]  # type: ignore[union-attr]
    return _build(settings, LikelihoodStatistics.empty(n_terms), {})


def update_tensor_posterior(posterior: TensorXiPosterior, measurement: np.ndarray,
                            model_coefficients: np.ndarray) -> TensorXiPosterior:
    """Absorb ``measurement (n_y,)`` or ``(k, n_y)`` with the model rows ``model_coefficients
    (N_m, n_y)`` or ``(k, N_m, n_y)`` (prior basis, ``settings.model_indices`` order);
    skips and fallbacks as :func:`~pinnpce.smpc.estimation.xi_posterior.update_posterior`."""
    settings = posterior.settings
    n_terms = settings.model_indices.shape[0]  # type: ignore[union-attr]
    y, model = as_batch(measurement, model_coefficients, n_terms)
    finite = np.all(np.isfinite(y), axis=1)
    skipped = int(np.count_nonzero(~finite))
    counters = {"n_updates": posterior.n_updates + y.shape[0],
                "n_skipped": posterior.n_skipped + skipped,
                "n_fallbacks": posterior.n_fallbacks}
    if not finite.any():
        return replace(posterior, last_event="skipped: non-finite measurement", **counters)
    statistics = posterior.statistics.absorbed(model[finite], y[finite],
                                               settings.likelihood_variance)
    try:
        new = _build(settings, statistics, counters, posterior.frame)
    except PosteriorFailure as failure:
        LOG.warning("xi posterior (M = 2): update %d falls back (%s)", counters["n_updates"],
                    failure)
        counters["n_fallbacks"] = posterior.n_fallbacks + 1
        return replace(posterior, last_event=f"fallback: {failure}", **counters)
    event = "updated" if not skipped else f"updated; skipped {skipped} non-finite measurement(s)"
    return replace(new, last_event=event)


def rule_moment_errors(posterior: TensorXiPosterior, rule: pce.QuadratureRule
                       ) -> dict[str, float]:
    """Errors of a rule's mean and covariance of ξ against the posterior's fine grid.

    ``rule``: ``nodes (N_s, M)`` in ξ, ``weights (N_s,)``. Returns ``mean_abs_error`` (max
    |Δm_k| / std_k), ``covariance_rel_error`` (‖ΔC‖_F / ‖C‖_F) and ``correlation_error``.
    """
    m = rule.weights @ rule.nodes
    c = (rule.weights[:, None] * (rule.nodes - m)).T @ (rule.nodes - m)
    s = np.sqrt(np.diag(c))
    corr = float(c[0, 1] / (s[0] * s[1])) if np.all(s > 0) else 0.0
    return {
        "mean_abs_error": float(np.max(np.abs(m - posterior.mean) / posterior.std)),
        "covariance_rel_error": float(np.linalg.norm(c - posterior.covariance)
                                      / np.linalg.norm(posterior.covariance)),
        "correlation_error": abs(corr - posterior.correlation),
    }


#: A parameter is identified when its posterior std is at most this fraction of the prior's.
IDENTIFIED_STD_RATIO = 0.1


def prior_std(families: tuple[pce.OrthonormalFamily, ...]) -> np.ndarray:
    """``(M,)`` the prior standard deviation of each ξ_k (√b_1 of its recurrence)."""
    return np.array([float(f.recurrence_coefficients(2)[1][1]) ** 0.5 for f in families])


def parameter_metrics(posteriors: list[TensorXiPosterior], xi_true: np.ndarray
                      ) -> dict[str, float]:
    """Per parameter k = 1..M, over B plants' final posteriors and ``xi_true (B, M)``:

    ``xi_<k>_posterior_std_mean``/``_max``, ``xi_<k>_prior_std``, ``xi_<k>_std_ratio_max``
    (max std / prior std), ``xi_<k>_abs_error_mean`` (|E[ξ_k | y] − ξ_k,true|),
    ``xi_<k>_coverage_2sigma`` (fraction of plants within 2 posterior std) and
    ``xi_<k>_identified`` (1 where std_ratio_max <= :data:`IDENTIFIED_STD_RATIO`, else 0);
    ``posterior_correlation_mean``; ``n_conditional_rule`` (plants whose final posterior
    took the conditional Gauss rule) and, for the controller's joint rule against the tensor
    rule of the marginals (:func:`rule_moment_errors`, max over plants),
    ``rule_covariance_error_joint``/``_marginal`` and ``rule_correlation_error_joint``/
    ``_marginal``.
    """
    truth = np.asarray(xi_true, dtype=np.float64)
    mean = np.array([p.mean for p in posteriors])
    std = np.array([p.std for p in posteriors])
    prior = prior_std(posteriors[0].settings.priors)
    error = np.abs(mean - truth)
    out: dict[str, float] = {}
    for k in range(truth.shape[1]):
        ratio = float(np.max(std[:, k])) / prior[k]
        tag = f"xi_{k + 1}"
        out.update({f"{tag}_posterior_std_mean": float(np.mean(std[:, k])),
                    f"{tag}_posterior_std_max": float(np.max(std[:, k])),
                    f"{tag}_prior_std": float(prior[k]), f"{tag}_std_ratio_max": ratio,
                    f"{tag}_abs_error_mean": float(np.mean(error[:, k])),
                    f"{tag}_coverage_2sigma": float(np.mean(error[:, k] <= 2.0 * std[:, k])),
                    f"{tag}_identified": float(ratio <= IDENTIFIED_STD_RATIO)})
    out["posterior_correlation_mean"] = float(np.mean([p.correlation for p in posteriors]))
    out["n_conditional_rule"] = float(sum(p.rule_kind == "conditional" for p in posteriors))
    for name, pick in (("joint", lambda p: p.rule), ("marginal", lambda p: p.marginal_rule())):
        errors = [rule_moment_errors(p, pick(p)) for p in posteriors]
        out[f"rule_covariance_error_{name}"] = max(e["covariance_rel_error"] for e in errors)
        out[f"rule_correlation_error_{name}"] = max(e["correlation_error"] for e in errors)
    return out
