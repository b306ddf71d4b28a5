"""Back-off of the chance constraints calibrated to the expansion's own distribution.

The tightened constraint of eq. smpc_chance_tightened is

    C_j μ + κ_j √(C_j Σ C_jᵀ) + ‖C_j‖ ε_P ≤ b_j,

with κ_j from ``smpc.chance.quantile``:

* ``gaussian``: κ = Φ⁻¹(1 − δ) (the paper; exact if C_j z is normal);
* ``cantelli``: κ = √((1 − δ)/δ) (one-sided Chebyshev: P[X − μ ≥ κσ] ≤ δ for any law);
* ``pce``: the (1 − δ) quantile of the row's own expansion. With the row's PCE
  C_j z(ξ) = C_j μ + D_j(ξ), D_j(ξ) = Σ_{α≠0} (C_j c_α) Ψ_α(ξ) (the deviation
  coefficients d_α = c_α of :class:`~pinnpce.smpc.prediction.moments.PCEMoments`), the margin is
  m_j = q_{1−δ}(D_j(ξ)) under the measure of ξ (the prior or the posterior), so
  C_j μ + m_j is exactly the (1 − δ) quantile of C_j z(ξ), and κ_j = m_j / σ_j
  (σ_j² = Σ_α (C_j c_α)², the std when the basis is orthonormal for that measure).
  Output close to uniform in ξ gets κ → √3 (1 − 2δ) (e.g. 1.386 at δ = 0.1, against
  Φ⁻¹(0.9) = 1.282, the under-coverage of issue 12).

How the ``pce`` quantile is computed (:func:`pce_quantile`):

1. Monotone rows (the generic case: a PCE of low order close to affine in ξ). If
   D_j is monotone on the measure's central interval [F⁻¹(ε), F⁻¹(1 − ε)] (ε = 1e-12),
   {D_j ≤ D_j(ξ*)} = {ξ ≤ ξ*} (increasing) or {ξ ≥ ξ*} (decreasing) up to a mass 2ε, so
   the quantile is q = D_j(ξ*) with
   ξ* = F⁻¹(1 − δ) (increasing) or F⁻¹(δ) (decreasing), F the CDF of ξ (closed form for
   the Legendre and Hermite priors, the posterior's trapezoid CDF otherwise).
   Monotonicity is certified by the signs of the Bernstein coefficients of D_j' on the
   support (a sufficient condition; a linear map of the coefficients, precomputed).
   Derivative: ∂q/∂(C_j c_α) = Ψ_α(ξ*), smooth (q is *linear* in the coefficients
   while the direction of monotonicity does not change), so the tightened constraint
   is linear in the row's coefficients there: an affine prediction (the Taylor–Green
   amplitude map) keeps a linear, not second-order-cone, constraint.
2. Other rows: the Hazen sample quantile of D_j at n equiprobable points
   ξ_i = F⁻¹((i − ½)/n) (a deterministic stratified rule: no sampling noise, so the
   back-off does not chatter between updates), linearly interpolated between the two
   order statistics around position (1 − δ) n − ½. Error O(1/n) in probability (at
   most 9.8e-5 at n = 4096 for the two-branch rows of the tests: P[D ≤ q] − (1 − δ));
   derivative ∂q/∂(C_j c_α) = (1 − θ) Ψ_α(ξ_(i)) + θ Ψ_α(ξ_(i+1)) (exact on each
   piece; it jumps where two order statistics swap, i.e. q is continuous and piecewise
   linear in the coefficients).

M > 1 (:class:`MultiQuantileRule`, from :func:`quantile_rule` with an M-dimensional basis):
no monotone certificate (the set {D_j ≤ q} is a region, not a half-line); every row takes
the Hazen quantile of step 2 at n equally weighted points of the measure of ξ:

* a prior (one family per dimension, independent): the tensor of the equiprobable points
  F_k⁻¹((i − ½)/n_1) of each dimension, n_1 = ⌈n^{1/M}⌉;
* the M = 2 posterior (:class:`~pinnpce.smpc.estimation.xi_posterior_nd.TensorXiPosterior`):
  its fine grid resampled systematically (point g taken at the n positions (i − ½)/n of the
  cumulative grid weights, so ≈ n w_g times), in the whitened coordinates η of its basis.

The gradient is the same two-order-statistic formula (piecewise linear in d).

For a general quantile of D(ξ) (M = 1) the implicit-function theorem gives
∂q/∂c_α = E[Ψ_α(ξ) | D(ξ) = q] = Σ_r Ψ_α(ξ_r) p(ξ_r)/|D'(ξ_r)| / Σ_r p(ξ_r)/|D'(ξ_r)|
over the roots ξ_r of D = q; both cases above are this formula (one root; the sample
analogue). It is smooth wherever the number of roots does not change.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache
from math import comb
from typing import Protocol

import numpy as np
from scipy.stats import norm

from pinnpce import pce
from pinnpce.smpc.estimation.xi_posterior import XiPosterior, prior_log_density
from pinnpce.smpc.estimation.xi_posterior_nd import TensorXiPosterior

__all__ = [
    "QUANTILE_KINDS",
    "Backoff",
    "MultiQuantileRule",
    "PriorMeasure",
    "QuantileRule",
    "ScalarMeasure",
    "chance_backoff",
    "check_delta",
    "check_quantile_kind",
    "pce_backoff",
    "pce_quantile",
    "multi_quantile_rule",
    "quantile_rule",
    "standard_kappa",
]

QUANTILE_KINDS = ("gaussian", "cantelli", "pce")

#: Probability left out at each end of the support when certifying monotonicity (the
#: certified quantile is then exact up to this much probability).
TAIL_PROBABILITY = 1e-12

#: Sorted sample size behind the inverse CDF of a prior without a closed form.
PRIOR_SAMPLE_SIZE = 1 << 16
#: Seed of that sample (a constant of the empirical F⁻¹, not the config's seed).
PRIOR_SAMPLE_SEED = 0


def check_quantile_kind(kind: object) -> str:
    """``kind`` if it is one of :data:`QUANTILE_KINDS`; else a ValueError naming the key."""
    if kind not in QUANTILE_KINDS:
        raise ValueError(
            f"smpc.chance.quantile: unknown quantile {kind!r}; choose one of "
            f"{', '.join(QUANTILE_KINDS)}"
        )
    return str(kind)


def check_delta(delta: object) -> np.ndarray:
    """``delta`` as a float64 array with every entry in (0, 1); ValueError naming it otherwise."""
    try:
        d = np.asarray(delta, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"delta: expected risk levels in (0, 1); got {delta!r}") from None
    if d.size == 0 or not np.all((d > 0) & (d < 1)):
        raise ValueError(f"delta: every risk level must lie in (0, 1); got {delta!r}")
    return d


def standard_kappa(kind: str, delta: np.ndarray) -> np.ndarray:
    """κ of the distribution-free options: ``gaussian`` Φ⁻¹(1 − δ), ``cantelli`` √((1 − δ)/δ).

    Args:
        kind: ``"gaussian"`` or ``"cantelli"``.
        delta: risk levels ``(*shape)``, any shape.

    Returns:
        κ ``(*shape)``, the shape of ``delta``.
    """
    kind = check_quantile_kind(kind)
    d = check_delta(delta)
    if kind == "gaussian":
        return norm.ppf(1.0 - d)
    if kind == "cantelli":
        return np.sqrt((1.0 - d) / d)
    raise ValueError("kind: 'pce' depends on the expansion; use chance_backoff or pce_quantile")


class ScalarMeasure(Protocol):
    """The law of one standard variable ξ, as the quantile needs it."""

    def inverse_cdf(self, probabilities: np.ndarray) -> np.ndarray:
        """F⁻¹ at ``probabilities (n,)`` in [0, 1] -> ``(n,)``."""
        ...

    @property
    def support(self) -> tuple[float, float]:
        """[F⁻¹(ε), F⁻¹(1 − ε)], ε = :data:`TAIL_PROBABILITY`: all but 2ε of the mass."""
        ...


def _central_interval(measure: ScalarMeasure) -> tuple[float, float]:
    tails = measure.inverse_cdf(np.array([TAIL_PROBABILITY, 1.0 - TAIL_PROBABILITY]))
    return float(tails[0]), float(tails[1])


@dataclass(frozen=True)
class PriorMeasure:
    """The measure of a family: closed-form F⁻¹ for Legendre (U[−1, 1]) and Hermite (N(0, 1)).

    Other families: the empirical F⁻¹ of a sorted seeded sample of
    :data:`PRIOR_SAMPLE_SIZE` draws from the family's sampler (error ~1/√n_sample).
    """

    family: pce.OrthonormalFamily
    seed: int = PRIOR_SAMPLE_SEED

    @cached_property
    def _closed_form(self) -> str | None:
        return None if prior_log_density(self.family) is None else self.family.name

    @cached_property
    def _sorted_sample(self) -> np.ndarray:
        draws = self.family.sampler(np.random.default_rng(self.seed), (PRIOR_SAMPLE_SIZE,))
        return np.sort(np.asarray(draws, dtype=np.float64))

    def inverse_cdf(self, probabilities: np.ndarray) -> np.ndarray:
        """F⁻¹ at ``probabilities (*shape)`` in [0, 1] -> ``(*shape)``."""
        p = np.asarray(probabilities, dtype=np.float64)
        if self._closed_form == "legendre":
            return 2.0 * p - 1.0
        if self._closed_form == "hermite":
            return norm.ppf(p)
        positions = (np.arange(PRIOR_SAMPLE_SIZE) + 0.5) / PRIOR_SAMPLE_SIZE
        return np.interp(p, positions, self._sorted_sample)

    @property
    def support(self) -> tuple[float, float]:
        return _central_interval(self)


@dataclass(frozen=True)
class _PosteriorMeasure:
    posterior: XiPosterior

    def inverse_cdf(self, probabilities: np.ndarray) -> np.ndarray:
        return self.posterior.inverse_cdf(probabilities)

    @property
    def support(self) -> tuple[float, float]:
        return _central_interval(self)


def _as_measure(measure: object) -> ScalarMeasure:
    if isinstance(measure, XiPosterior):
        return _PosteriorMeasure(measure)
    if isinstance(measure, str | pce.OrthonormalFamily):
        try:
            return PriorMeasure(pce.get_family(measure))
        except pce.PCEError as exc:
            raise ValueError(f"measure: {exc}") from None
    if hasattr(measure, "inverse_cdf") and hasattr(measure, "support"):
        return measure  # type: ignore[return-value]
    raise ValueError(
        f"measure: expected a family name, an OrthonormalFamily, an XiPosterior or a "
        f"ScalarMeasure; got {type(measure).__name__}"
    )


@dataclass(frozen=True)
class QuantileRule:
    """What :func:`pce_quantile` needs for one measure and one basis (M = 1).

    Attributes:
        measure: the law of ξ.
        basis: the expansion's basis (one dimension; the zero index is the mean term).
        support: ``(lo, hi)`` where monotonicity is certified.
        bernstein: ``(n_dev, p)`` maps deviation coefficients d (n_dev,) to the p Bernstein
            coefficients of D' on ``support`` (p = basis order; zero columns for order 0).
        n_points: n of the stratified rule.
        points: ``(n,)`` ascending ξ_i = F⁻¹((i − ½)/n), and psi_dev: ``(n, n_dev)`` the
            non-mean basis functions at ``points``: formed when first read (only rows not
            certified monotone need them; the learning loop makes a rule per update, and
            the Burgers and Navier–Stokes rows are all certified).
    """

    measure: ScalarMeasure
    basis: pce.Basis
    support: tuple[float, float]
    bernstein: np.ndarray
    n_points: int

    @property
    def n_dev(self) -> int:
        """The deviation coefficients per row (the basis without its zero index)."""
        return len(self.basis) - 1

    @cached_property
    def points(self) -> np.ndarray:
        """``(n,)`` ascending ξ_i = F⁻¹((i − ½)/n) (the class docstring)."""
        positions = (np.arange(self.n_points) + 0.5) / self.n_points
        return np.asarray(self.measure.inverse_cdf(positions), dtype=np.float64)

    @cached_property
    def psi_dev(self) -> np.ndarray:
        """``(n, n_dev)`` the non-mean basis functions at :attr:`points`."""
        psi = self.basis.evaluate(self.points[:, None])
        return np.delete(psi, self.basis.zero_index, axis=1)

    def deviation_basis(self, xi: np.ndarray) -> np.ndarray:
        """Non-mean basis functions at ``xi (n,)`` -> ``(n, n_dev)``."""
        psi = self.basis.evaluate(np.asarray(xi, dtype=np.float64)[:, None])
        return np.delete(psi, self.basis.zero_index, axis=1)


def _bernstein_of_derivative(basis: pce.Basis, support: tuple[float, float]) -> np.ndarray:
    degrees = np.delete(basis.multi_indices[:, 0], basis.zero_index)
    order = int(degrees.max()) if degrees.size else 0
    if order == 0:
        return np.zeros((degrees.size, 0))
    lo, hi = support
    t, collocation = _bernstein_collocation(order)
    _, slopes = pce.evaluate_with_derivative(basis.families[0], lo + (hi - lo) * t, order)
    derivative = slopes[:, degrees]                        # (p, n_dev) Ψ'_α(ξ_i)
    return np.linalg.solve(collocation, derivative).T     # (n_dev, p)


@lru_cache(maxsize=16)
def _bernstein_collocation(order: int) -> tuple[np.ndarray, np.ndarray]:
    """(t (p,), the Bernstein collocation matrix (p, p)) for p = ``order`` coefficients of the
    degree-(p − 1) derivative from its values at the Chebyshev points t_i of [0, 1] (they
    depend on p only: computed once, read-only)."""
    t = 0.5 - 0.5 * np.cos(np.pi * (np.arange(order) + 0.5) / order)
    k = np.arange(order)
    collocation = (np.array([comb(order - 1, int(j)) for j in k])
                   * t[:, None] ** k * (1.0 - t[:, None]) ** (order - 1 - k))
    t.setflags(write=False)
    collocation.setflags(write=False)
    return t, collocation


def quantile_rule(measure: object, basis: pce.Basis, n_points: int = 4096) -> QuantileRule:
    """Precompute the quantile machinery for a measure of ξ and a one-dimensional basis.

    Args:
        measure: a prior (family name or object), an
            :class:`~pinnpce.smpc.estimation.xi_posterior.XiPosterior`, or any
            :class:`ScalarMeasure`.
        basis: the basis of the rows' expansions (orthonormal for ``measure`` for κ to be
            in standard deviations), M = 1, containing the zero index.
        n_points: n of the stratified rule used for non-monotone rows (>= 64).

    Returns:
        a :class:`QuantileRule` (M = 1) or a :class:`MultiQuantileRule` (M > 1: ``measure``
        one family per dimension, or a
        :class:`~pinnpce.smpc.estimation.xi_posterior_nd.TensorXiPosterior` with its own
        ``basis``).

    Raises:
        ValueError: no zero index, ``n_points`` too small, unknown measure.
    """
    if isinstance(measure, list | tuple) and len(measure) == 1:
        measure = measure[0]
    if isinstance(basis, pce.Basis) and basis.dimension > 1:
        return multi_quantile_rule(measure, basis, n_points)
    if not isinstance(basis, pce.Basis) or basis.dimension != 1:
        raise ValueError(
            "basis: the pce quantile is implemented for one uncertain parameter (M = 1); "
            f"got {getattr(basis, 'dimension', type(basis).__name__)} dimensions"
        )
    if basis.zero_index is None:
        raise ValueError("basis: needs the zero index (the mean term)")
    if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer) or n_points < 64:
        raise ValueError(f"n_points: the stratified rule needs an int >= 64; got {n_points!r}")
    law = _as_measure(measure)
    support = tuple(float(s) for s in law.support)
    return QuantileRule(
        measure=law, basis=basis, support=support,  # type: ignore[arg-type]
        bernstein=_bernstein_of_derivative(basis, support),  # type: ignore[arg-type]
        n_points=int(n_points),
    )


@dataclass(frozen=True)
class MultiQuantileRule:
    """What :func:`pce_quantile` needs for an M-dimensional basis (M > 1), precomputed.

    Attributes:
        measure: the prior's families (one per dimension) or the M = 2 posterior.
        basis: the expansion's basis (M dimensions, with the zero index).
        points: ``(n, M)`` equally weighted points of the measure (module docstring), in
            the coordinates ``basis`` is evaluated in.
        psi_dev: ``(n, n_dev)`` the non-mean basis functions at ``points``.
        bernstein: ``(n_dev, 0)``: no monotone certificate for M > 1.
    """

    measure: object
    basis: pce.Basis
    points: np.ndarray
    psi_dev: np.ndarray
    bernstein: np.ndarray

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_dev(self) -> int:
        """The deviation coefficients per row."""
        return int(self.psi_dev.shape[1])


def _equiprobable_points(measure: object, dimension: int, n_points: int) -> np.ndarray:
    """``(n, M)`` equally weighted points of a product prior or of the M = 2 posterior."""
    if isinstance(measure, TensorXiPosterior):
        cumulative = np.cumsum(measure.grid_weights)
        positions = (np.arange(n_points) + 0.5) / n_points * cumulative[-1]
        picked = np.minimum(np.searchsorted(cumulative, positions), cumulative.size - 1)
        return measure.basis_coordinates(measure.grid_nodes[picked])
    families = list(measure) if isinstance(measure, list | tuple) else [measure]
    if len(families) != dimension:
        raise ValueError(f"measure: {len(families)} famil{'y' if len(families) == 1 else 'ies'}"
                         f" for an M = {dimension} basis; give one family per dimension (or the "
                         "M = 2 posterior)")
    per_dim = int(np.ceil(n_points ** (1.0 / dimension) - 1e-9))
    positions = (np.arange(per_dim) + 0.5) / per_dim
    try:
        axes = [PriorMeasure(pce.get_family(f)).inverse_cdf(positions) for f in families]
    except pce.PCEError as exc:
        raise ValueError(f"measure: {exc}") from None
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dimension)


def multi_quantile_rule(measure: object, basis: pce.Basis, n_points: int = 4096
                        ) -> MultiQuantileRule:
    """The :class:`MultiQuantileRule` of an M-dimensional ``basis`` (M > 1).

    Args:
        measure: one family (name or object) per dimension (independent priors), or a
            :class:`~pinnpce.smpc.estimation.xi_posterior_nd.TensorXiPosterior` (then
            ``basis`` is its ``basis``, in its whitened coordinates).
        basis: the rows' basis, containing the zero index.
        n_points: n of the equally weighted points (>= 64; a prior takes ⌈n^{1/M}⌉^M).
    """
    if basis.zero_index is None:
        raise ValueError("basis: needs the zero index (the mean term)")
    if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer) or n_points < 64:
        raise ValueError(f"n_points: the stratified rule needs an int >= 64; got {n_points!r}")
    points = _equiprobable_points(measure, basis.dimension, int(n_points))
    psi = basis.evaluate(points)
    transform = getattr(measure, "basis_transform", None)
    if isinstance(measure, TensorXiPosterior) and transform is not None:
        psi = psi @ transform.T                           # the conditional rule's φ = T ψ
    psi_dev = np.delete(psi, basis.zero_index, axis=1)
    return MultiQuantileRule(measure=measure, basis=basis, points=points, psi_dev=psi_dev,
                             bernstein=np.zeros((psi_dev.shape[1], 0)))


def _monotone_direction(bernstein: np.ndarray) -> np.ndarray:
    """+1 increasing, −1 decreasing, 0 not certified; ``bernstein (R, p)`` -> ``(R,)``."""
    if bernstein.shape[1] == 0:
        return np.ones(bernstein.shape[0], dtype=np.int64)
    tol = 1e-12 * np.abs(bernstein).max(axis=1, keepdims=True)  # the methods: no dispatch
    up = (bernstein >= -tol).all(axis=1)
    down = (bernstein <= tol).all(axis=1)
    return np.where(up, 1, np.where(down, -1, 0))


def _checked_rows(row_dev: np.ndarray, delta: object, rule: QuantileRule | MultiQuantileRule
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``row_dev (..., n_dev)`` and ``delta`` of :func:`pce_quantile` checked: (d, risk (R,))."""
    d = np.asarray(row_dev, dtype=np.float64)
    n_dev = rule.n_dev
    if d.ndim == 0 or d.shape[-1] != n_dev:
        raise ValueError(
            f"row_dev: expected (..., n_dev={n_dev}) deviation coefficients; got {d.shape}"
        )
    if not np.all(np.isfinite(d)):
        raise ValueError("row_dev: non-finite deviation coefficients")
    risk = check_delta(delta)
    batch = d.shape[:-1]
    try:
        risk = np.broadcast_to(risk, batch).reshape(-1)
    except ValueError:
        raise ValueError(f"delta: shape {np.shape(delta)} does not broadcast to the rows {batch}"
                         ) from None
    n = rule.n_points
    if np.any(risk < 0.5 / n) or np.any(risk > 1.0 - 0.5 / n):
        raise ValueError(
            f"delta: the stratified rule of n={n} points resolves risk levels in "
            f"[{0.5 / n:.3g}, {1 - 0.5 / n:.6g}]; got min {risk.min():.3g}: raise n_points"
        )
    return d, risk


