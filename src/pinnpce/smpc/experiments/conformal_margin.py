"""ε_P of ``smpc.chance.epsilon_p: conformal``: a split-conformal quantile of the surrogate error.

Risk split. The tightened row of eq. smpc_chance_tightened is C_j μ + m_j + ‖C_j‖ ε_j ≤ b_j.
With the surrogate's error e(ξ, t) = z(ξ, t) − z_PCE(ξ, t) (the plant minus the PINN-PCE
expansion at the same ξ), C_j z = C_j z_PCE + C_j e, so by the union bound

    P[C_j z > C_j μ + m_j + ‖C_j‖ ε_j] ≤ P[C_j z_PCE > C_j μ + m_j] + P[|C_j e| > ‖C_j‖ ε_j]
                                       ≤ δ_ξ + δ_model = δ,

where m_j is the back-off of ``smpc.chance.quantile`` at level 1 − δ_ξ (``pce``: the
(1 − δ_ξ) quantile of C_j (z_PCE − μ) itself) and ε_j the conformal (1 − δ_model) quantile
of |C_j e| / ‖C_j‖ below. The split is δ_model = f δ, δ_ξ = (1 − f) δ, f =
``smpc.chance.model_risk_fraction`` (:func:`split_risk`). This replaces the worst-case
ε_P of Assumption pinn_accuracy (``epsilon_p: measured``, the max over the Gauss nodes,
which spends no risk) by a calibrated one that spends δ_model.

Split conformal quantile (Vovk, Gammerman & Shafer, *Algorithmic Learning in a Random
World*, Springer 2005; Angelopoulos & Bates, "A gentle introduction to conformal
prediction and distribution-free uncertainty quantification", arXiv:2107.07511, sec. 1 and
Theorem D.1): for scores s_1..s_n of n calibration draws and the score s_{n+1} of a new
draw, **exchangeable** (here: i.i.d.), the ⌈(n + 1)(1 − a)⌉-th smallest calibration score
q̂ satisfies the finite-sample marginal guarantee

    P[s_{n+1} ≤ q̂] ≥ 1 − a           (and ≤ 1 − a + 1/(n + 1) when there are no ties),

the probability being over the calibration draws and the new one together. It needs
⌈(n + 1)(1 − a)⌉ ≤ n, i.e. n ≥ (1 − a)/a (:func:`conformal_quantile` refuses fewer).

Scores (:func:`calibration_scores`): n = ``smpc.chance.calibration_draws`` draws ξ_i from
the prior of ξ (the law of the true plants), from a seeded stream independent of the true
plants' draws (:func:`~pinnpce.smpc.experiments.plant_batch.true_parameter_batch`) and of the Gauss
nodes; the plant (the same simulator as the true plants) run from each with zero input over
every time t_k the predictor reaches; z_PCE(ξ_i, t_k) = Σ_α ĉ_α(t_k) Ψ_α(ξ_i) with ĉ the
projection (:class:`~pinnpce.smpc.prediction.moments.PCEMoments`) of the predictor's zero-input node
states (the ones ``epsilon_p: measured`` uses,
:func:`~pinnpce.smpc.experiments.builders.surrogate_model_map`).
Per draw, time and row

    s_ijk = |C_j (z(ξ_i, t_k) − z_PCE(ξ_i, t_k))| / ‖C_j‖₂

(for the Galilean shift map the max over every circular translation of the error field,
as for ``measured``: its controlled prediction is a translate of the uncontrolled one).
No score is seen by training: the PINN is fitted to the PDE residual, the expansion to the
node states. At each time t_k the n scores are i.i.d. (one per independent ξ_i), so the
conformal quantile ε_j(t_k) of that time is valid for that time
(:meth:`ConformalMargin.epsilon_profile`); a chance constraint is one per step, so the
bound of each predicted step needs only its own time's guarantee, not a simultaneous one.
The loops use ε_j = max_k ε_j(t_k) over the times the predictor reaches
(:meth:`ConformalMargin.epsilon`), valid at every step; the measured loop the max over the
times of the current horizon only (:class:`~pinnpce.smpc.control.problem.ChanceConstraints`
``epsilon_profile``).

What the guarantee covers: for each step t_k and row j, a new plant ξ ~ prior has
P[|C_j e(ξ, t_k)| ≤ ‖C_j‖ ε_j(t_k)] ≥ 1 − δ_model, marginally over ξ and the calibration
draws (per row; a union over rows or steps is not claimed).

``smpc.chance.conformal_score: increment`` (a modelling choice for the measured loop, not
the default): the measured loop corrects its prediction by the state estimate at every
update t_k, so what its horizon mispredicts is the error's change since t_k,
e(t_{k+h}) − e(t_k), not e itself. :func:`increment_scores` calibrates that change over
each horizon of the loop's update schedule (the split-conformal step is the same, so the
guarantee is the one above for that score). It assumes what the score models: an
estimate equal to the state at t_k (its noise is the loop's separate noise term; the
``offset`` estimate removes only the low Fourier modes of the error) and, for the shift
map, one translation over the horizon (the uniform input's shift changes within it).

``smpc.chance.conformal_score: corrected`` (the closed-loop score): what the tightened row
of the measured loop sees is not the open-loop surrogate error but the residual of its
*corrected* prediction, after the estimate's correction and the back-off. For a loop that
tightens at δ, the n calibration plants (the draws ξ_i above, each with its own noise
stream, :data:`CALIBRATION_PLANT_OFFSET`) run the same measured loop (learning, estimate,
back-off m_j and noise term at level 1 − δ: ``model_risk_fraction`` is not used) with
ε = 0, and each step t_k applied after
the update at t_u (u < k ≤ u + r) gives the signed excess

    s_ijk = (C_j z_i(t_k) − C_j ẑ_i(t_k | t_u) − m_ij(u) − n_ij(u)) / ‖C_j‖

(:func:`corrected_scores`): ẑ(t_k | t_u) the loop's corrected prediction (``predicted_mean``:
μ + d, or the anchored mean), m_ij(u) its back-off at the first predicted step and n_ij(u)
its estimate-noise term (for k > u + 1 the first step's back-off stands in for the later
steps', which is larger for a spreading prediction: a conservative score). The loop at δ
then tightens by ε_j = max(0, max_k q̂_jk) with q̂_jk the split-conformal (1 − δ) quantile
of s_·jk over the calibration plants (:func:`corrected_epsilon`). This is conformalized
quantile regression (Romano, Patterson & Candès, "Conformalized quantile regression",
NeurIPS 2019): the back-off is the base quantile, ε its calibrated correction, and the whole
δ is spent on the one event s > ε, with no union bound: for each step t_k and row j,

    P[C_j z(t_k) > b_j] ≤ P[s_jk > ε_j] ≤ δ

for a new plant exchangeable with the calibration plants (ξ ~ prior, its own noise), when
the plan meets its tightened row. Caveat stated, not hidden: the calibration loop runs
with ε = 0, the tightened loop with ε_j; the guarantee transfers where the corrected
residual's law does not depend on that constant tightening (one calibration pass, not a
fixed point). The cost is n closed loops per δ (not an open-loop simulation), so
``calibration_draws`` should be about the smallest n ≥ (1 − δ)/δ of the smallest δ.

What none of the open-loop scores covers: the error of a controlled prediction beyond the
shift map's translation argument (uniform input only), the estimate's own error (the noise
term), and whether the back-off's quantile holds for the feedback loop's corrected
prediction (the ``corrected`` score calibrates exactly that).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.pdes.base import uncertain_parameters
from pinnpce.smpc.experiments.builders import build_setup, surrogate_model_map
from pinnpce.smpc.experiments.model_error import zero_input_rollout
from pinnpce.smpc.experiments.plant_batch import physical_parameters
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap

__all__ = ["CALIBRATION_PLANT_OFFSET", "CALIBRATION_STREAM", "CONFORMAL_SCORES",
           "ConformalMargin", "calibration_draws", "calibration_scores", "conformal_quantile",
           "conformal_rank", "corrected_epsilon", "corrected_scores", "epsilon_at",
           "increment_scores", "row_errors", "split_risk", "tightening_at"]

#: Second word of the calibration draws' seed, ``default_rng([seed, CALIBRATION_STREAM])``:
#: a stream independent of the true plants' ``default_rng(seed)``.
CALIBRATION_STREAM = 0xC0F0

#: Plant id of the first calibration plant of ``conformal_score: corrected``: its noise stream
#: ``plant_rng(seed, CALIBRATION_PLANT_OFFSET + i)`` is none of the true plants' (ids < B).
CALIBRATION_PLANT_OFFSET = 1 << 20

#: the values of ``smpc.chance.conformal_score``
CONFORMAL_SCORES = ("absolute", "increment", "corrected")

#: Draws of the plant simulated per chunk of :func:`calibration_scores` (memory bound).
SCORE_CHUNK = 32


def conformal_rank(n: int, alpha: float) -> int:
    """k = ⌈(n + 1)(1 − a)⌉: the rank of the split-conformal (1 − a) quantile among n scores.

    Raises ValueError where k > n (too few scores for level 1 − a: n ≥ (1 − a)/a needed).
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"calibration scores: need an int n >= 1; got {n!r}")
    a = float(alpha)
    if not 0.0 < a < 1.0:
        raise ValueError(f"conformal level: the miscoverage a must lie in (0, 1); got {alpha!r}")
    # round first: (n + 1)(1 − a) is an integer in exact arithmetic for many (n, a)
    rank = math.ceil(round((int(n) + 1) * (1.0 - a), 9))
    if rank > n:
        need = math.ceil(round((1.0 - a) / a, 9))
        raise ValueError(f"smpc.chance.calibration_draws: {n} scores cannot give a conformal "
                         f"(1 - {a:.3g}) quantile (needs n >= (1 - a)/a = {need}); raise "
                         "calibration_draws or model_risk_fraction")
    return max(rank, 1)


