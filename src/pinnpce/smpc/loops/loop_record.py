"""What one closed loop records, update by update, and its result (:class:`LoopRun`).

:class:`LoopRecord` is filled by :func:`pinnpce.smpc.loops.loop.run_loop` (the trajectories,
the solver events, the estimate, the posterior and the chance constraint's back-off terms of
every update) and turned into the immutable :class:`LoopRun` at the end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from pinnpce.smpc.control.controller import SolveResult
from pinnpce.smpc.control.problem import ChanceConstraints
from pinnpce.smpc.estimation.xi_posterior import XiPosterior
from pinnpce.smpc.prediction.predictor import PredictedMoments

if TYPE_CHECKING:
    from pinnpce.smpc.loops.loop import UpdateView

__all__ = ["POSTERIOR_EVENTS", "LoopRecord", "LoopRun"]

#: posterior_event codes per update
POSTERIOR_EVENTS = {"updated": 0, "skipped": 1, "fallback": 2, "none": -1}


@dataclass(frozen=True)
class LoopRun:
    """One closed loop over K steps (U updates) of a batch of B plants (B = 1 with feedback).

    Attributes:
        inputs: (K, m) applied inputs v_k on [t_k, t_{k+1}); states: (K + 1, B, n) plant states.
        predicted_mean, predicted_std: (K + 1, n) the controller's corrected prediction
            μ + d (anchored maps, no feedback: μ) and √diag Σ at t_0..t_K.
        update_steps: (U,) k of every update.
        update_seconds, solve_seconds, bayes_seconds: (U,) the update's wall times (measurement
            to solved plan; the solve; the Bayesian update, 0 without learning).
        costs, slack: (U,) J of the plan and its predicted constraint excess.
        statuses: solver status word per update; routes: the code path of each update's
            solve (:attr:`~pinnpce.smpc.control.controller.SolveResult.route`).
        nan_measurement: (U,) True where the measurement had a non-finite value.
        estimate_error: (U,) ‖ẑ − z‖₂/√n of the estimate used (NaN without feedback).
        posterior_mean, posterior_std, posterior_ess: (U,) after each update (NaN: no learning).
        posterior_event: (U,) :data:`POSTERIOR_EVENTS` code of each update.
        backoff_first, backoff_mean: (U, q) the back-off m_j of the solved plan (quantile
            term, without ε_P) at the first predicted step, and its mean over the horizon
            (zeros without feedback).
        backoff_noise: (U, q) the estimate-noise term Φ⁻¹(1 − δ_j) √(C_j Var ẑ C_jᵀ).
        backoff_epsilon: (U, q) the error margin ‖C_j‖ ε_{P,j} the update used.
        wall_seconds: the whole loop; final_posterior: p(ξ | y) at the end (None: no learning).
    """

    inputs: np.ndarray
    states: np.ndarray
    predicted_mean: np.ndarray
    predicted_std: np.ndarray
    update_steps: np.ndarray
    update_seconds: np.ndarray
    solve_seconds: np.ndarray
    bayes_seconds: np.ndarray
    costs: np.ndarray
    slack: np.ndarray
    statuses: list[str]
    nan_measurement: np.ndarray
    estimate_error: np.ndarray
    posterior_mean: np.ndarray
    posterior_std: np.ndarray
    posterior_ess: np.ndarray
    posterior_event: np.ndarray
    backoff_first: np.ndarray
    backoff_mean: np.ndarray
    backoff_noise: np.ndarray
    backoff_epsilon: np.ndarray
    wall_seconds: float = 0.0
    final_posterior: XiPosterior | None = field(default=None, repr=False)
    routes: list[str] = field(default_factory=list)

    def n_fallback(self) -> int:
        """Updates whose solve failed (status ``"fallback"``)."""
        return sum(status == "fallback" for status in self.statuses)

    def n_softened(self) -> int:
        """Updates whose plan is the soft (exact-penalty) QP's: no input met the chance rows
        (status ``"softened"``)."""
        return sum(status == "softened" for status in self.statuses)


def _event_code(event: str) -> int:
    for name in ("updated", "skipped", "fallback"):
        if event.startswith(name):
            return POSTERIOR_EVENTS[name]
    return POSTERIOR_EVENTS["none"]


_PER_UPDATE = ("update_steps", "update_seconds", "solve_seconds", "bayes_seconds", "costs",
               "slack", "statuses", "routes", "nan", "est_err", "post_mean", "post_std",
               "post_ess", "post_event", "back_first", "back_mean", "back_noise", "back_eps")


class LoopRecord:
    """The trajectories and per-update records of one running loop (one list per quantity).

    ``z0`` (B, n) the plant states at t_0, ``now`` the controller's moments at t_0,
    ``constraints`` the problem's (None: no back-off records), ``measured`` whether the loop
    has feedback (estimate errors and back-off terms are recorded).
    """

    def __init__(self, n_steps: int, m: int, z0: np.ndarray, now: PredictedMoments,
                 constraints: ChanceConstraints | None, measured: bool) -> None:
        self.start = time.perf_counter()
        self.inputs = np.zeros((n_steps, m))
        self.states = [z0.copy()]
        self.means, self.stds = [now.mean[0].copy()], [np.sqrt(now.variance()[0])]
        self.rows = None if constraints is None else np.atleast_2d(constraints.rows)
        self.measured = measured
        self.rec: dict[str, list] = {key: [] for key in _PER_UPDATE}

    def last_state(self) -> np.ndarray:
        """(n,) the state of the one plant now."""
        return self.states[-1][0]

    def solved(self, view: UpdateView, result: SolveResult, seconds: float,
               constraints: ChanceConstraints | None, noise_margin: np.ndarray) -> None:
        """Record one update's solve (and, with feedback and constraints, its back-off terms)."""
        rec = self.rec
        for key, value in (("update_seconds", seconds), ("solve_seconds", result.solve_seconds),
                           ("bayes_seconds", view.bayes_seconds), ("costs", result.cost),
                           ("slack", result.slack_max), ("statuses", result.status),
                           ("routes", result.route), ("nan", not view.finite)):
            rec[key].append(value)
        if self.measured and self.rows is not None and constraints is not None:
            planned = view.predictor.predict(result.v)
            back = constraints.backoff(planned.deviations @ self.rows.T)
            rec["back_first"].append(back.margin[0])
            rec["back_mean"].append(back.margin.mean(axis=0))
            rec["back_noise"].append(noise_margin)
            rec["back_eps"].append(constraints.error_margin())

    def predicted(self, applied: PredictedMoments, offset: np.ndarray | None) -> None:
        """Record the controller's moments at the applied steps (μ + d, √diag Σ)."""
        self.means.extend(applied.mean if offset is None else applied.mean + offset)
        self.stds.extend(np.sqrt(applied.variance()))

    def applied(self, k: int, apply: np.ndarray, states: np.ndarray, view: UpdateView) -> None:
        """Record the inputs ``apply`` (r, m) applied from step k, the plant states (r, B, n)
        after them, and the estimate and posterior of the update."""
        rec = self.rec
        measured_state = self.states[-1]
        self.states.extend(states)
        self.inputs[k : k + len(apply)] = apply
        rec["update_steps"].append(k)
        error = np.nan
        if self.measured:
            error = float(np.linalg.norm(view.estimate - measured_state[0])
                          / np.sqrt(measured_state.shape[1]))
        rec["est_err"].append(error)
        post = view.posterior
        rec["post_mean"].append(np.nan if post is None else post.mean)
        rec["post_std"].append(np.nan if post is None else post.std)
        rec["post_ess"].append(np.nan if post is None else post.ess)
        rec["post_event"].append(POSTERIOR_EVENTS["none"] if post is None
                                 else _event_code(post.last_event))

    def _array(self, key: str, width: int | None = None) -> np.ndarray:
        values = self.rec[key]
        if width is not None and not values:
            return np.zeros((len(self.rec["update_steps"]), width))
        return np.asarray(values, dtype=np.float64)

    def result(self, posterior: XiPosterior | None) -> LoopRun:
        """The :class:`LoopRun` of what was recorded (wall time since creation)."""
        q = 0 if self.rows is None else self.rows.shape[0]
        a, rec = self._array, self.rec
        return LoopRun(
            inputs=self.inputs, states=np.asarray(self.states),
            predicted_mean=np.asarray(self.means), predicted_std=np.asarray(self.stds),
            update_steps=np.asarray(rec["update_steps"]), update_seconds=a("update_seconds"),
            solve_seconds=a("solve_seconds"), bayes_seconds=a("bayes_seconds"),
            costs=a("costs"), slack=a("slack"), statuses=list(rec["statuses"]),
            nan_measurement=np.asarray(rec["nan"], dtype=bool), estimate_error=a("est_err"),
            posterior_mean=a("post_mean"), posterior_std=a("post_std"),
            posterior_ess=a("post_ess"),
            posterior_event=np.asarray(rec["post_event"], dtype=np.int64),
            backoff_first=a("back_first", q), backoff_mean=a("back_mean", q),
            backoff_noise=a("back_noise", q), backoff_epsilon=a("back_eps", q),
            wall_seconds=time.perf_counter() - self.start, final_posterior=posterior,
            routes=list(rec["routes"]))
