"""The metrics of the SMPC experiment, each with the exact grid, norm and time points it uses.

Notation: the closed loop runs K control steps of Δt; t_k = kΔt, k = 0..K. The plant is
simulated at the N_s Gauss nodes ξ^(j) (weights ω_j summing to 1) and at B true draws ξ_b.
"E" below is the Gauss quadrature over the plant at the nodes, E[f] = Σ_j ω_j f(ξ^(j)) (the
expectation the PCE of the plant response would give; each node plant under its own inputs
with feedback); sample statistics over the true draws are named so. With feedback the
constrained loops control the B true plants only. A violation rate is max over t_1..t_K and
rows j of the fraction of the B true plants with C_j z_b(t_k) > b_j (:func:`violation_rates`),
its interval the Clopper–Pearson 95 % interval of that count (:func:`binomial_interval`).

The formulas come first; :func:`experiment_metrics` documents every key of an
:class:`~pinnpce.smpc.experiments.experiment.Experiment` and :func:`delta_sweep_table` the
δ-sweep arrays the artifact stores.

The keys (:func:`experiment_metrics`)
-------------------------------------

``<case>.smpc.*`` (the main loop; its tracking keys: see :func:`tracking_summary`):
``solve_ms_median``/``solve_ms_max`` (the
controller's solve, over every update of every plant), ``update_ms_median``/
``update_ms_max`` (the whole update: measurement, Bayesian update, re-projection,
estimate, solve), ``control_min``/``control_max`` (over every plant), ``n_updates``
(per plant), ``n_plants``, ``noise_std`` (σ_y), ``model_error_std`` (σ_m),
``n_fallback`` (failed solves over every loop), ``n_softened`` (updates over every loop
whose chance rows no input met: the soft exact-penalty QP's plan, status ``softened``),
``n_nan_measurements`` (measurements with a non-finite value, every loop: the previous
estimate was kept), ``n_updates_route_<route>`` (the updates of every loop of the
experiment that each solver route took: :data:`~pinnpce.smpc.control.controller.
UPDATE_ROUTES` and ``other``), ``loop_seconds_median`` (wall time of one plant's whole
closed loop, plant steps included, median over the main loop's plants: the paper's "MPC
simulation time"); NS also
``rmse_uncontrolled``, ``tracking_error_uncontrolled`` (the plant at the nodes without
input) and ``tracking_reduction_pct`` = 100 (1 − tracking_error/uncontrolled);
Burgers/KdV with the open-loop optimum ``open_loop_rel_l2_<t>`` (the node plants driven
by the best open-loop sequence on the PINN-PCE model: the bound of this actuator set
without feedback), ``open_loop_rel_l2_max`` and ``tracking_rel_l2_vs_best`` =
tracking_rel_l2_max / open_loop_rel_l2_max. With a chance constraint
``violation_rate`` (tightened at ``smpc.chance.delta``), ``violation_rate_untightened``,
``violation_rate_eps0`` (ε_P = 0), their ``_pooled``/``_any`` forms, ``delta``,
``epsilon_p`` (max over rows of ε_{P,j}), ``epsilon_p_row<j>``, and with a δ sweep
``delta_sweep_max_excess`` = max over δ of (violation_rate(δ) − δ);
``tracking_error_sample_unconstrained`` (:func:`sample_tracking_error` of the main loop's
B true plants) and, per constrained loop, ``tracking_error_sample[_untightened, _eps0]``
(no suffix: the tightened loop): the same of that loop, so the price of the constraint
and of its tightening in tracking is read on the same plants.

The δ-sweep family (under ``smpc_learning`` with learning, else ``smpc``), per δ
(suffix :func:`delta_tag`, e.g. ``d0p05``): ``violation_rate_<d>``,
``violation_ci_low_<d>``/``violation_ci_high_<d>`` (Clopper–Pearson 95 % over the B
plants), ``violations_<d>`` (the count at the worst step and row), ``epsilon_p_<d>`` (max
over rows of the ε_{P,j} the loop was built with: ``conformal``'s depends on δ),
``delta_xi_<d>`` (the level of its back-off: δ, or δ_ξ = (1 − f) δ for ``conformal``),
``tracking_error_<d>`` (:func:`sample_tracking_error` of its B plants), and for δ ≥ 0.05
``rate_over_delta_<d>`` and ``epsilon_share_<d>``, ``quantile_share_<d>``,
``noise_share_<d>`` (:func:`backoff_shares`).

``<case>.smpc_learning.*`` (with learning): ``posterior_std_mean``/``_max`` (the
posterior std of ξ after the last update, mean/max over the B true plants),
``prior_std``, ``posterior_std_ratio_max`` = posterior_std_max / prior_std,
``posterior_abs_error_mean`` (mean over the true plants of |E[ξ | y] − ξ_b|),
``posterior_coverage_2sigma`` (fraction of true plants with |E[ξ | y] − ξ_b| ≤ 2 std),
``tracking_error`` and ``tracking_error_no_learning`` (``tracking_error`` of
:func:`tracking_summary` for the learning loop and for the same loop without learning),
``tracking_error_ratio`` (learning / no learning), Burgers/KdV ``tracking_rel_l2_max``
and ``_no_learning``, NS ``rmse_controlled`` and ``_no_learning``;
``n_posterior_fallbacks`` (updates whose posterior fell back to the previous one, every
learning loop), ``n_nan_measurements`` (every loop); ``update_ms_median``/``_max`` (the
main loop's whole update, including the Bayesian update), ``bayes_ms_median``/``_max``
(the Bayesian update itself), ``update_ms_median_no_learning``. With M > 1 uncertain
parameters these pool the M parameters, and ``<case>.smpc.xi_<k>_*`` give each one
(:func:`~pinnpce.smpc.estimation.xi_posterior_nd.parameter_metrics`: posterior std,
coverage, ``identified``, and the joint against the marginal rule).

Without feedback (``smpc.feedback: none``, the paper-verification loop; one loop drives
every plant): no measurement, learning, sample-tracking or δ-family keys and no
``update_ms_*``, ``n_plants``, ``noise_std``, ``model_error_std``,
``n_nan_measurements``; instead ``closed_loop_cost``, ``open_loop_cost`` and
``cost_ratio`` (closed/open, both the whole-run cost of
:func:`~pinnpce.smpc.loops.open_loop.closed_loop_cost` on the PINN-PCE model),
``closed_loop_seconds`` (the loop's wall time), ``n_fallback_<label>`` per constrained
loop, ``n_fallback_delta_sweep`` (the sweep's own loops) and, NS, ``rmse_controlled_predicted``
(:func:`amplitude_rmse` of the controller's predicted mean) in place of
``rmse_controlled_sample``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.stats import beta

from pinnpce.pdes.base import AmplitudeMode
from pinnpce.smpc.control.controller import route_counts
from pinnpce.smpc.control.problem import ChanceConstraints
from pinnpce.smpc.estimation.xi_posterior_nd import parameter_metrics
from pinnpce.smpc.estimation.xi_posterior_nd import prior_std as xi_prior_std
from pinnpce.smpc.experiments.plant_batch import CONSTRAINED_SUFFIX
from pinnpce.smpc.loops.loop import POSTERIOR_EVENTS

if TYPE_CHECKING:
    from pinnpce.smpc.experiments.experiment import BatchRun, Experiment

__all__ = [
    "POINTWISE_REFERENCE_FLOOR", "amplitude_rmse", "integrated_expected_error",
    "relative_l2_at", "pointwise_relative_max",
    "mean_squared_error_at", "violation_rates", "binomial_interval", "worst_step_violations",
    "chance_setting_metrics", "experiment_metrics", "delta_sweep_table", "tracking_summary",
    "delta_tag", "backoff_shares", "sample_tracking_error",
]


def amplitude_rmse(mean: np.ndarray, reference: np.ndarray) -> float:
    """√( (1/(K+1)) Σ_{k=0}^{K} (Ā(t_k) − A_ref(t_k))² ): RMSE of a mean amplitude trajectory.

    Args:
        mean: (K + 1,) mean amplitude at t_0..t_K (every control step, both ends included).
        reference: (K + 1,) A_ref(t_k) (eq. NS_Aref).
    """
    err = np.asarray(mean, dtype=np.float64) - np.asarray(reference, dtype=np.float64)
    return float(np.sqrt(np.mean(err**2)))


def integrated_expected_error(states: np.ndarray, weights: np.ndarray, reference: np.ndarray,
                              dt: float) -> tuple[float, np.ndarray]:
    """Δt Σ_{k=0}^{K} E[(A(t_k) − A_ref(t_k))²] (left-and-right-inclusive rectangle sum).

    Args:
        states: (K + 1, N_s) amplitudes at the nodes; weights: (N_s,) ω_j;
        reference: (K + 1,); dt: Δt.

    Returns:
        (the sum, the per-time expected squared error (K + 1,)).
    """
    per_time = ((np.asarray(states) - np.asarray(reference)[:, None]) ** 2) @ np.asarray(weights)
    return float(dt * np.sum(per_time)), per_time


def relative_l2_at(mean: np.ndarray, reference: np.ndarray) -> float:
    """‖ū − u_ref‖₂ / ‖u_ref‖₂ over the x grid at one time (discrete 2-norms).

    ``mean`` ū, ``reference`` u_ref: (nx,).
    """
    return float(np.linalg.norm(mean - reference) / np.linalg.norm(reference))


#: The points :func:`pointwise_relative_max` reads: |u_ref(x)| at least this fraction of
#: max_x |u_ref| at that time (10 %), so zero crossings of the reference are left out.
POINTWISE_REFERENCE_FLOOR = 0.1


def pointwise_relative_max(mean: np.ndarray, reference: np.ndarray,
                           floor: float = POINTWISE_REFERENCE_FLOOR) -> float:
    """max over X_f of |(ū(x) − u_ref(x))/ū(x)| at one time: the paper's pointwise relative
    error |(u − u_ref)/u| of the controlled mean, on the grid points
    X_f = {x : |u_ref(x)| ≥ ``floor`` · max_x |u_ref|} (default
    :data:`POINTWISE_REFERENCE_FLOOR` = 0.1).

    Over every x the paper's ratio is unbounded where ū crosses zero, which it does near each
    zero crossing of a tracked reference (there the ratio is orders of magnitude above its
    value elsewhere and says nothing about the tracking); X_f leaves those points out, so the
    value says how close ū is to u_ref where u_ref is not small. NaN where no point of X_f
    has ū ≠ 0 (a zero reference, say).

    ``mean`` ū, ``reference`` u_ref: (nx,) on the same x grid.
    """
    mean = np.asarray(mean, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    kept = (np.abs(reference) >= floor * np.max(np.abs(reference), initial=0.0)) & (mean != 0)
    kept &= np.abs(reference) > 0
    if not np.any(kept):
        return float("nan")
    return float(np.max(np.abs((mean[kept] - reference[kept]) / mean[kept])))


def mean_squared_error_at(mean: np.ndarray, reference: np.ndarray) -> float:
    """(1/nx) Σ_x (ū(x) − u_ref(x))² at one time: the spatially averaged squared tracking error.

    ``mean`` ū, ``reference`` u_ref: (nx,).
    """
    return float(np.mean((mean - reference) ** 2))


def violation_rates(rows: np.ndarray, bounds: np.ndarray, samples: np.ndarray
                    ) -> dict[str, float]:
    """Empirical violations of C_j z_k ≤ b_j over true-ξ closed-loop trajectories.

    Args:
        rows: (q, n) C; bounds: (q,) b; samples: (K, B, n) plant states at t_1..t_K
            of the B true draws.

    Returns:
        ``max_step``: max over steps k and rows j of the fraction of draws with
        C_j z_k > b_j (what each chance constraint P[C_j z_k ≤ b_j] ≥ 1 − δ bounds by δ);
        ``pooled``: the fraction over all (draw, step, row) triples;
        ``any``: the fraction of draws violating some row at some step (joint; not bounded by δ).
    """
    values = np.einsum("qn,kbn->kbq", np.atleast_2d(rows), samples)
    violated = values > np.asarray(bounds)[None, None, :]
    return {
        "max_step": float(violated.mean(axis=1).max()),
        "pooled": float(violated.mean()),
        "any": float(violated.any(axis=(0, 2)).mean()),
    }


def worst_step_violations(rows: np.ndarray, bounds: np.ndarray, samples: np.ndarray) -> int:
    """max over steps k and rows j of the number of draws with C_j z_k > b_j.

    Args: as :func:`violation_rates` (``rows (q, n)``, ``bounds (q,)``,
    ``samples (K, B, n)``). The ``max_step`` rate of
    :func:`violation_rates` is this count over B.
    """
    values = np.einsum("qn,kbn->kbq", np.atleast_2d(rows), samples)
    violated = values > np.asarray(bounds)[None, None, :]
    return int(violated.sum(axis=1).max())


def binomial_interval(successes: int, trials: int, level: float = 0.95) -> tuple[float, float]:
    """Clopper–Pearson (exact) two-sided interval of a binomial proportion.

    [B(α/2; k, n − k + 1), B(1 − α/2; k + 1, n − k)] with B(p; a, b) the Beta quantile and
    α = 1 − ``level`` (0 and 1 at k = 0 and k = n). For a violation rate: k the violating
    draws out of the n = B independent true-ξ plants at the worst step and row (the rate
    is a maximum over steps and rows, so the interval is that step's, not a joint one).
    """
    k, n = int(successes), int(trials)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"binomial_interval: need 0 <= successes <= trials, trials >= 1; got "
                         f"{successes}, {trials}")
    alpha = 1.0 - float(level)
    low = 0.0 if k == 0 else float(beta.ppf(alpha / 2, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - alpha / 2, k + 1, n - k))
    return low, high


def chance_setting_metrics(constraints: ChanceConstraints) -> dict[str, float]:
    """The chance constraint's settings as metrics: ``delta`` (max over rows of δ_j),
    ``epsilon_p`` (max over rows of ε_{P,j}) and ``epsilon_p_row<j>`` (each row's ε_{P,j}, in
    state units) of a :class:`~pinnpce.smpc.control.problem.ChanceConstraints`."""
    eps = constraints.epsilon_rows()
    return {"delta": float(np.max(constraints.delta)), "epsilon_p": float(eps.max()),
            **{f"epsilon_p_row{j}": float(value) for j, value in enumerate(eps)}}


#: δ at or above which rate/δ and the back-off shares are reported
RATIO_MIN_DELTA = 0.05


def delta_tag(delta: float) -> str:
    """``d0p05`` for δ = 0.05: the key suffix of a δ of the sweep."""
    return "d" + f"{float(delta):g}".replace(".", "p")


def _time_tag(tau: float) -> str:
    return f"t{float(tau):g}".replace(".", "p")


def tracking_summary(exp: Experiment, states: np.ndarray) -> dict[str, float]:
    """Tracking metrics of plant states ``(K + 1, B + N_s, n)`` of one batch of loops.

    NS: ``rmse_controlled`` (:func:`~pinnpce.smpc.experiments.metrics.amplitude_rmse` of
    E[A](t_k) over t_0..t_K), ``rmse_controlled_sample`` (the same of the mean over the B true
    plants),
    ``tracking_error`` (:func:`~pinnpce.smpc.experiments.metrics.integrated_expected_error`: Δt Σ_k
    E[(A − A_ref)²](t_k)). Burgers/KdV at each report time τ (suffix ``t<τ>``):
    ``tracking_rel_l2_<t>`` (‖E[u] − u_ref‖₂/‖u_ref‖₂ over the x grid),
    ``tracking_rel_pointwise_<t>``
    (:func:`~pinnpce.smpc.experiments.metrics.pointwise_relative_max`: max of
    |(E[u] − u_ref)/E[u]| where |u_ref| ≥ 0.1 max|u_ref|), ``tracking_mse_<t>``
    ((1/nx) Σ_x (E[u] − u_ref)²), and ``tracking_rel_l2_max``, ``tracking_rel_error_max``
    (max over τ), ``tracking_error`` (mean of the ``tracking_mse`` values).
    """
    ref = exp.reference_series()
    out: dict[str, float] = {}
    if isinstance(exp.case, AmplitudeMode):
        mean = exp.quadrature_mean(states)[:, 0]
        sample = exp.true_states(states).mean(axis=1)[:, 0]
        out["rmse_controlled"] = amplitude_rmse(mean, ref[:, 0])
        out["rmse_controlled_sample"] = amplitude_rmse(sample, ref[:, 0])
        out["tracking_error"] = integrated_expected_error(
            exp.node_states(states)[..., 0], exp.weights, ref[:, 0], exp.setup.dt)[0]
        return out
    mean = exp.quadrature_mean(states)
    rel_l2, rel_pt, mse = [], [], []
    for tau in exp.setup.settings.report_times or ():
        k = int(round(float(tau) / exp.setup.dt))
        if k > exp.setup.n_steps:
            continue
        tag = _time_tag(tau)
        rel_l2.append(relative_l2_at(mean[k], ref[k]))
        rel_pt.append(pointwise_relative_max(mean[k], ref[k]))
        mse.append(mean_squared_error_at(mean[k], ref[k]))
        out[f"tracking_rel_l2_{tag}"] = rel_l2[-1]
        out[f"tracking_rel_pointwise_{tag}"] = rel_pt[-1]
        out[f"tracking_mse_{tag}"] = mse[-1]
    if rel_l2:
        out.update(tracking_rel_l2_max=max(rel_l2), tracking_rel_error_max=max(rel_pt),
                   tracking_error=float(np.mean(mse)))
    return out


def sample_tracking_error(exp: Experiment, states: np.ndarray) -> float:
    """``tracking_error`` of :func:`tracking_summary` with E replaced by the sample mean over
    the B true plants ``states (K + 1, B, n)`` (the constrained loops control those only).

    NS: Δt Σ_k (1/B) Σ_b (A_b(t_k) − A_ref(t_k))²; Burgers/KdV: the mean over the report
    times τ of (1/nx) Σ_x (ū(τ, x) − u_ref(τ, x))², ū the mean over the B plants (NaN
    without report times).
    """
    ref = exp.reference_series()
    x = np.asarray(states, dtype=np.float64)
    if isinstance(exp.case, AmplitudeMode):
        weights = np.full(x.shape[1], 1.0 / x.shape[1])
        return integrated_expected_error(x[..., 0], weights, ref[:, 0], exp.setup.dt)[0]
    mean = x.mean(axis=1)
    mse = [mean_squared_error_at(mean[k], ref[k])
           for k in (int(round(float(tau) / exp.setup.dt))
                     for tau in exp.setup.settings.report_times or ())
           if k <= exp.setup.n_steps]
    return float(np.mean(mse)) if mse else float("nan")


def backoff_shares(exp: Experiment, run: BatchRun) -> dict[str, float]:
    """Shares of the tightening's three terms in one constrained batch of loops.

    Over every true plant b, update u and row j, with m_buj the back-off of the solved plan
    averaged over its horizon steps (``backoff_mean``: the quantile term, κσ or the ``pce``
    quantile), e_buj = ‖C_j‖ ε_{P,j} of that update (``backoff_epsilon``: the run's own ε_P,
    with a conformal time profile its max over the update's horizon) and n_buj the
    estimate-noise term (``backoff_noise``):
    ``epsilon_share`` = Σ e / Σ (max(m, 0) + e + n), ``quantile_share`` = Σ max(m, 0) / (same),
    ``noise_share`` = Σ n / (same) (they sum to 1; 0/0 = NaN without tightening).
    """
    margin = np.maximum(run.stacked("backoff_mean"), 0.0)             # (B, U, q)
    noise = run.stacked("backoff_noise")
    if all(loop.backoff_epsilon is not None for loop in run.loops):
        eps = run.stacked("backoff_epsilon")                          # what each update used
    else:
        constraints = exp.setup.constraints if run.constraints is None else run.constraints
        eps = np.broadcast_to(constraints.with_tightening(True).error_margin(), margin.shape)
    total = float(np.sum(margin) + np.sum(eps) + np.sum(noise))
    if not total > 0:
        return {"epsilon_share": float("nan"), "quantile_share": float("nan"),
                "noise_share": float("nan")}
    return {"epsilon_share": float(np.sum(eps)) / total,
            "quantile_share": float(np.sum(margin)) / total,
            "noise_share": float(np.sum(noise)) / total}


def _rates(exp: Experiment, run: BatchRun) -> dict[str, float]:
    """Violation rates, their count and interval over the true plants of ``run``."""
    constraints = exp.setup.constraints
    samples = exp.true_states(run.states())[1:]                       # (K, B, n)
    rates = violation_rates(constraints.rows, constraints.bounds, samples)
    count = worst_step_violations(constraints.rows, constraints.bounds, samples)
    low, high = binomial_interval(count, samples.shape[1])
    return {"rate": rates["max_step"], "pooled": rates["pooled"], "any": rates["any"],
            "ci_low": low, "ci_high": high, "count": float(count)}


def delta_sweep_table(exp: Experiment) -> dict[str, np.ndarray]:
    """The δ sweep as arrays over the sorted δ (n_δ,): ``deltas``, ``violation_rate``,
    ``violation_ci_low``/``violation_ci_high`` (Clopper–Pearson 95 %), ``violation_rate_pooled``,
    ``violation_rate_untightened`` (the nominal loop, δ-independent, repeated),
    ``epsilon_share``/``quantile_share``/``noise_share`` (:func:`backoff_shares`),
    ``delta_sweep_solve_ms_median`` (median solve time over every update of every plant)
    and ``delta_sweep_n_fallback``. Without feedback neither the intervals nor the shares
    (the loops record no back-off terms)."""
    deltas = np.array(sorted(exp.delta_sweep), dtype=np.float64)
    rows = [_rates(exp, exp.delta_sweep[d]) for d in deltas]
    shares = [backoff_shares(exp, exp.delta_sweep[d]) for d in deltas]
    nominal = _rates(exp, exp.constrained["untightened"])["rate"]
    table = {
        "deltas": deltas,
        "violation_rate": np.array([r["rate"] for r in rows]),
        "violation_ci_low": np.array([r["ci_low"] for r in rows]),
        "violation_ci_high": np.array([r["ci_high"] for r in rows]),
        "violation_rate_pooled": np.array([r["pooled"] for r in rows]),
        "violation_rate_untightened": np.full(deltas.size, nominal),
        "epsilon_share": np.array([s["epsilon_share"] for s in shares]),
        "quantile_share": np.array([s["quantile_share"] for s in shares]),
        "noise_share": np.array([s["noise_share"] for s in shares]),
        "delta_sweep_solve_ms_median": np.array(
            [1e3 * float(np.median(exp.delta_sweep[d].stacked("solve_seconds"))) for d in deltas]),
        "delta_sweep_n_fallback": np.array([exp.delta_sweep[d].n_fallback() for d in deltas],
                                           dtype=np.int64),
    }
    if exp.verification:
        for key in ("violation_ci_low", "violation_ci_high", "epsilon_share", "quantile_share",
                    "noise_share"):
            del table[key]
    return table


def _all_runs(exp: Experiment) -> list[BatchRun]:
    runs = [exp.main, *exp.constrained.values()]
    runs += [r for r in exp.delta_sweep.values() if all(r is not c for c in runs)]
    if exp.no_learning is not None:
        runs.append(exp.no_learning)
    return runs


def experiment_metrics(exp: Experiment) -> dict[str, float]:
    """Flat ``<case>.smpc.*`` and ``<case>.smpc_learning.*`` metrics of the experiment (every
    key: the module docstring, "The keys").
    """
    name = exp.case.name
    runs = _all_runs(exp)
    out = _main_loop_metrics(exp, runs)
    out.update(tracking_summary(exp, exp.main.states()))
    if exp.verification:
        out.update(_verification_metrics(exp, out))
    else:
        out["tracking_error_sample_unconstrained"] = sample_tracking_error(
            exp, exp.true_states(exp.main.states()))
    out.update(_baseline_comparison(exp, out))
    sweep: dict[str, float] = {}
    if exp.setup.constraints is not None and exp.constrained:
        out.update(_constrained_metrics(exp))
        if exp.delta_sweep:
            table = delta_sweep_table(exp)
            out["delta_sweep_max_excess"] = float(np.max(table["violation_rate"]
                                                         - table["deltas"]))
            sweep = {} if exp.verification else _delta_sweep_metrics(exp, table)
    metrics = {f"{name}.smpc.{key}": float(value) for key, value in out.items()}
    if not exp.learning:
        metrics.update({f"{name}.smpc.{key}": float(v) for key, v in sweep.items()})
        return metrics
    learning = dict(sweep)
    if exp.xi_true.ndim > 1:  # M > 1: per parameter, <case>.smpc.xi_<k>_* (xi_posterior_nd)
        final = [loop.final_posterior for loop in exp.main.loops[: exp.n_true]]
        metrics.update({f"{name}.smpc.{key}": float(v)
                        for key, v in parameter_metrics(final, exp.xi_true).items()})
    learning.update(_learning_metrics(exp, runs))
    metrics.update({f"{name}.smpc_learning.{key}": float(v) for key, v in learning.items()})
    return metrics


def _main_loop_metrics(exp: Experiment, runs: list[BatchRun]) -> dict[str, float]:
    """The timing, input range, size, noise, fallback and solver-route keys of ``smpc``
    (the main loop's, fallbacks and routes over every loop of ``runs``)."""
    main = exp.main
    solve = main.stacked("solve_seconds")
    inputs = main.inputs()
    out: dict[str, float] = {
        "solve_ms_median": 1e3 * float(np.median(solve)),
        "solve_ms_max": 1e3 * float(np.max(solve)),
        "control_min": float(inputs.min()),
        "control_max": float(inputs.max()),
        "n_updates": float(solve.shape[1]),
        "n_fallback": float(sum(r.n_fallback() for r in runs)),
        "n_fallback_controlled": float(main.n_fallback()),
        "n_softened": float(sum(r.n_softened() for r in runs)),
        "loop_seconds_median": float(np.median([loop.wall_seconds for loop in main.loops])),
    }
    if exp.measurement is not None:
        update = main.stacked("update_seconds")
        out.update({
            "update_ms_median": 1e3 * float(np.median(update)),
            "update_ms_max": 1e3 * float(np.max(update)),
            "n_plants": float(update.shape[0]),
            "noise_std": exp.measurement.noise_std,
            "model_error_std": exp.measurement.model_error_std,
            "n_nan_measurements": float(sum(int(r.stacked("nan_measurement").sum())
                                            for r in runs)),
        })
    routes = (route for r in runs for loop in r.loops for route in loop.routes)
    out.update({f"n_updates_route_{route}": float(count)
                for route, count in route_counts(routes).items()})
    return out


def _verification_metrics(exp: Experiment, tracking: dict[str, float]) -> dict[str, float]:
    """The keys of the loop without feedback (:func:`experiment_metrics`): the whole-run
    costs, the loop's wall time, the fallbacks per constrained loop and of the δ sweep's own
    loops, NS the controller's predicted-mean RMSE (``tracking``'s sample RMSE is dropped)."""
    loop = exp.main.loops[0]
    out: dict[str, float] = {"closed_loop_cost": exp.closed_loop_cost,
                             "closed_loop_seconds": loop.wall_seconds}
    if np.isfinite(exp.open_loop_cost):
        out["open_loop_cost"] = exp.open_loop_cost
        out["cost_ratio"] = exp.closed_loop_cost / exp.open_loop_cost
    if isinstance(exp.case, AmplitudeMode):
        tracking.pop("rmse_controlled_sample", None)
        out["rmse_controlled_predicted"] = amplitude_rmse(loop.predicted_mean[:, 0],
                                                          exp.reference_series()[:, 0])
    for label, run in exp.constrained.items():
        out[f"n_fallback_{label}"] = float(run.n_fallback())
    if exp.delta_sweep:
        own = [r for r in exp.delta_sweep.values()
               if all(r is not c for c in exp.constrained.values())]
        out["n_fallback_delta_sweep"] = float(sum(r.n_fallback() for r in own))
    return out


def _baseline_comparison(exp: Experiment,
                         tracking: dict[str, float]) -> dict[str, float]:
    """The main loop against its baselines, from its ``tracking`` keys
    (:func:`tracking_summary`): NS against the uncontrolled node plants
    (``rmse_uncontrolled``, ``tracking_error_uncontrolled``, ``tracking_reduction_pct``),
    Burgers/KdV against the open-loop optimum (``open_loop_rel_l2_<t>``,
    ``open_loop_rel_l2_max``, ``tracking_rel_l2_vs_best``)."""
    out: dict[str, float] = {}
    ref = exp.reference_series()
    if isinstance(exp.case, AmplitudeMode):
        err_u, _ = integrated_expected_error(exp.node_states(exp.uncontrolled_states)[..., 0],
                                             exp.weights, ref[:, 0], exp.setup.dt)
        out["rmse_uncontrolled"] = amplitude_rmse(
            exp.quadrature_mean(exp.uncontrolled_states)[:, 0], ref[:, 0])
        out["tracking_error_uncontrolled"] = err_u
        out["tracking_reduction_pct"] = 100.0 * (1.0 - tracking["tracking_error"] / err_u)
    elif exp.open_loop_states is not None:
        best = tracking_summary(exp, exp.open_loop_states)
        for key, value in best.items():
            if key.startswith("tracking_rel_l2_t"):
                out["open_loop_rel_l2_" + key.removeprefix("tracking_rel_l2_")] = value
        if "tracking_rel_l2_max" in best and "tracking_rel_l2_max" in tracking:
            out["open_loop_rel_l2_max"] = best["tracking_rel_l2_max"]
            out["tracking_rel_l2_vs_best"] = tracking["tracking_rel_l2_max"] / best[
                "tracking_rel_l2_max"]
    return out


def _constrained_metrics(exp: Experiment) -> dict[str, float]:
    """The chance setting and, per constrained loop (suffix
    :data:`~pinnpce.smpc.experiments.plant_batch.CONSTRAINED_SUFFIX`), its violation rates,
    sample tracking error and median solve time."""
    out = chance_setting_metrics(exp.setup.constraints)
    for label, run in exp.constrained.items():
        rates = _rates(exp, run)
        suffix = CONSTRAINED_SUFFIX[label]
        out[f"violation_rate{suffix}"] = rates["rate"]
        out[f"violation_rate_pooled{suffix}"] = rates["pooled"]
        out[f"violation_rate_any{suffix}"] = rates["any"]
        if not exp.verification:
            out[f"tracking_error_sample{suffix}"] = sample_tracking_error(exp, run.states())
        out[f"constrained_solve_ms_median{suffix}"] = 1e3 * float(
            np.median(run.stacked("solve_seconds")))
    return out


def _delta_sweep_metrics(exp: Experiment,
                         table: dict[str, np.ndarray]) -> dict[str, float]:
    """The per-δ keys of the δ-sweep family (suffix :func:`delta_tag`) from the arrays of
    :func:`delta_sweep_table` ``table`` (each ``(n_δ,)``)."""
    sweep: dict[str, float] = {}
    for i, delta in enumerate(table["deltas"]):
        tag = delta_tag(delta)
        run = exp.delta_sweep[delta]
        sweep[f"violation_rate_{tag}"] = table["violation_rate"][i]
        sweep[f"violation_ci_low_{tag}"] = table["violation_ci_low"][i]
        sweep[f"violation_ci_high_{tag}"] = table["violation_ci_high"][i]
        sweep[f"violations_{tag}"] = _rates(exp, run)["count"]
        if run.constraints is not None:
            sweep[f"epsilon_p_{tag}"] = float(run.constraints.epsilon_rows().max())
            sweep[f"delta_xi_{tag}"] = float(run.constraints.delta_rows.max())
        sweep[f"tracking_error_{tag}"] = sample_tracking_error(exp, run.states())
        if delta >= RATIO_MIN_DELTA - 1e-12:
            sweep[f"rate_over_delta_{tag}"] = table["violation_rate"][i] / delta
            for share in ("epsilon_share", "quantile_share", "noise_share"):
                sweep[f"{share}_{tag}"] = table[share][i]
    return sweep


def _learning_metrics(exp: Experiment, runs: list[BatchRun]) -> dict[str, float]:
    """The posterior, tracking comparison, fallback and timing keys of ``smpc_learning``."""
    main = exp.main
    b = exp.n_true
    std = main.stacked("posterior_std")[:b, -1]
    mean = main.stacked("posterior_mean")[:b, -1]
    if exp.xi_true.ndim > 1:  # M > 1: the per-parameter keys are <case>.smpc.xi_<k>_*
        prior_std = float(np.max(xi_prior_std(exp.measurement.posterior.priors)))
    else:
        prior_std = float(exp.measurement.posterior.prior_family.recurrence_coefficients(2)[1][1]
                          ** 0.5)
    error = np.abs(mean - exp.xi_true)
    out = {
        "posterior_std_mean": float(np.mean(std)),
        "posterior_std_max": float(np.max(std)),
        "prior_std": prior_std,
        "posterior_std_ratio_max": float(np.max(std)) / prior_std,
        "posterior_abs_error_mean": float(np.mean(error)),
        "posterior_coverage_2sigma": float(np.mean(error <= 2.0 * std)),
        "n_posterior_fallbacks": float(sum(
            int(np.sum(r.stacked("posterior_event") == POSTERIOR_EVENTS["fallback"]))
            for r in runs)),
        "n_nan_measurements": float(sum(int(r.stacked("nan_measurement").sum()) for r in runs)),
        "update_ms_median": 1e3 * float(np.median(main.stacked("update_seconds"))),
        "update_ms_max": 1e3 * float(np.max(main.stacked("update_seconds"))),
        "bayes_ms_median": 1e3 * float(np.median(main.stacked("bayes_seconds"))),
        "bayes_ms_max": 1e3 * float(np.max(main.stacked("bayes_seconds"))),
    }
    with_learning = tracking_summary(exp, main.states())
    out["tracking_error"] = with_learning["tracking_error"]
    if exp.no_learning is not None:
        without = tracking_summary(exp, exp.no_learning.states())
        out["tracking_error_no_learning"] = without["tracking_error"]
        out["tracking_error_ratio"] = with_learning["tracking_error"] / without["tracking_error"]
        out["update_ms_median_no_learning"] = 1e3 * float(np.median(
            exp.no_learning.stacked("update_seconds")))
        for key in ("tracking_rel_l2_max", "rmse_controlled"):
            if key in with_learning:
                out[key] = with_learning[key]
                out[f"{key}_no_learning"] = without[key]
    return out