#: the last rule's deviation basis at the rows' quantile points:
#: (rule, p* (R,) bytes, ψ_dev(F⁻¹(p*)) (R, n_dev))
_QUANTILE_BASIS: dict[str, tuple[QuantileRule, bytes, np.ndarray]] = {}


def _basis_at_levels(rule: QuantileRule, p_star: np.ndarray) -> np.ndarray:
    """ψ_dev(F⁻¹(p*)) (R, n_dev) at each row's quantile level p* (R,), one basis evaluation
    per distinct level; kept for the last rule and levels (the SQP evaluates the rows of
    one update several times under one rule with the same levels)."""
    key = p_star.tobytes()
    hit = _QUANTILE_BASIS.get("last")
    if hit is not None and hit[0] is rule and hit[1] == key:
        return hit[2]
    p_unique, which = np.unique(p_star, return_inverse=True)
    xi_star = rule.measure.inverse_cdf(p_unique)
    psi = rule.deviation_basis(np.clip(xi_star, *rule.support))[which.reshape(-1)]
    _QUANTILE_BASIS["last"] = (rule, key, psi)
    return psi


def pce_quantile(row_dev: np.ndarray, delta: object, rule: QuantileRule | MultiQuantileRule
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The (1 − δ) quantile of D(ξ) = Σ_{α≠0} d_α Ψ_α(ξ) and its gradient in d.

    Args:
        row_dev: ``(..., n_dev)`` deviation coefficients d_α (in ``rule.basis`` order, the
            zero index removed).
        delta: risk levels broadcastable to ``row_dev.shape[:-1]``, each in
            [1/(2n), 1 − 1/(2n)] (n = ``rule.n_points``).
        rule: from :func:`quantile_rule` (a :class:`QuantileRule` or, M > 1, a
            :class:`MultiQuantileRule`).

    Returns:
        ``quantile (...)`` q_{1−δ}(D) and ``gradient (..., n_dev)`` ∂q/∂d_α (module
        docstring: exact and smooth for certified-monotone rows, piecewise for the others).
    """
    d, risk = _checked_rows(row_dev, delta, rule)
    flat = d.reshape(-1, d.shape[-1])
    quantile = np.empty(flat.shape[0])
    gradient = np.empty_like(flat)
    direction = (np.zeros(flat.shape[0], dtype=np.int64) if isinstance(rule, MultiQuantileRule)
                 else _monotone_direction(flat @ rule.bernstein))  # M > 1: no certificate
    mono = direction != 0
    if mono.all():  # every row certified monotone (the usual case): no row selection
        psi_star = _basis_at_levels(rule, np.where(direction > 0, 1.0 - risk, risk))
        return (np.einsum("ra,ra->r", flat, psi_star).reshape(d.shape[:-1]),
                psi_star.reshape(d.shape).copy())
    if np.any(mono):
        p_star = np.where(direction[mono] > 0, 1.0 - risk[mono], risk[mono])
        psi_star = _basis_at_levels(rule, p_star)  # a row's p* is 1 − δ or δ
        gradient[mono] = psi_star
        quantile[mono] = np.einsum("ra,ra->r", flat[mono], psi_star)
    rest = ~mono
    if np.any(rest):
        quantile[rest], gradient[rest] = _stratified_quantile(flat[rest], risk[rest], rule)
    return quantile.reshape(d.shape[:-1]), gradient.reshape(d.shape)


def _stratified_quantile(rows: np.ndarray, risk: np.ndarray,
                         rule: QuantileRule | MultiQuantileRule
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Hazen quantile of D at the stratified points, ``rows (R, n_dev)``, ``risk (R,)``."""
    n = rule.n_points
    values = rows @ rule.psi_dev.T                                # (R, n)
    position = (1.0 - risk) * n - 0.5
    lower = np.floor(position).astype(np.int64)
    theta = position - lower
    i0 = np.empty(rows.shape[0], dtype=np.int64)
    i1 = np.empty(rows.shape[0], dtype=np.int64)
    for rank in np.unique(lower):                                 # one group per distinct δ
        group = np.flatnonzero(lower == rank)
        kth = sorted({int(rank), int(min(rank + 1, n - 1))})
        order = np.argpartition(values[group], kth, axis=1)
        i0[group] = order[:, kth[0]]
        i1[group] = order[:, kth[-1]]
    picked = np.arange(rows.shape[0])
    quantile = (1.0 - theta) * values[picked, i0] + theta * values[picked, i1]
    gradient = (1.0 - theta)[:, None] * rule.psi_dev[i0] + theta[:, None] * rule.psi_dev[i1]
    return quantile, gradient


@dataclass(frozen=True)
class Backoff:
    """The back-off of eq. smpc_chance_tightened without the ε_P term.

    Attributes:
        kappa: ``(N, q)`` κ_j per step and row (0 where σ_j = 0 for ``pce``).
        margin: ``(N, q)`` κ_j σ_j (``pce``: the quantile of D_j exactly).
        d_margin: ``(N, n_dev, q)`` ∂margin/∂(C_j d_α), the layout of
            :meth:`~pinnpce.smpc.control.problem.ChanceConstraints.evaluate`.
    """

    kappa: np.ndarray
    margin: np.ndarray
    d_margin: np.ndarray


def pce_backoff(row_dev: np.ndarray, risk: np.ndarray, rule: QuantileRule | MultiQuantileRule
                ) -> Backoff:
    """``chance_backoff("pce", risk, row_dev, rule)`` for risk levels already checked to lie
    in (0, 1), bitwise the same, with fewer array passes where every row is certified
    monotone (the usual case: m_ij = ψ_dev(F⁻¹(p*))ᵀ C_j d_i, p* = 1 − δ_j or δ_j); any other
    case (a row not certified, M > 1, bad shapes or values) goes through
    :func:`chance_backoff`, which raises its errors.

    Args:
        row_dev: ``(N, n_dev, q)`` C_j d_α for each prediction step and row.
        risk: ``(q,)`` δ_j, each in (0, 1) (e.g. :attr:`ChanceConstraints.delta_rows`).
        rule: the :class:`QuantileRule` of the measure.

    Returns:
        :class:`Backoff`, as :func:`chance_backoff`.
    """
    dev = np.asarray(row_dev, dtype=np.float64)
    n = rule.n_points
    if isinstance(rule, MultiQuantileRule) or dev.ndim != 3 \
            or dev.shape[1] != rule.n_dev or risk.shape != (dev.shape[2],) \
            or risk.min() < 0.5 / n or risk.max() > 1.0 - 0.5 / n \
            or not np.isfinite(dev).all():
        return chance_backoff("pce", risk, dev, rule)
    d = dev.transpose(0, 2, 1)                                  # (N, q, n_dev)
    flat = d.reshape(-1, d.shape[-1])
    direction = _monotone_direction(flat @ rule.bernstein)
    if not (direction != 0).all():
        return chance_backoff("pce", risk, dev, rule)
    risk_rows = np.broadcast_to(risk, d.shape[:-1]).reshape(-1)
    psi_star = _basis_at_levels(rule, np.where(direction > 0, 1.0 - risk_rows, risk_rows))
    quantile = np.einsum("ra,ra->r", flat, psi_star).reshape(d.shape[:-1])
    std = np.sqrt(np.sum(dev**2, axis=1))                      # (N, q)
    spread = std > 0
    kappa = np.where(spread, quantile / np.where(spread, std, 1.0), 0.0)
    return Backoff(kappa, quantile, psi_star.reshape(d.shape).copy().transpose(0, 2, 1))


def chance_backoff(kind: str, delta: object, row_dev: np.ndarray,
                   rule: QuantileRule | MultiQuantileRule | None = None) -> Backoff:
    """κ, the margin κσ and its gradient for ``gaussian``, ``cantelli`` or ``pce``.

    Args:
        kind: one of :data:`QUANTILE_KINDS`.
        delta: risk levels ``(q,)`` (or one number).
        row_dev: ``(N, n_dev, q)`` C_j d_α for each prediction step and row.
        rule: the :class:`QuantileRule` of the measure (``pce`` only).

    Returns:
        :class:`Backoff`. The tightened row is C_j μ + margin + ‖C_j‖ ε_P ≤ b_j, with
        ∂/∂(C_j μ) = 1 and ∂/∂(C_j d_α) = ``d_margin``.
    """
    kind = check_quantile_kind(kind)
    dev = np.asarray(row_dev, dtype=np.float64)
    if dev.ndim != 3:
        raise ValueError(f"row_dev: expected (N, n_dev, q); got shape {dev.shape}")
    risk = np.broadcast_to(check_delta(delta), (dev.shape[2],))
    std = np.sqrt(np.sum(dev**2, axis=1))                      # (N, q)
    if kind != "pce":
        kappa = np.broadcast_to(standard_kappa(kind, risk), std.shape).copy()
        safe = np.where(std > 1e-300, std, np.inf)
        return Backoff(kappa, kappa * std, kappa[:, None, :] * dev / safe[:, None, :])
    if rule is None:
        raise ValueError("rule: quantile 'pce' needs the QuantileRule of the measure of ξ")
    quantile, gradient = pce_quantile(np.moveaxis(dev, 1, -1), risk[None, :], rule)
    kappa = np.where(std > 0, quantile / np.where(std > 0, std, 1.0), 0.0)
    return Backoff(kappa, quantile, np.moveaxis(gradient, -1, 1))
