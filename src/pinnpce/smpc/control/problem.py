"""The SMPC problem: cost eq. smpc_cost, inputs eq. smpc_input, eq. smpc_chance_tightened.

The cost's one definition (value, gradient, Gauss–Newton pieces) is
:class:`pinnpce.smpc.tracking_cost.TrackingCost`, re-exported here.

Cost over a horizon of N steps from t_k (inputs v_0..v_{N−1}, predicted
moments at t_{k+1}..t_{k+N}):

    J = Σ_{i=1}^{N} w_i [ (μ_i − r_i)ᵀ Q (μ_i − r_i) + ρ tr(Q Σ_i) ] + Σ_{i=0}^{N−1} v_iᵀ R v_i,

w_i = 1 for i < N and w_N = p (terminal weight P = p·Q). Q and R are diagonal.
This is eq. smpc_cost written for tracking (the paper's μᵀQμ with the
reference subtracted) with ρ·tr(QΣ) in place of ρ·tr Σ (equal up to the
factor q when Q = q·I). With ρ = 1 the state terms are exactly
E‖z_i − r_i‖²_Q, the paper's Burgers/KdV cost (eq. kdv_mpc: Σ E‖u − u_ref‖² + λU²,
the i = 0 term being constant and the sum ending at N−1, i.e. p = 0). The
Navier–Stokes cost eq. NS_SMPC_cost is Q = 1, ρ = 1 + ρ_paper (E[(A − A_ref)²]
+ ρ Var A), p = 1, R = λ_a with move blocking N_c: v_i = θ_{min(i, N_c−1)}.

Chance constraints P[C_j z_i ≤ b_j] ≥ 1 − δ_j, i = 1..N, in the tightened form
(eq. smpc_chance_tightened, Proposition prop:error_tightened_chance)

    g_{ij} = C_j μ_i + m_{ij} + ‖C_j‖ ε_P − b_j ≤ 0,

with the back-off m_{ij} = κ_j σ_{ij} (σ_{ij}² = C_j Σ_i C_jᵀ) of ``smpc.chance.quantile``
(:mod:`pinnpce.smpc.control.chance_quantile`): ``gaussian`` κ = Φ⁻¹(1 − δ_j) (the paper),
``cantelli`` κ = √((1 − δ_j)/δ_j), or ``pce``: m_{ij} the (1 − δ_j) quantile of the row's
own expansion C_j (z_i(ξ) − μ_i) under the measure of ξ the moments are taken over (the
prior, or the posterior of the learning loop: :attr:`ChanceConstraints.rule`), so that
C_j μ_i + m_{ij} is the (1 − δ_j) quantile of C_j z_i.

ε_P is one number (the bound of Assumption pinn_accuracy on ‖z_PINN − z‖) or one per
row, ε_{P,j}; :func:`measured_output_error` measures ε_{P,j} from the surrogate's
node states against reference solver states (``smpc.chance.epsilon_p: measured``).

All functions return exact gradients (hand-derived); the predictor carries
them back to the inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy.stats import norm

from pinnpce.smpc.array_checks import real_array
from pinnpce.smpc.control.chance_quantile import (
    Backoff,
    QuantileRule,
    chance_backoff,
    check_quantile_kind,
    pce_backoff,
    standard_kappa,
)
from pinnpce.smpc.tracking_cost import TrackingCost
from pinnpce.smpc.tracking_cost import brief as _brief
from pinnpce.smpc.tracking_cost import finite_at_least as _finite_at_least
from pinnpce.smpc.tracking_cost import horizon_steps as _steps

__all__ = ["TrackingCost", "ChanceConstraints", "InputSet", "MoveBlocking", "tightening_margin",
           "measured_output_error"]


def tightening_margin(
    delta: np.ndarray, std: np.ndarray, row_norm: np.ndarray, epsilon_p: float | np.ndarray
) -> np.ndarray:
    """Φ⁻¹(1 − δ) σ + ‖C‖ ε_P, the back-off of eq. smpc_chance_tightened (broadcast).

    Args:
        delta: δ_j ``(q,)`` (or ``()``); std: σ ``(..., q)``, e.g. ``(N, q)``; row_norm:
            ‖C_j‖ ``(q,)``; epsilon_p: ε_P ``()`` or ``(q,)``.

    Returns:
        The margin ``(..., q)``, the broadcast shape of the arguments.

    Raises:
        ValueError: δ outside (0, 1), a negative or non-finite σ, ‖C‖ or ε_P, or shapes
            that do not broadcast.
    """
    delta = real_array(delta, "delta", "(q,)")
    if not np.all((delta > 0) & (delta < 1)):
        raise ValueError(f"delta: risk levels must lie in (0, 1); got {_brief(delta)}")
    std = _finite_at_least(std, "std", "(..., q)")
    row_norm = _finite_at_least(row_norm, "row_norm", "(q,)")
    epsilon_p = _finite_at_least(epsilon_p, "epsilon_p", "() or (q,)")
    try:
        np.broadcast_shapes(delta.shape, std.shape, row_norm.shape, epsilon_p.shape)
    except ValueError:
        raise ValueError(f"delta, std, row_norm, epsilon_p: shapes {delta.shape}, {std.shape}, "
                         f"{row_norm.shape}, {epsilon_p.shape} do not broadcast to (..., q)"
                         ) from None
    return norm.ppf(1.0 - delta) * std + row_norm * epsilon_p


def measured_output_error(rows: np.ndarray, predicted: np.ndarray, reference: np.ndarray,
                          *, translations: bool = False) -> np.ndarray:
    """ε_{P,j} = max over nodes i and times k of |C_j (z_PINN − z_ref)^(i)_k| / ‖C_j‖₂ (q,).

    The measured surrogate error at the constrained outputs, normalised so that the
    error margin ‖C_j‖₂ ε_{P,j} of eq. smpc_chance_tightened is exactly the largest
    observed |C_j (z_PINN − z_ref)| (Assumption pinn_accuracy restricted to the rows
    that are constrained; for the pointwise rows C_j = ±e_sᵀ it is max |u_PINN − u_ref|
    at the sensor).

    Args:
        rows: (q, n) C.
        predicted: (N_s, nt, n) the predictor's node states z_PINN at the nodes and times.
        reference: (N_s, nt, n) the reference solver's node states at the same nodes/times.
        translations: also maximise over the n circular translations of the state
            vector (a periodic 1D grid): max_{i,k,r} |C_j S_r (z_PINN − z_ref)^(i)_k|,
            (S_r z)_m = z_{(m − r) mod n}. The Galilean shift map predicts the
            controlled state as a translate of the uncontrolled one, u(x − X(t)), so
            its error at a sensor is the uncontrolled error at x_s − X(t) for an
            input-dependent X; this bounds it over every grid translation.

    Raises:
        ValueError: the shapes disagree, a row is zero, or a value is not finite.
    """
    c = np.atleast_2d(real_array(rows, "rows", "(q, n)"))
    z = real_array(predicted, "predicted", "(N_s, nt, n)")
    ref = real_array(reference, "reference", "(N_s, nt, n)")
    if c.ndim != 2 or c.shape[0] < 1 or not np.all(np.isfinite(c)):
        raise ValueError(f"rows: expected finite constraint rows C (q >= 1, n); got shape "
                         f"{c.shape}")
    if z.shape != ref.shape or z.ndim != 3 or z.shape[-1] != c.shape[1]:
        raise ValueError(f"measured epsilon_P needs predicted and reference node states of "
                         f"one shape (N_s, nt, n = {c.shape[1]}), got {z.shape} and {ref.shape}")
    row_norm = np.linalg.norm(c, axis=1)
    if np.any(row_norm == 0):
        raise ValueError("measured epsilon_P: a constraint row C_j is zero")
    diff = z - ref
    if not np.all(np.isfinite(diff)):
        raise ValueError("measured epsilon_P: the node states hold NaN or inf")
    shifts = range(c.shape[1]) if translations else range(1)
    worst = np.zeros(c.shape[0])
    for r in shifts:
        err = np.abs(np.roll(diff, r, axis=-1) @ c.T)  # (N_s, nt, q)
        worst = np.maximum(worst, err.max(axis=(0, 1)))
    return worst / row_norm


@dataclass(frozen=True)
class MoveBlocking:
    """v_i = θ_{min(i, n_moves−1)}, i = 0..N−1 (eq. NS_SMPC_cost's a_{k+min(i−1, N_c−1)})."""

    n_moves: int | None = None  # None: every step free (N_c = N)

    def __post_init__(self) -> None:
        if self.n_moves is not None:
            object.__setattr__(self, "n_moves", _steps(self.n_moves, "n_moves"))

    def moves(self, n_steps: int) -> int:
        """Free moves over a horizon of ``n_steps`` >= 1: min(n_moves, N)."""
        n_steps = _steps(n_steps)
        return n_steps if self.n_moves is None else min(self.n_moves, n_steps)

    def matrix(self, n_steps: int) -> np.ndarray:
        """B (N, n_moves) with v = B θ (per input channel)."""
        n_moves = self.moves(n_steps)
        b = np.zeros((n_steps, n_moves))
        b[np.arange(n_steps), np.minimum(np.arange(n_steps), n_moves - 1)] = 1.0
        return b


@dataclass(frozen=True)
class InputSet:
    """Box input set lower ≤ v ≤ upper per channel (eq. smpc_input). Shapes (m,)."""

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        lower = np.atleast_1d(_finite_at_least(self.lower, "lower", "(m,)", -np.inf, True))
        upper = np.atleast_1d(_finite_at_least(self.upper, "upper", "(m,)", -np.inf, True))
        if lower.ndim != 1 or lower.size < 1:
            raise ValueError(f"lower, upper: expected one bound per input channel (m >= 1,); "
                             f"got shape {lower.shape}")
        if lower.shape != upper.shape or np.any(lower > upper):
            raise ValueError(
                f"input bounds need lower <= upper per channel, got {_brief(lower)} and "
                f"{_brief(upper)}"
            )

    def clip(self, v: np.ndarray) -> np.ndarray:
        """v (..., m) clipped to the box -> (..., m)."""
        return np.clip(v, self.lower, self.upper)


@dataclass(frozen=True)
class ChanceConstraints:
    """Rows C_j (q, n), bounds b_j (q,), risk levels δ_j (q,) in (0, 1), error bound ε_P ≥ 0.

    ``epsilon_p``: one bound for every row or one per row (q,), in state units; the
    margin of row j is ‖C_j‖₂ ε_{P,j}. ``quantile_kind``: the back-off of the module
    docstring (``gaussian``, ``cantelli`` or ``pce``); ``rule``: the
    :class:`~pinnpce.smpc.control.chance_quantile.QuantileRule` of the measure of ξ and the basis
    of the moments (``pce`` only; :meth:`with_rule`, e.g. once per update of the posterior).
    """

    rows: np.ndarray
    bounds: np.ndarray
    delta: np.ndarray
    epsilon_p: float | np.ndarray = 0.0
    tightened: bool = True
    labels: tuple[str, ...] = field(default_factory=tuple)
    quantile_kind: str = "gaussian"
    rule: QuantileRule | None = field(default=None, repr=False, compare=False)
    #: (nt, q) ε_{P,j}(t_k) per time index k of the fields' grid (``epsilon_p: conformal``,
    #: :mod:`pinnpce.smpc.experiments.conformal_margin`), or None: a loop that knows the time of its
    #: horizon may tighten by :meth:`epsilon_window` instead of ``epsilon_p``
    epsilon_profile: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        rows = np.atleast_2d(real_array(self.rows, "rows", "(q, n)"))
        if rows.ndim != 2 or rows.shape[0] < 1 or rows.shape[1] < 1 \
                or not np.all(np.isfinite(rows)):
            raise ValueError(f"rows: expected finite constraint rows C (q >= 1, n >= 1); got "
                             f"shape {rows.shape}")
        check_quantile_kind(self.quantile_kind)
        delta = real_array(self.delta, "delta", "() or (q,)")
        if not np.all((delta > 0) & (delta < 1)):  # NaN fails too
            raise ValueError(f"chance constraint delta must lie in (0, 1), got "
                             f"{_brief(self.delta)}")
        if delta.shape not in ((), (rows.shape[0],)):
            raise ValueError(f"delta: expected one risk level or one per row ({rows.shape[0]},)"
                             f"; got shape {delta.shape}")
        bounds = _finite_at_least(self.bounds, "bounds", f"({rows.shape[0]},)", -np.inf, True)
        if bounds.shape != (rows.shape[0],):
            raise ValueError(
                f"bounds must be (q,) = ({rows.shape[0]},), got {np.shape(self.bounds)}"
            )
        if not isinstance(self.tightened, bool | np.bool_):
            raise ValueError(f"tightened: expected True or False; got {_brief(self.tightened)}")
        if not isinstance(self.labels, tuple) or not all(isinstance(x, str) for x in self.labels):
            raise ValueError(f"labels: expected a tuple of strings; got {_brief(self.labels)}")
        eps = real_array(self.epsilon_p, "epsilon_p", "() or (q,)")
        if eps.shape not in ((), (rows.shape[0],)):
            raise ValueError(f"epsilon_P must be one number or one per row ({rows.shape[0]},), "
                             f"got shape {eps.shape}")
        if np.any(~np.isfinite(eps)) or np.any(eps < 0):
            raise ValueError(f"epsilon_P must be finite and >= 0, got {_brief(self.epsilon_p)}")

    def epsilon_rows(self) -> np.ndarray:
        """ε_{P,j} (q,): the configured bound of each row (zero rows: none)."""
        return np.broadcast_to(np.asarray(self.epsilon_p, dtype=np.float64),
                               (self.n_rows,)).copy()

    @property
    def n_rows(self) -> int:
        return int(np.atleast_2d(self.rows).shape[0])

    @property
    def delta_rows(self) -> np.ndarray:
        """δ_j (q,)."""
        return self._delta_rows.copy()

    @cached_property
    def _delta_rows(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.delta, dtype=np.float64), (self.n_rows,)).copy()

    def with_bounds(self, bounds: np.ndarray) -> ChanceConstraints:
        """The same constraints with other bounds b (q,)."""
        return replace(self, bounds=np.asarray(bounds, dtype=np.float64))

    def with_tightening(self, tightened: bool) -> ChanceConstraints:
        return replace(self, tightened=bool(tightened))

    def with_rule(self, rule: QuantileRule | None) -> ChanceConstraints:
        """The same constraints with the ``pce`` back-off taken under ``rule``'s measure."""
        return replace(self, rule=rule)

    def quantile(self) -> np.ndarray:
        """κ_j (q,) of ``gaussian`` (Φ⁻¹(1 − δ_j)) or ``cantelli`` (√((1 − δ_j)/δ_j));
        zero when the tightening is switched off. ``pce`` has no row-constant κ (its
        back-off depends on the row's expansion): use :meth:`backoff`."""
        if not self.tightened:
            return np.zeros(self.n_rows)
        if self.quantile_kind == "pce":
            raise ValueError("quantile: the 'pce' back-off depends on the row's expansion; "
                             "use ChanceConstraints.backoff(row_dev)")
        return standard_kappa(self.quantile_kind, self.delta_rows)

    def backoff(self, row_dev: np.ndarray) -> Backoff:
        """The back-off m_ij (module docstring) of C d_α ``row_dev (N, n_dev, q)``, with its
        gradient (:class:`~pinnpce.smpc.control.chance_quantile.Backoff`; zero when not tightened).

        Raises:
            ValueError: ``pce`` without a :attr:`rule`.
        """
        dev = np.asarray(row_dev, dtype=np.float64)
        if not self.tightened:
            zeros = np.zeros((dev.shape[0], dev.shape[2]))
            return Backoff(zeros, zeros.copy(), np.zeros_like(dev))
        if self.quantile_kind == "pce" and self.rule is None:
            raise ValueError("smpc.chance.quantile: 'pce' needs the quantile rule of the measure "
                             "of xi (ChanceConstraints.with_rule(quantile_rule(...)))")
        if self.quantile_kind == "pce":
            return pce_backoff(dev, self._delta_rows, self.rule)
        return chance_backoff(self.quantile_kind, self.delta_rows, dev, self.rule)

    def error_margin(self) -> np.ndarray:
        """‖C_j‖₂ ε_P (q,), zero when the tightening is switched off."""
        return self._error_margin.copy()

    @cached_property
    def _error_margin(self) -> np.ndarray:
        if not self.tightened:
            return np.zeros(self.n_rows)
        return np.linalg.norm(np.atleast_2d(self.rows), axis=1) * self.epsilon_rows()

    def with_epsilon_profile(self, profile: np.ndarray | None) -> ChanceConstraints:
        """The same constraints with a time profile ε_{P,j}(t_k) ``(nt, q)`` (None: none)."""
        if profile is None:
            return replace(self, epsilon_profile=None)
        values = np.asarray(profile, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != self.n_rows or values.shape[0] == 0:
            raise ValueError(f"epsilon_profile: expected (nt, q = {self.n_rows}) values; got "
                             f"{values.shape}")
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise ValueError("epsilon_profile: every value must be finite and >= 0")
        return replace(self, epsilon_profile=values)

    def epsilon_window(self, first: int, n_steps: int) -> np.ndarray:
        """max over k = first..first + n_steps − 1 of ε_{P,j}(t_k) ``(q,)`` (indices past the
        profile's end read its last time); :meth:`epsilon_rows` without a profile."""
        if self.epsilon_profile is None:
            return self.epsilon_rows()
        last = self.epsilon_profile.shape[0] - 1
        ks = np.clip(np.arange(int(first), int(first) + max(int(n_steps), 1)), 0, last)
        return self.epsilon_profile[ks].max(axis=0)

    def with_epsilon(self, epsilon_p: float | np.ndarray) -> ChanceConstraints:
        """The same constraints with another ``epsilon_p`` ε_P (one number () or (q,))."""
        return replace(self, epsilon_p=epsilon_p)

    def evaluate(
        self, row_mean: np.ndarray, row_dev: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """g (N, q) of eq. smpc_chance_tightened from C μ (N, q) and C d_α (N, n_dev, q).

        ``row_mean``: C μ (N, q); ``row_dev``: C d_α (N, n_dev, q).

        Returns (g, ∂g/∂(Cμ) (N, q) (= 1), ∂g/∂(C d) (N, n_dev, q)); g ≤ 0 is feasible.
        """
        back = self.backoff(row_dev)
        g = row_mean + back.margin + self._error_margin - self.bounds  # read, not copied
        return g, np.ones_like(row_mean), back.d_margin
