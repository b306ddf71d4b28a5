"""Closed-loop metrics, each with the exact grid, norm and time points it uses.

Notation: the closed loop runs K control steps of Δt; t_k = kΔt, k = 0..K.
The plant is simulated at the N_s Gauss nodes ξ^(j) (weights ω_j summing to
1) and at B true draws ξ_b. "E" below is the Gauss quadrature over the plant
at the nodes, E[f] = Σ_j ω_j f(ξ^(j)) (the expectation the PCE of the plant
response would give); sample statistics over the true draws are named so.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.stats import beta

__all__ = [
    "POINTWISE_REFERENCE_FLOOR", "amplitude_rmse", "integrated_expected_error",
    "relative_l2_at", "pointwise_relative_max",
    "mean_squared_error_at", "violation_rates", "binomial_interval", "worst_step_violations",
    "chance_setting_metrics",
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


def chance_setting_metrics(constraints: Any) -> dict[str, float]:
    """The chance constraint's settings as metrics: ``delta`` (max over rows of δ_j),
    ``epsilon_p`` (max over rows of ε_{P,j}) and ``epsilon_p_row<j>`` (each row's ε_{P,j}, in
    state units) of a :class:`~pinnpce.smpc.control.problem.ChanceConstraints`."""
    eps = constraints.epsilon_rows()
    return {"delta": float(np.max(constraints.delta)), "epsilon_p": float(eps.max()),
            **{f"epsilon_p_row{j}": float(value) for j, value in enumerate(eps)}}
