"""Online Bayesian learning of the uncertain parameter ξ through the PINN-PCE surrogate (M = 1).

(M = 2: :mod:`pinnpce.smpc.estimation.xi_posterior_nd`, dispatched from here.)

Beyond the paper: the controller does not know the plant's ξ.
After measurements y_0..y_k it holds

    p(ξ | y_0:k) ∝ p(ξ) Π_j N(y_j; C w_P(t_j, ξ), σ² I),   σ² = σ_y² + σ_m²,

where C w_P(t_j, ξ) = A_jᵀ ψ(ξ) is the surrogate's PCE of the sensor outputs at t_j
(``model_coefficients`` A_j (N_m, n_y) in the prior's orthonormal basis ψ_0..ψ_{P_m},
a polynomial in ξ: no PDE solve online) and σ_m an optional model-error standard
deviation (the surrogate's own error, e.g. ε_P, added in quadrature; 0 by default).

Recursive update, in log space, by sufficient statistics. Up to a constant in ξ,

    log p(ξ | y_0:k) = log p(ξ) + sᵀψ̃(ξ) − ½ ψ̃(ξ)ᵀ Q ψ̃(ξ),
    s = Σ_j Ã_j r_j / σ²  (N_m − 1,),    Q = Σ_j Ã_j Ã_jᵀ / σ²  (N_m − 1, N_m − 1),

with ψ̃ = (ψ_1..ψ_{P_m}), Ã_j the rows 1..P_m of A_j and r_j = y_j − A_j[0] the
measurement minus the model's ξ-independent part (the mean output, the largest term,
never enters the statistics: their size is set by the ξ-sensitivity alone). One
measurement adds Ã_j r_j/σ² to s and Ã_j Ã_jᵀ/σ² to Q (O(N_m² n_y)), and
the log density is recomputed from (s, Q) on any grid: no product of many small
numbers, no drift after many updates (one-at-a-time equals the batch update to
rounding). The log density is a polynomial of degree 2 P_m in ξ (plus log p(ξ) = −ξ²/2
for a Hermite prior, a constant for Legendre), so its maximum and its superlevel set
{log p ≥ max − T} (T = ``log_density_floor``, mass outside < e^{−T} relative) follow
from polynomial roots.

Grids (``grid``):

* ``"adaptive"`` (default; priors with a known density, Legendre and Hermite): a
  Gauss–Legendre rule of ``grid_points`` nodes on the superlevel set, weights = GL
  weight × posterior density. It follows the posterior as it concentrates (a std of
  1e-4 is resolved as well as the prior), so the effective sample size stays at
  ~30 of 256 points for any width.
* ``"prior"``: the prior's own ``grid_points``-point Gauss rule re-weighted by the
  likelihood (any family). Its effective sample size falls as the posterior narrows
  (≈ 3.5 σ_post / grid spacing); below ``min_ess`` the update falls back.

Then the posterior's recurrence coefficients by discretized Stieltjes on the grid
(:func:`~pinnpce.pce.discrete_measure.stieltjes_recurrence`), an orthonormal family for
them (:func:`~pinnpce.pce.discrete_measure.family_from_recurrence`), its N_s-point
Gauss rule (Golub–Welsch, ``pce.gauss_rule``, exact to degree 2N_s − 1 for the grid
measure) and the total-degree basis of order P (``pce.total_degree``): ``pce.project``
and the SMPC's moment maps work for the posterior unchanged.

Robustness: a measurement with a non-finite entry is skipped (the previous posterior is
kept; counted in ``n_skipped``); an update whose grid weights are non-finite, whose
effective sample size is below ``min_ess``, or whose support cannot be resolved in
float64, falls back to the previous posterior (the measurement is discarded; logged as a
warning and counted in ``n_fallbacks``). Both are reported in ``last_event``.

Closed-loop use (the measured-state loop, :mod:`pinnpce.smpc.loops.loop`). Per
true-ξ plant p of the batch (64): ``post_p = prior_posterior(settings)``,
``rng_p = plant_rng(seed, p)`` (:mod:`pinnpce.smpc.estimation.measurement`); after each update:

1. measure: ``y = sensors.measure(z_p, σ_y, rng_p)`` (Navier–Stokes: the velocity field
   projected on the mode; the likelihood's σ is ``sensors.output_noise_std(σ_y)``);
2. learn: ``post_p = update_posterior(post_p, y, sensors.output_coefficients(A_k))`` with
   A_k the prior-basis PCE of the surrogate's *trajectory* from t = 0 under the inputs
   applied so far (the plant is deterministic given ξ and the inputs, so this is the
   exact posterior of the formula above). Shift map: the PINN-PCE coefficient fields
   translated by X(t) plus s(t) in the mean row (exactly a prior-basis PCE). Amplitude
   map: Ã(t, ξ) plus the forced response at the prior nodes, projected
   (``pce.project`` on the prior rule and basis). Discretized map: the N_s prior-node
   states stepped open loop with the applied inputs, projected the same way (an
   expansion in the posterior basis converts with ``reproject(c, post.basis,
   prior_rule, prior_basis)``). Pass the
   surrogate's measured error (ε_P) as ``model_error_std``: a biased PINN otherwise
   makes the posterior overconfident (the learning tests show it at σ_y ≈ ε_P);
3. re-project: node states at the new nodes ``post_p.rule`` and their expansion in
   ``post_p.basis`` (:func:`~pinnpce.smpc.prediction.reprojection.reproject`); the moment map is
   ``PCEMoments(post_p.rule.nodes, post_p.rule.weights, post_p.basis.multi_indices,
   [post_p.family])`` (the family *object*: it is not registered);
4. estimate: :func:`~pinnpce.smpc.estimation.measurement.estimate_state`; surrogate map: node
   states from the PINN-PCE polynomial at the new nodes; discretized map: the same
   re-anchored to the estimate (:func:`~pinnpce.smpc.prediction.reprojection.anchor_node_states`);
5. tighten: ``chance_backoff(kind, δ, C d, quantile_rule(post_p, post_p.basis))``
   (:mod:`pinnpce.smpc.control.chance_quantile`; build the rule once per update). For certified
   monotone rows the ``pce`` back-off is linear in the coefficients, so an affine
   predictor keeps a linear constraint (fix ξ* per row at the current iterate and check
   the direction after the solve);
6. solve and apply the first input, as today.

Measured per update and plant (``benchmarks/learning_bench.py``, one thread, on a 2-core
machine at load average ~17): Bayesian update (N_s = 5, P = 2-3, G = 256, n_y = 1-256)
median 1.5-1.6 ms; re-projection of a 256-point state 0.24 ms; the posterior's quantile
rule 1.3-1.9 ms; the ``pce`` back-off for 20 steps × 4 rows 0.4 ms (0.7-0.9 ms under the
prior with 22 % non-monotone rows), against 0.22 ms for ``gaussian``.

M = 2: :mod:`pinnpce.smpc.estimation.xi_posterior_nd` (a zoomed tensor grid that follows
the correlated posterior, and the controller's rule from the joint posterior);
:func:`prior_posterior` and :func:`update_posterior` hand its
:class:`~pinnpce.smpc.estimation.xi_posterior_nd.TensorPosteriorSettings` and
:class:`~pinnpce.smpc.estimation.xi_posterior_nd.TensorXiPosterior` on to it. M > 2 is
refused there (the method it would take is stated in its docstring).
:class:`PosteriorSettings` itself is one parameter: several prior families are refused.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache

import numpy as np

from pinnpce import pce

__all__ = [
    "GRID_KINDS",
    "LikelihoodStatistics",
    "PosteriorSettings",
    "XiPosterior",
    "posterior_summary",
    "prior_log_density",
    "prior_posterior",
    "update_posterior",
]

LOG = logging.getLogger(__name__)

GRID_KINDS = ("adaptive", "prior")

#: log p(ξ) up to a constant, as ascending monomial coefficients, on the family's support.
_LOG_PRIOR_DENSITY: dict[str, np.ndarray] = {
    "legendre": np.array([0.0]),            # U[-1, 1]
    "hermite": np.array([0.0, 0.0, -0.5]),  # N(0, 1)
}

#: Infinite supports are searched on [−R, R]: a N(0, 1) prior density is e^{−700} at R.
_SEARCH_RADIUS = float(np.sqrt(1400.0))


def prior_log_density(family: pce.OrthonormalFamily) -> np.ndarray | None:
    """Ascending monomial coefficients of log p(ξ) (+ const) for a known prior, else ``None``.

    Returns ``(degree + 1,)`` coefficients (``legendre`` ``(1,)``, ``hermite`` ``(3,)``).

    Known: the registered ``legendre`` (U[−1, 1]) and ``hermite`` (N(0, 1)) families,
    recognised by name *and* recurrence (a custom family reusing a name is not mistaken
    for them).
    """
    known = _known_prior_density(family)
    return None if known is None else known.copy()


@lru_cache(maxsize=32)
def _known_prior_density(family: pce.OrthonormalFamily) -> np.ndarray | None:
    known = _LOG_PRIOR_DENSITY.get(family.name)
    if known is None or family.name not in pce.FAMILIES:
        return None
    reference = pce.get_family(family.name)
    mine, theirs = family.recurrence_coefficients(8), reference.recurrence_coefficients(8)
    if not all(np.allclose(m, t, rtol=1e-14, atol=0.0) for m, t in zip(mine, theirs, strict=True)):
        return None
    return known


def positive_finite(value: object, argument: str, what: str, allow_zero: bool = False) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{argument}: {what} must be a number; got {value!r}") from None
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{argument}: {what} must be finite and {bound}; got {value!r}")
    return number


def int_at_least(value: object, argument: str, minimum: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{argument}: {what} must be an int >= {minimum}; got {value!r}")
    return int(value)


@dataclass(frozen=True)
class PosteriorSettings:
    """How the posterior of ξ is represented (validated; a ValueError names the field).

    Attributes:
        noise_std: σ_y > 0, the measurement noise standard deviation (output units).
        prior: the prior family (a name or an :class:`~pinnpce.pce.OrthonormalFamily`): its
            measure is p(ξ); ``"legendre"`` is the paper's U[−1, 1].
        n_nodes: N_s of the posterior Gauss rule (the SMPC's nodes).
        order: P of the posterior-orthonormal basis, <= N_s − 1 (alias-free projection).
        model_order: P_m of the model coefficients (rows ψ_0..ψ_{P_m} of the prior basis);
            ``None``: ``order``.
        model_error_std: σ_m >= 0 added in quadrature to σ_y in the likelihood.
        grid_points: G, nodes of the fine grid (>= 4 N_s).
        grid: ``"adaptive"`` or ``"prior"`` (module docstring).
        min_ess: fall back below this effective sample size of the grid weights;
            ``None``: 2 N_s.
        n_recurrence: recurrence coefficients computed for the posterior family (its
            degrees <= n_recurrence − 1); ``None``: N_s + 1.
        log_density_floor: T, the adaptive grid covers {log p >= max − T}.
        cdf_points: points of the dense CDF behind :meth:`XiPosterior.inverse_cdf`.
    """

    noise_std: float
    n_nodes: int
    order: int
    prior: str | pce.OrthonormalFamily = "legendre"
    model_order: int | None = None
    model_error_std: float = 0.0
    grid_points: int = 256
    grid: str = "adaptive"
    min_ess: float | None = None
    n_recurrence: int | None = None
    log_density_floor: float = 50.0
    cdf_points: int = 8192

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "noise_std", positive_finite(self.noise_std, "noise_std",
                                                 "the measurement noise σ_y"))
        set_(self, "model_error_std", positive_finite(
            self.model_error_std, "model_error_std", "the model-error std σ_m", allow_zero=True))
        self._check_prior()
        n_nodes = int_at_least(self.n_nodes, "n_nodes", 1, "N_s (posterior Gauss nodes)")
        order = int_at_least(self.order, "order", 0, "the posterior basis order P")
        if order > n_nodes - 1:
            raise ValueError(
                f"order: P={order} needs N_s >= P + 1 = {order + 1} posterior nodes for an "
                f"alias-free projection; got n_nodes={n_nodes}"
            )
        model_order = order if self.model_order is None else self.model_order
        set_(self, "model_order", int_at_least(model_order, "model_order", 0,
                                                "the model coefficients' order P_m"))
        n_rec = n_nodes + 1 if self.n_recurrence is None else self.n_recurrence
        n_rec = int_at_least(n_rec, "n_recurrence", max(n_nodes, order + 1),
                              "n_recurrence (at least max(N_s, P + 1))")
        set_(self, "n_recurrence", n_rec)
        self._check_grid(n_nodes, n_rec)
        set_(self, "log_density_floor", positive_finite(
            self.log_density_floor, "log_density_floor", "T (log-density floor)"))
        set_(self, "cdf_points", int_at_least(self.cdf_points, "cdf_points", 64,
                                               "cdf_points"))

    def _check_prior(self) -> None:
        """``prior``: one family name (M = 1), stored as the family object."""
        if isinstance(self.prior, list | tuple):
            if len(self.prior) != 1:
                raise ValueError(
                    f"prior: PosteriorSettings is one uncertain parameter (M = 1); got M = "
                    f"{len(self.prior)} families {list(self.prior)}: for M = 2 use "
                    f"TensorPosteriorSettings (pinnpce.smpc.estimation.xi_posterior_nd)"
                )
            object.__setattr__(self, "prior", self.prior[0])
        try:
            object.__setattr__(self, "prior", pce.get_family(self.prior))
        except pce.PCEError as exc:
            raise ValueError(f"prior: {exc}") from None

    def _check_grid(self, n_nodes: int, n_rec: int) -> None:
        """``grid_points`` (at least max(4 N_s, 2 n_recurrence)), ``grid`` and ``min_ess``."""
        points = int_at_least(self.grid_points, "grid_points", max(4 * n_nodes, 2 * n_rec),
                               "grid_points (at least max(4 N_s, 2 n_recurrence))")
        object.__setattr__(self, "grid_points", points)
        if self.grid not in GRID_KINDS:
            raise ValueError(f"grid: unknown posterior grid {self.grid!r}; choose one of "
                             f"{', '.join(GRID_KINDS)}")
        prior = self.prior_family
        if self.grid == "adaptive" and prior_log_density(prior) is None:
            raise ValueError(
                f"grid: 'adaptive' needs the prior's density, known for "
                f"{sorted(_LOG_PRIOR_DENSITY)}; family {prior.name!r} has none here: use "
                f"grid='prior'"
            )
        min_ess = 2.0 * n_nodes if self.min_ess is None else self.min_ess
        min_ess = positive_finite(min_ess, "min_ess", "the minimum effective sample size")
        if min_ess > points:
            raise ValueError(f"min_ess: {min_ess:g} exceeds grid_points={points}")
        object.__setattr__(self, "min_ess", min_ess)

    @property
    def prior_family(self) -> pce.OrthonormalFamily:
        """The prior as a family object."""
        return self.prior  # type: ignore[return-value]

    @property
    def likelihood_variance(self) -> float:
        """σ² = σ_y² + σ_m² of the Gaussian likelihood."""
        return self.noise_std**2 + self.model_error_std**2


@dataclass(frozen=True, eq=False)
class LikelihoodStatistics:
    """Sufficient statistics of the Gaussian likelihood of a PCE-polynomial model.

    The model's rows 1..P_m (the ξ-dependent terms) against the residual of its row 0.

    Attributes:
        linear: ``(N_m − 1,)`` s = Σ_j Ã_j (y_j − A_j[0]) / σ².
        quadratic: ``(N_m − 1, N_m − 1)`` Q = Σ_j Ã_j Ã_jᵀ / σ².
        n_measurements: measurements (rows y_j) absorbed.
        n_values: scalar values absorbed (Σ_j n_y).
    """

    linear: np.ndarray
    quadratic: np.ndarray
    n_measurements: int = 0
    n_values: int = 0

    @classmethod
    def empty(cls, n_terms: int) -> LikelihoodStatistics:
        """No data, for a model of ``n_terms`` = N_m rows: s = 0 ``(N_m − 1,)``, Q = 0."""
        return cls(np.zeros(n_terms - 1), np.zeros((n_terms - 1, n_terms - 1)))

    def absorbed(self, model: np.ndarray, values: np.ndarray, variance: float
                 ) -> LikelihoodStatistics:
        """Add measurements ``values (k, n_y)`` with models ``model (k, N_m, n_y)``."""
        residual = values - model[:, 0, :]
        sensitivity = model[:, 1:, :]
        return LikelihoodStatistics(
            self.linear + np.einsum("kay,ky->a", sensitivity, residual) / variance,
            self.quadratic + np.einsum("kay,kby->ab", sensitivity, sensitivity) / variance,
            self.n_measurements + int(values.shape[0]),
            self.n_values + int(values.size),
        )

    def log_likelihood(self, psi: np.ndarray) -> np.ndarray:
        """sᵀψ̃ − ½ ψ̃ᵀQψ̃ at ``psi (..., N_m)`` (rows ψ_0..ψ_{P_m}) -> ``(...)`` (+ const in ξ)."""
        tail = psi[..., 1:]
        return tail @ self.linear - 0.5 * _quadratic_form(tail, self.quadratic)

    def polynomial(self, transform: np.ndarray) -> np.ndarray:
        """:meth:`log_likelihood` as ascending monomial coefficients ``(2 N_m − 1,)``.

        ``transform (N_m, N_m)``: ψ_k(ξ) = Σ_m T[k, m] ξ^m (rows ψ_0..ψ_{P_m}).
        """
        tail = transform[1:]
        linear = self.linear @ tail
        gram = tail.T @ self.quadratic @ tail
        powers = np.add.outer(np.arange(gram.shape[0]), np.arange(gram.shape[1]))
        quadratic = np.bincount(powers.ravel(), weights=gram.ravel(),
                                minlength=2 * gram.shape[0] - 1)
        out = -0.5 * quadratic
        out[: linear.size] += linear
        return out


#: from this many points on, :func:`_quadratic_form` sums by columns (einsum's order)
_COLUMN_SUM_POINTS = 512


def _quadratic_form(tail: np.ndarray, quadratic: np.ndarray) -> np.ndarray:
    """ψ̃ᵀQψ̃ at ``tail (..., A)`` for ``quadratic (A, A)`` -> ``(...)``.

    ``einsum("...a,ab,...b->...")``; on many points (the CDF's dense grid) the same sum
    Σ_a Σ_b (ψ̃_a Q_ab) ψ̃_b in the same order (a outer, b inner, from 0) by whole columns,
    bitwise equal (tests/smpc/test_posterior_fast_paths.py) and several times faster.
    """
    if tail.ndim != 2 or tail.shape[0] < _COLUMN_SUM_POINTS:
        return np.einsum("...a,ab,...b->...", tail, quadratic, tail)
    out = np.zeros(tail.shape[0])
    product = np.empty(tail.shape[0])
    columns = [tail[:, a] for a in range(tail.shape[1])]
    for a, left in enumerate(columns):
        for b, right in enumerate(columns):
            np.multiply(left, quadratic[a, b], out=product)
            product *= right
            out += product
    return out


def _powers(xi: np.ndarray, n_terms: int) -> np.ndarray:
    """``np.vander(xi, n_terms, increasing=True)`` (n, n_terms) for ``xi (n,)``, bitwise (each
    column the previous times ξ, as its cumulative product), without its strided pass."""
    if xi.ndim != 1:
        raise ValueError(f"xi: expected (n,) points, got shape {xi.shape}")
    out = np.empty((xi.size, n_terms))
    out[:, 0] = 1.0
    if n_terms > 1:
        out[:, 1] = xi
    for m in range(2, n_terms):
        np.multiply(out[:, m - 1], xi, out=out[:, m])
    return out


class PosteriorFailure(Exception):
    """An update that cannot be represented; the caller falls back to the previous posterior."""


@lru_cache(maxsize=64)
def gauss_legendre_reference(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)


@lru_cache(maxsize=16)
def _prior_grid(family: pce.OrthonormalFamily, n: int) -> tuple[np.ndarray, np.ndarray]:
    return pce.gauss_rule_1d(family, n)


@lru_cache(maxsize=16)
def _monomials(family: pce.OrthonormalFamily, degree: int) -> np.ndarray:
    return pce.monomial_matrix(family, degree)


def _real_parts_of_roots(coefficients: np.ndarray) -> np.ndarray:
    """Real parts of all roots of Σ_m c_m ξ^m, ``coefficients (d + 1,)`` ascending, c_d ≠ 0.

    Complex roots are kept (their real parts): as breakpoints of an interval search they
    are harmless, and a real root that rounding made slightly complex is not lost.
    """
    c = np.asarray(coefficients, dtype=np.float64)
    degree = c.size - 1
    if degree < 1:
        return np.empty(0)
    if degree == 1:
        return np.array([-c[0] / c[1]])
    companion = np.zeros((degree, degree))
    companion[1:, :-1] = np.eye(degree - 1)
    companion[:, -1] = -c[:-1] / c[-1]
    return np.linalg.eigvals(companion).real


def _split(total: int, lengths: np.ndarray, minimum: int) -> list[int]:
    share = lengths / lengths.sum()
    return [max(minimum, int(round(total * s))) for s in share]


class _PosteriorDensity:
    """log p(ξ | data) − max (an unnormalised log density) and its support, for one update."""

    def __init__(self, settings: PosteriorSettings, statistics: LikelihoodStatistics) -> None:
        self.settings = settings
        self.statistics = statistics
        self.family = settings.prior_family
        self.prior_poly = prior_log_density(self.family)
        lower, upper = self.family.support
        self.box = (max(lower, -_SEARCH_RADIUS), min(upper, _SEARCH_RADIUS))
        self.finite_support = (np.isfinite(lower), np.isfinite(upper))
        self.transform = _monomials(self.family, settings.model_order)  # type: ignore[arg-type]

    def prior_basis(self, xi: np.ndarray) -> np.ndarray:
        """ψ_0..ψ_{P_m} of the prior at ``xi (n,)`` -> ``(n, N_m)`` (monomial form, unit scale)."""
        return _powers(xi, self.transform.shape[0]) @ self.transform.T

    def log_unnormalised(self, xi: np.ndarray) -> np.ndarray:
        """log p(ξ) + log-likelihood (+ const) at ``xi (n,)`` -> ``(n,)``."""
        x = np.asarray(xi, dtype=np.float64)
        value = self.statistics.log_likelihood(self.prior_basis(x))
        if self.prior_poly is not None and np.any(self.prior_poly):  # Legendre: log p(ξ) = 0
            value = value + np.polynomial.polynomial.polyval(x, self.prior_poly)
        return value

    def polynomial(self) -> np.ndarray:
        poly = self.statistics.polynomial(self.transform)
        if self.prior_poly is None:
            raise ValueError(
                f"prior: the posterior's support needs the prior's density, known for "
                f"{sorted(_LOG_PRIOR_DENSITY)}; family {self.family.name!r} has none here"
            )
        size = max(poly.size, self.prior_poly.size)
        total = np.zeros(size)
        total[: poly.size] += poly
        total[: self.prior_poly.size] += self.prior_poly
        return total

    @cached_property
    def support(self) -> tuple[float, tuple[tuple[float, float], ...]]:
        """(max of the log density, the intervals where it is >= max − T), from polynomial roots."""
        lo, hi = self.box
        coef = self.polynomial()
        if not np.all(np.isfinite(coef)):
            raise PosteriorFailure("non-finite log-likelihood coefficients")
        # rounding-level top coefficients (relative to the ξ-dependent ones) give spurious roots
        scale = np.max(np.abs(coef[1:])) if coef.size > 1 else 0.0
        coef[1:][np.abs(coef[1:]) <= 1e-15 * scale] = 0.0
        coef = np.trim_zeros(coef, "b")
        if coef.size <= 1:
            return float(self.log_unnormalised(np.array([0.5 * (lo + hi)]))[0]), ((lo, hi),)
        slope = coef[1:] * np.arange(1, coef.size)
        candidates = np.concatenate([[lo, hi], np.clip(_real_parts_of_roots(slope), lo, hi)])
        peak = float(np.max(self.log_unnormalised(candidates)))
        level = peak - self.settings.log_density_floor
        shifted = coef.copy()
        shifted[0] -= level
        roots = _real_parts_of_roots(shifted)
        breaks = np.unique(np.concatenate([[lo, hi], np.clip(roots, lo, hi)]))
        mids = 0.5 * (breaks[:-1] + breaks[1:])
        keep = self.log_unnormalised(mids) >= level
        intervals: list[list[float]] = []
        for left, right, kept in zip(breaks[:-1], breaks[1:], keep, strict=True):
            if not kept:
                continue
            if intervals and intervals[-1][1] == left:
                intervals[-1][1] = right
            else:
                intervals.append([float(left), float(right)])
        if not intervals:
            raise PosteriorFailure("no interval above the log-density floor (roots lost)")
        ends = np.array([e for pair in intervals for e in pair])
        low_finite, high_finite = self.finite_support
        at_box_end = ((ends == lo) & low_finite) | ((ends == hi) & high_finite)
        slack = self.log_unnormalised(ends) - level
        if np.any(slack[~at_box_end] > 1.0):
            raise PosteriorFailure(
                "the posterior's support cannot be resolved in float64 (density at an "
                "interval end is above the floor): the posterior is too narrow"
            )
        widths = np.array([r - left for left, r in intervals])
        resolution = 1e-12 * max(1.0, float(np.max(np.abs(ends))))
        if np.any(widths <= resolution):
            raise PosteriorFailure(f"posterior support narrower than {resolution:.1e}")
        return peak, tuple((float(a), float(b)) for a, b in intervals)

    def adaptive_grid(self) -> tuple[np.ndarray, np.ndarray]:
        peak, intervals = self.support
        lengths = np.array([b - a for a, b in intervals])
        nodes, weights = [], []
        for (a, b), count in zip(intervals, _split(self.settings.grid_points, lengths, 16),
                                 strict=True):
            t, w = gauss_legendre_reference(count)
            x = 0.5 * (a + b) + 0.5 * (b - a) * t
            nodes.append(x)
            weights.append(0.5 * (b - a) * w * np.exp(self.log_unnormalised(x) - peak))
        return np.concatenate(nodes), np.concatenate(weights)

    def prior_grid(self) -> tuple[np.ndarray, np.ndarray]:
        nodes, weights = _prior_grid(self.family, self.settings.grid_points)
        log_like = self.statistics.log_likelihood(self.prior_basis(nodes))
        with np.errstate(over="ignore", invalid="ignore"):
            return nodes, weights * np.exp(log_like - np.max(log_like))

    @cached_property
    def cdf_table(self) -> tuple[np.ndarray, np.ndarray]:
        """(ξ (n,), F(ξ) (n,)): the CDF by the trapezoid rule on uniform points of each interval."""
        if self.prior_poly is None:
            raise ValueError(
                f"prior: the CDF of the posterior needs the prior's density, known for "
                f"{sorted(_LOG_PRIOR_DENSITY)}; family {self.family.name!r} has none here"
            )
        peak, intervals = self.support
        lengths = np.array([b - a for a, b in intervals])
        xs, cdfs, offset = [], [], 0.0
        for (a, b), count in zip(intervals, _split(self.settings.cdf_points, lengths, 64),
                                 strict=True):
            x = np.linspace(a, b, count)
            density = np.exp(self.log_unnormalised(x) - peak)
            cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1])
                                                          * np.diff(x))])
            xs.append(x)
            cdfs.append(offset + cumulative)
            offset += float(cumulative[-1])
        x_all, f_all = np.concatenate(xs), np.concatenate(cdfs)
        return x_all, f_all / offset

    def inverse_cdf(self, probabilities: np.ndarray) -> np.ndarray:
        x, cdf = self.cdf_table
        return np.interp(np.asarray(probabilities, dtype=np.float64), cdf, x)


@dataclass(frozen=True, eq=False)
class XiPosterior:
    """The posterior of ξ after some measurements, with its Gauss rule and orthonormal basis.

    Attributes:
        settings: the :class:`PosteriorSettings`.
        statistics: the sufficient statistics of the data absorbed so far.
        grid_nodes: ``(G,)`` the fine grid ξ_g.
        grid_weights: ``(G,)`` posterior weights w_g (sum 1).
        recurrence: ``(a (n_rec,), b (n_rec,))`` of the posterior's monic orthogonal polynomials.
        family: the posterior as an :class:`~pinnpce.pce.OrthonormalFamily` (unregistered,
            name ``posterior@<accepted updates>``; support that of the prior).
        rule: its N_s-point Gauss rule (``rule.nodes (N_s, 1)``, ``rule.weights (N_s,)``).
        basis: its total-degree basis of order P (``len(basis) = P + 1``).
        mean, std: posterior mean and standard deviation of ξ (on the grid measure).
        ess: effective sample size of ``grid_weights``.
        n_updates: measurements offered (absorbed + skipped + discarded by fallbacks).
        n_skipped: measurements with a non-finite entry (kept the previous posterior).
        n_fallbacks: updates that fell back to the previous posterior.
        last_event: ``"prior"``, ``"updated"``, ``"skipped: ..."`` or ``"fallback: ..."``.
    """

    settings: PosteriorSettings
    statistics: LikelihoodStatistics
    grid_nodes: np.ndarray
    grid_weights: np.ndarray
    recurrence: tuple[np.ndarray, np.ndarray]
    family: pce.OrthonormalFamily
    rule: pce.QuadratureRule
    basis: pce.Basis
    mean: float
    std: float
    ess: float
    density: _PosteriorDensity = field(repr=False, compare=False)
    n_updates: int = 0
    n_skipped: int = 0
    n_fallbacks: int = 0
    last_event: str = "prior"

    @property
    def nodes(self) -> np.ndarray:
        """``(N_s,)`` the posterior Gauss nodes ξ^(j)."""
        return self.rule.nodes[:, 0]

    @property
    def weights(self) -> np.ndarray:
        """``(N_s,)`` the posterior Gauss weights ω_j (sum 1)."""
        return self.rule.weights

    @property
    def prior(self) -> pce.OrthonormalFamily:
        return self.settings.prior_family

    def log_density(self, xi: np.ndarray) -> np.ndarray:
        """Unnormalised log posterior density at ``xi (n,)`` -> ``(n,)`` (max over ξ ≈ 0).

        Relative to the prior's density when that is unknown (``grid="prior"`` families).
        """
        values = self.density.log_unnormalised(np.asarray(xi, dtype=np.float64))
        if self.density.prior_poly is None:
            return values
        return values - self.density.support[0]

    @property
    def support_intervals(self) -> tuple[tuple[float, float], ...]:
        """The intervals holding the posterior mass (density >= e^{−T} of its maximum)."""
        return self.density.support[1]

    def inverse_cdf(self, probabilities: np.ndarray) -> np.ndarray:
        """F⁻¹(p) of the posterior at ``probabilities (n,)`` in [0, 1] -> ``(n,)``.

        From the trapezoid CDF on ``cdf_points`` uniform points of the support
        intervals (relative error ~(h/σ)², h the spacing); needs the prior's density.
        """
        return self.density.inverse_cdf(probabilities)


def _build(settings: PosteriorSettings, statistics: LikelihoodStatistics, accepted: int,
           counters: dict[str, object]) -> XiPosterior:
    density = _PosteriorDensity(settings, statistics)
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        if settings.grid == "adaptive":
            nodes, weights = density.adaptive_grid()
        else:
            nodes, weights = density.prior_grid()
    if not (np.all(np.isfinite(weights)) and np.sum(weights) > 0):
        raise PosteriorFailure("non-finite or zero grid weights")
    weights = weights / np.sum(weights)
    ess = pce.effective_sample_size(weights)
    if ess < settings.min_ess:  # type: ignore[operator]
        raise PosteriorFailure(
            f"effective sample size {ess:.3g} < min_ess {settings.min_ess:g} on the "
            f"{settings.grid!r} grid"
        )
    try:
        a, b = pce.stieltjes_recurrence(nodes, weights, settings.n_recurrence)  # type: ignore[arg-type]
    except ValueError as exc:
        raise PosteriorFailure(str(exc)) from None
    prior = settings.prior_family

    def sampler(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        if density.prior_poly is not None:
            return density.inverse_cdf(rng.uniform(size=shape))
        return rng.choice(nodes, size=shape, p=weights)

    family = pce.family_from_recurrence(
        a, b, name=f"posterior@{accepted}", distribution=f"p(xi | data) under {prior.distribution}",
        support=prior.support, sampler=sampler,
    )
    rule = _gauss_rule(family, settings.n_nodes)  # type: ignore[arg-type]
    basis = pce.total_degree([family], settings.order)
    return XiPosterior(
        settings=settings, statistics=statistics, grid_nodes=nodes, grid_weights=weights,
        recurrence=(a, b), family=family, rule=rule, basis=basis, mean=float(a[0]),
        std=float(np.sqrt(b[1])) if b.size > 1 else 0.0, ess=ess, density=density,
        **counters,  # type: ignore[arg-type]
    )


def _gauss_rule(family: pce.OrthonormalFamily, n: int) -> pce.QuadratureRule:
    """``pce.gauss_rule([family], n)`` field for field, bitwise (its one-dimensional tensor
    product: nodes (n, 1), weights 1·ω), without the multi-dimensional checks it repeats
    around :func:`~pinnpce.pce.gauss_rule_1d` (a posterior family per update)."""
    nodes, weights = pce.gauss_rule_1d(family, n)
    return pce.QuadratureRule(
        nodes=nodes[:, None].copy(), weights=weights.copy(), families=(family,),
        degree_per_dimension=(2 * n - 1,), total_degree=2 * n - 1,
        description=f"tensor Gauss n={(n,)}", points_per_dimension=(n,),
    )


def prior_posterior(settings: PosteriorSettings) -> XiPosterior:
    """The posterior before any measurement: the prior on the fine grid, its rule and basis.

    With a Legendre prior its Gauss rule is Gauss–Legendre (to rounding), with Hermite
    Gauss–Hermite (the adaptive grid truncates N(0, 1) at ±√(2T), mass ~1e-16 outside).
    """
    from pinnpce.smpc.estimation import xi_posterior_nd

    if isinstance(settings, xi_posterior_nd.TensorPosteriorSettings):
        return xi_posterior_nd.tensor_prior_posterior(settings)  # type: ignore[return-value]
    if not isinstance(settings, PosteriorSettings):
        raise ValueError(f"settings: expected PosteriorSettings, got {type(settings).__name__}")
    statistics = LikelihoodStatistics.empty(settings.model_order + 1)  # type: ignore[operator]
    return _build(settings, statistics, 0, {})


def as_batch(measurement: object, model_coefficients: object, n_terms: int
              ) -> tuple[np.ndarray, np.ndarray]:
    try:
        y = np.asarray(measurement, dtype=np.float64)
        model = np.asarray(model_coefficients, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"measurement/model_coefficients: expected numeric arrays; {exc}") from None
    if y.ndim == 1:
        y = y[None]
    if model.ndim == 2:
        model = np.broadcast_to(model, (y.shape[0], *model.shape))
    if y.ndim != 2 or model.ndim != 3 or model.shape != (y.shape[0], n_terms, y.shape[1]):
        raise ValueError(
            f"model_coefficients: expected (N_m={n_terms}, n_y) for a measurement (n_y,), or "
            f"(k, N_m={n_terms}, n_y) for measurements (k, n_y); got model "
            f"{np.shape(model_coefficients)} and measurement {np.shape(measurement)}"
        )
    if not np.all(np.isfinite(model)):
        raise ValueError(
            "model_coefficients: non-finite surrogate PCE coefficients; the model output must "
            "be finite (check the PINN-PCE artifact)"
        )
    return y, model


def update_posterior(
    posterior: XiPosterior, measurement: np.ndarray, model_coefficients: np.ndarray
) -> XiPosterior:
    """Absorb one measurement (or k of them) into the posterior of ξ.

    Args:
        posterior: the current posterior.
        measurement: ``(n_y,)`` y_j, or ``(k, n_y)`` several measurements.
        model_coefficients: ``(N_m, n_y)`` A_j, the PCE coefficients (prior basis, degrees
            0..P_m) of the sensor outputs C w_P(t_j, ξ) at the measurement time, or
            ``(k, N_m, n_y)`` one per measurement.

    Returns:
        The new :class:`XiPosterior`. Rows of ``measurement`` with a non-finite entry are
        skipped (counted in ``n_skipped``); if nothing is left, or the update cannot be
        represented (fallback, counted in ``n_fallbacks`` and logged), the previous
        posterior is returned with updated counters and ``last_event``.

    Raises:
        ValueError: shapes that do not match, non-finite model coefficients.
    """
    from pinnpce.smpc.estimation import xi_posterior_nd

    if isinstance(posterior, xi_posterior_nd.TensorXiPosterior):
        return xi_posterior_nd.update_tensor_posterior(  # type: ignore[return-value]
            posterior, measurement, model_coefficients)
    settings = posterior.settings
    y, model = as_batch(measurement, model_coefficients, settings.model_order + 1)  # type: ignore[operator]
    finite = np.all(np.isfinite(y), axis=1)
    skipped = int(np.count_nonzero(~finite))
    counters = {"n_updates": posterior.n_updates + y.shape[0],
                "n_skipped": posterior.n_skipped + skipped,
                "n_fallbacks": posterior.n_fallbacks}
    if skipped:
        LOG.info("xi posterior: %d measurement(s) with non-finite values skipped", skipped)
    if not finite.any():
        return replace(posterior, last_event="skipped: non-finite measurement", **counters)
    statistics = posterior.statistics.absorbed(model[finite], y[finite],
                                               settings.likelihood_variance)
    accepted = statistics.n_measurements
    try:
        new = _build(settings, statistics, accepted, counters)
    except PosteriorFailure as failure:
        LOG.warning("xi posterior: update %d falls back to the previous posterior (%s)",
                    counters["n_updates"], failure)
        counters["n_fallbacks"] = posterior.n_fallbacks + 1
        return replace(posterior, last_event=f"fallback: {failure}", **counters)
    event = "updated" if not skipped else f"updated; skipped {skipped} non-finite measurement(s)"
    return replace(new, last_event=event)


def posterior_summary(posteriors: Sequence[XiPosterior]) -> dict[str, np.ndarray]:
    """Per-plant arrays ``(n_plants,)`` of a batch of posteriors: mean, std, ess, counters
    (mean and std ``(n_plants, M)`` for M = 2 posteriors)."""
    return {
        "mean": np.array([p.mean for p in posteriors]),
        "std": np.array([p.std for p in posteriors]),
        "ess": np.array([p.ess for p in posteriors]),
        "n_skipped": np.array([p.n_skipped for p in posteriors]),
        "n_fallbacks": np.array([p.n_fallbacks for p in posteriors]),
    }