def conformal_quantile(scores: np.ndarray, alpha: float) -> np.ndarray:
    """The split-conformal (1 − a) quantile of ``scores`` along axis 0 (module docstring).

    Args:
        scores: ``(n, *rest)`` calibration scores (finite).
        alpha: the miscoverage a in (0, 1).

    Returns:
        ``(*rest)`` the ⌈(n + 1)(1 − a)⌉-th smallest score of each column.
    """
    s = np.asarray(scores, dtype=np.float64)
    if s.ndim == 0 or s.shape[0] == 0:
        raise ValueError(f"calibration scores: expected (n, ...) with n >= 1; got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError("calibration scores: NaN or inf (the plant or the surrogate diverged)")
    rank = conformal_rank(s.shape[0], alpha)
    return np.sort(s, axis=0)[rank - 1]


def split_risk(delta: float | np.ndarray, model_risk_fraction: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """(δ_ξ, δ_model) = ((1 − f) δ, f δ): δ = δ_ξ + δ_model (module docstring).

    ``delta``: δ ``()`` or ``(q,)`` in (0, 1); ``model_risk_fraction``: f in (0, 1).
    Returns two arrays of the shape of ``delta``.
    """
    f = float(model_risk_fraction)
    if not 0.0 < f < 1.0:
        raise ValueError(f"smpc.chance.model_risk_fraction: must lie in (0, 1) (the share of "
                         f"delta given to the surrogate error); got {model_risk_fraction!r}")
    d = np.asarray(delta, dtype=np.float64)
    if not np.all((d > 0) & (d < 1)):
        raise ValueError(f"smpc.chance.delta: every risk level must lie in (0, 1); got {delta!r}")
    return (1.0 - f) * d, f * d


@dataclass(frozen=True)
class ConformalMargin:
    """Calibration scores and the risk split: ε_j(t_k) of every δ (module docstring).

    Attributes:
        scores: ``(n, nt, q)`` s_ijk per calibration draw i, time t_k of the predictor's
            reach (k = 0..nt−1 on the fields' grid) and constraint row j (state units).
        model_risk_fraction: f, δ_model = f δ.
        xi: ``(n,)`` the calibration draws of the standard variable (M > 1: ``(n, M)``;
            provenance; with ``corrected`` the calibration plants).
        score: ``smpc.chance.conformal_score``; ``corrected``: the measured loop calibrates
            ε per δ in closed loop (:func:`corrected_epsilon`), ``scores`` (the ``absolute``
            ones) serve only the loop without feedback.
    """

    scores: np.ndarray
    model_risk_fraction: float
    xi: np.ndarray
    score: str = "absolute"

    def __post_init__(self) -> None:
        s = np.asarray(self.scores)
        if s.ndim != 3:
            raise ValueError(f"ConformalMargin: scores must be (n, nt, q); got {s.shape}")
        split_risk(0.5, self.model_risk_fraction)
        if self.score not in CONFORMAL_SCORES:
            raise ValueError(f"smpc.chance.conformal_score: {self.score!r}; use one of "
                             f"{', '.join(CONFORMAL_SCORES)}")

    @property
    def n_draws(self) -> int:
        return int(np.asarray(self.scores).shape[0])

    def split(self, delta: float) -> tuple[float, float]:
        """(δ_ξ, δ_model) of a risk level δ."""
        d_xi, d_model = split_risk(float(delta), self.model_risk_fraction)
        return float(d_xi), float(d_model)

    def epsilon_profile(self, delta: float) -> np.ndarray:
        """ε_j(t_k) ``(nt, q)``: the conformal (1 − f δ) quantile of each time's and row's
        scores (per step: P[|C_j e(ξ, t_k)| ≤ ‖C_j‖ ε_j(t_k)] ≥ 1 − f δ for each k)."""
        return conformal_quantile(self.scores, self.split(delta)[1])

    def epsilon(self, delta: float) -> np.ndarray:
        """ε_j ``(q,)`` = max_k ε_j(t_k): one bound per row valid at every step."""
        profile = self.epsilon_profile(delta)
        return profile.max(axis=0) if profile.shape[0] else np.zeros(profile.shape[1])


def epsilon_at(epsilon_p: Any, delta: float) -> Any:
    """ε_P for risk level δ: ``epsilon_p`` itself unless it is a :class:`ConformalMargin`."""
    return epsilon_p.epsilon(delta) if isinstance(epsilon_p, ConformalMargin) else epsilon_p


def tightening_at(settings: Any, delta: float, epsilon_p: Any) -> tuple[Any, Any]:
    """(settings, ε_P) of a loop tightened at risk level δ.

    For a :class:`ConformalMargin`: ``settings`` with ``chance.delta`` = δ_ξ (the level of
    the back-off) and ε_j = the conformal (1 − δ_model) quantile (``corrected``: the back-off
    at δ itself and ε = 0 until :func:`corrected_epsilon` calibrates it); otherwise ``settings``
    with ``chance.delta`` = δ and ``epsilon_p`` unchanged (``measured``, a number: the whole
    δ goes to the back-off). ``settings``: :class:`~pinnpce.smpc.experiments.settings.SMPCSettings`.
    """
    if isinstance(epsilon_p, ConformalMargin) and epsilon_p.score == "corrected":
        # the back-off at the whole δ, ε calibrated on top of it (corrected_epsilon)
        return settings.with_chance(delta=float(delta)), 0.0
    if isinstance(epsilon_p, ConformalMargin):
        delta_xi, _ = epsilon_p.split(delta)
        return settings.with_chance(delta=delta_xi), epsilon_p.epsilon(delta)
    return settings.with_chance(delta=float(delta)), epsilon_p


def row_errors(rows: np.ndarray, error: np.ndarray, *, translations: bool = False
               ) -> np.ndarray:
    """|C_j e_{b,k}| / ‖C_j‖₂ per member b, time k and row j: ``(B, nt, q)``.

    Args:
        rows: ``(q, n)`` C.
        error: ``(B, nt, n)`` e of B members at nt times.
        translations: the max over the n circular translations S_r of the state vector,
            max_r |C_j S_r e_{b,k}|, (S_r e)_m = e_{(m − r) mod n}, as
            :func:`~pinnpce.smpc.control.problem.measured_output_error` (computed here as a
            circular cross-correlation by FFT).
    """
    c = np.atleast_2d(np.asarray(rows, dtype=np.float64))
    e = np.asarray(error, dtype=np.float64)
    if e.ndim != 3 or e.shape[-1] != c.shape[1]:
        raise ValueError(f"row_errors: error must be (B, nt, n = {c.shape[1]}); got {e.shape}")
    norms = np.linalg.norm(c, axis=1)
    if np.any(norms == 0):
        raise ValueError("row_errors: a constraint row C_j is zero")
    if not translations:
        return np.abs(e @ c.T) / norms
    # g_r = Σ_m c_m e_{m−r}: FFT of g is C_k conj(E_k) for real e
    spectrum = np.conj(np.fft.rfft(e, axis=-1))                       # (B, nt, n//2+1)
    out = np.empty((e.shape[0], e.shape[1], c.shape[0]))
    for j, row in enumerate(c):
        corr = np.fft.irfft(spectrum * np.fft.rfft(row), n=c.shape[1], axis=-1)
        out[..., j] = np.max(np.abs(corr), axis=-1)
    return out / norms


def increment_scores(rows: np.ndarray, error: np.ndarray, *, update_every: int, horizon: int,
                     translations: bool = False) -> np.ndarray:
    """Scores of ``conformal_score: increment`` per member, time and row: ``(B, nt, q)``.

    For the update times k = 0, r, 2r, … (r = ``update_every``) the error of a prediction
    re-anchored to the true state at t_k, s_bj(k) = max_{h=1..N} |C_j (e_{k+h} − e_k)| / ‖C_j‖
    (N = ``horizon``, k + h < nt; with ``translations`` the max over one circular translation
    applied to both times, :func:`row_errors`), laid out by the predicted time
    j: P_bj(j) = max over the update times k with k < j ≤ k + N of s_bj(k) (0 at j = 0). A
    loop that tightens the horizon from t_k by max_{j = k+1..k+N} of the conformal
    quantile of P(j) so uses at least the quantile of s(k) (order statistics are monotone).

    Args:
        rows: ``(q, n)`` C; error: ``(B, nt, n)`` e of B members at nt times.
    """
    e = np.asarray(error, dtype=np.float64)
    every, n_ahead = int(update_every), int(horizon)
    if every < 1 or n_ahead < 1:
        raise ValueError(f"increment_scores: update_every and horizon must be >= 1; got "
                         f"{update_every}, {horizon}")
    n_rows = np.atleast_2d(rows).shape[0]
    laid_out = np.zeros((e.shape[0], e.shape[1], n_rows))
    for k in range(0, e.shape[1] - 1, every):
        last = min(k + n_ahead, e.shape[1] - 1)
        step = e[:, k + 1: last + 1] - e[:, k: k + 1]                  # (B, h, n)
        worst = row_errors(rows, step, translations=translations).max(axis=1)  # (B, q)
        laid_out[:, k + 1: last + 1] = np.maximum(laid_out[:, k + 1: last + 1],
                                                  worst[:, None, :])
    return laid_out


def _chunk_scores(setup: Any, settings: Any, nu: np.ndarray, psi: np.ndarray,
                  coefficients: np.ndarray, translations: bool) -> np.ndarray:
    """The scores ``(b, nt', q)`` of b calibration plants at ν ``(b,)``: each plant simulated
    with zero input against the surrogate Σ_α c_α ψ_α(ξ) (``psi (b, N_P)``, ``coefficients
    (nt', N_P, n)``), scored by ``smpc.chance.conformal_score``."""
    chance = settings.chance
    n_ahead = coefficients.shape[0] - 1
    rows = np.atleast_2d(setup.constraints.rows)
    plant = setup.make_plant(nu)
    states = [plant.states()[None]]
    if n_ahead > 0:
        states.append(plant.advance(np.zeros((n_ahead, plant.n_inputs))))
    simulated = np.concatenate(states).transpose(1, 0, 2)            # (b, nt', n)
    surrogate = np.einsum("ia,kan->ikn", psi, coefficients)
    error = simulated - surrogate
    if not np.all(np.isfinite(error)):
        raise ValueError("epsilon_p: conformal: the calibration plants or the surrogate "
                         "hold NaN or inf")
    if chance.conformal_score == "increment":
        return increment_scores(rows, error, update_every=settings.update_every,
                                horizon=settings.horizon, translations=translations)
    if chance.conformal_score in ("absolute", "corrected"):
        # corrected: these open-loop scores are replaced per δ by the closed-loop ones
        # (corrected_scores, from the calibration plants' loops)
        return row_errors(rows, error, translations=translations)
    raise ValueError(f"smpc.chance.conformal_score: {chance.conformal_score!r}; use "
                     "absolute, increment or corrected")


def calibration_draws(case: Any, n_draws: int, seed: int) -> np.ndarray:
    """The calibration draws of ξ from its prior, from the stream ``default_rng([seed,
    CALIBRATION_STREAM])``, each column from its family's sampler in turn (as
    :func:`~pinnpce.smpc.experiments.plant_batch.true_parameter_batch`).

    Returns:
        ``(n,)`` for one uncertain parameter; ``(n, M)`` for M > 1
        (:func:`~pinnpce.pdes.base.uncertain_parameters` order).
    """
    rng = np.random.default_rng([int(seed), CALIBRATION_STREAM])
    parameters = uncertain_parameters(case)
    if len(parameters) == 1:
        return np.asarray(pce.get_family(case.parameter.pce_family).sampler(rng, (n_draws,)),
                          dtype=np.float64)
    return np.stack([pce.get_family(p.pce_family).sampler(rng, (n_draws,))
                     for p in parameters], axis=1).astype(np.float64)


def calibration_scores(case: Any, datasets: Any, settings: Any, seed: int) -> ConformalMargin:
    """The :class:`ConformalMargin` of ``epsilon_p: conformal`` (module docstring).

    Args:
        case: the PDE case.
        datasets: the ``pce_fields`` datasets (``t (nt,)``, ``nodes (N_s, M)``, ``weights
            (N_s,)``, ``multi_indices (N_P, M)``, ``node_fields (N_s, n_comp, nt, *space)``);
            M > 1: the draws ξ_i ``(n, M)`` from the prior of every parameter
            (:func:`calibration_draws`), each calibration plant at all M of its values.
        settings: the ``smpc`` settings (``chance.calibration_draws``,
            ``chance.model_risk_fraction``, ``chance.conformal_score``: ``absolute`` the
            scores s_ijk of the module docstring, ``increment`` those of
            :func:`increment_scores`; the chance constraint's rows).
        seed: the config's seed (the draws: ``default_rng([seed, CALIBRATION_STREAM])``).

    Returns:
        The margin with ``scores (n, nt, q)`` (nt the times the predictor reaches);
        ``(n, 0, 0)`` without a chance constraint.
    """
    chance = settings.chance
    if chance.conformal_score not in CONFORMAL_SCORES:
        raise ValueError(f"smpc.chance.conformal_score: {chance.conformal_score!r}; use one of "
                         f"{', '.join(CONFORMAL_SCORES)}")
    n_draws = int(chance.calibration_draws)
    fraction = float(chance.model_risk_fraction)
    split_risk(0.5, fraction)
    setup = build_setup(case, datasets, settings.with_chance(epsilon_p=0.0), epsilon_p=0.0)
    xi = calibration_draws(case, n_draws, seed)
    if setup.constraints is None:
        return ConformalMargin(np.zeros((n_draws, 0, 0)), fraction, xi,
                               str(chance.conformal_score))
    step_map = surrogate_model_map(case, datasets, setup)
    nodes_rollout = np.ascontiguousarray(zero_input_rollout(
        step_map, np.asarray(datasets["t"]).size).transpose(1, 0, 2))   # (nt', N_s, n)
    coefficients = setup.predictor.moments.coefficients(nodes_rollout)  # (nt', N_P, n)
    psi = setup.predictor.moments.basis.evaluate(xi[:, None] if xi.ndim == 1 else xi)
    translations = isinstance(step_map, GalileanShiftMap)                # psi (n_draws, N_P)
    nu = physical_parameters(case, xi)                                   # (n,) or (n, M)
    scores = np.empty((n_draws, nodes_rollout.shape[0], np.atleast_2d(setup.constraints.rows)
                       .shape[0]))
    for start in range(0, n_draws, SCORE_CHUNK):
        part = slice(start, min(start + SCORE_CHUNK, n_draws))
        scores[part] = _chunk_scores(setup, settings, nu[part], psi[part], coefficients,
                                     translations)
    return ConformalMargin(scores, fraction, xi, str(chance.conformal_score))


def corrected_scores(rows: np.ndarray, states: np.ndarray, predicted: np.ndarray,
                     update_steps: np.ndarray, backoff: np.ndarray, noise: np.ndarray
                     ) -> np.ndarray:
    """s_ijk of ``conformal_score: corrected`` (module docstring): ``(n, K, q)`` for t_1..t_K.

    Args:
        rows: ``(q, n_x)`` C (the rows in the form C z ≤ b).
        states: ``(n, K + 1, n_x)`` the calibration plants' states z_i(t_0..t_K).
        predicted: ``(n, K + 1, n_x)`` the loop's corrected prediction ẑ_i(t_k | t_u).
        update_steps: ``(U,)`` the update indices u (increasing, the first 0).
        backoff: ``(n, U, q)`` m_ij(u) at the first predicted step of each update.
        noise: ``(n, U, q)`` the estimate-noise term n_ij(u) of each update.
    """
    c = np.atleast_2d(np.asarray(rows, dtype=np.float64))
    z = np.asarray(states, dtype=np.float64)
    zhat = np.asarray(predicted, dtype=np.float64)
    steps = np.asarray(update_steps, dtype=np.int64)
    if z.ndim != 3 or zhat.shape != z.shape or z.shape[-1] != c.shape[1]:
        raise ValueError(f"corrected_scores: states and predicted must both be (n, K + 1, "
                         f"n_x = {c.shape[1]}); got {z.shape} and {zhat.shape}")
    if steps.ndim != 1 or steps.size == 0 or steps[0] != 0 or np.any(np.diff(steps) <= 0):
        raise ValueError(f"corrected_scores: update_steps must increase from 0; got {steps}")
    times = np.arange(1, z.shape[1])
    owner = np.searchsorted(steps, times, side="left") - 1              # u < k: (K,)
    margin = np.asarray(backoff, dtype=np.float64) + np.asarray(noise, dtype=np.float64)
    excess = (z[:, 1:] - zhat[:, 1:]) @ c.T - margin[:, owner]            # (n, K, q)
    if not np.all(np.isfinite(excess)):
        raise ValueError("conformal_score: corrected: a calibration loop holds NaN or inf")
    return excess / np.linalg.norm(c, axis=1)


def corrected_epsilon(scores: np.ndarray, delta: float) -> np.ndarray:
    """ε_j ``(q,)`` = max(0, max_k q̂_jk), q̂_jk the split-conformal (1 − δ) quantile over the
    n calibration plants of ``scores (n, K, q)`` (:func:`corrected_scores`) at step t_k."""
    s = np.asarray(scores, dtype=np.float64)
    if s.ndim != 3:
        raise ValueError(f"corrected_epsilon: scores must be (n, K, q); got {s.shape}")
    if s.shape[1] == 0:
        return np.zeros(s.shape[2])
    return np.maximum(conformal_quantile(s, float(delta)).max(axis=0), 0.0)
