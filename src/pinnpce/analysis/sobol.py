"""Sobol indices of the field over time for M > 1: from the PCE, and by pick-freeze Monte Carlo.

The quantity is the *space-aggregated* (generalized, Gamboa et al. 2014) Sobol index of the
field w(·, t; ξ) at each report time t: with the partial variances V_i(x, t) of the
first-order effect of ξ_i and V_{T,i}(x, t) of all terms containing ξ_i,

    S_i(t) = Σ_c ∫_Ω V_i(x, t) dx / Σ_c ∫_Ω V(x, t) dx,   S_{T,i}(t) likewise with V_{T,i},

summed over the compared components c (the periodic trapezoid weights in space are uniform,
so they cancel). It is the share of ∫_Ω Var w dx, the expected squared L²(Ω) deviation of the
field from its mean, that ξ_i explains alone (first) or with its interactions (total).

* From the PCE (Sudret 2008, eq. for the Sobol indices of :meth:`PolynomialChaos.sobol`):
  V_i = Σ_{α ∈ A_i} c_α², A_i the α whose only non-zero entry is α_i, V_{T,i} = Σ_{α_i > 0}
  c_α², V = Σ_{α ≠ 0} c_α² (orthonormal basis), each summed over x and c.
* Pick-freeze (Saltelli et al. 2010 first order, Jansen 1999 total): A, B independent
  (N, M) draws, A_B^i = A with column i from B, f = w − w_pilot (a pilot mean of separate
  draws; a constant shift leaves the estimators unbiased and lowers their variance):
  V_i ≈ mean_k Σ f(B_k)(f(A_B^i,k) − f(A_k)), V_{T,i} ≈ mean_k ½ Σ (f(A_k) − f(A_B^i,k))²,
  V ≈ mean_k ½ Σ (f(A_k) − f(B_k))², Σ over x and c. The index is a ratio of means
  S = ū / d̄; its 95 % interval is the CLT (delta-method) one, S ± 1.96 sd(u − S d) / (√N d̄).
  N(M + 2) evaluations of the model.

Shapes: model values ``(b, n_comp, n_times, *space)``; indices ``(M, n_times)``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pinnpce.analysis.spacetime_norms import AnalysisError

__all__ = ["PickFreezeEstimate", "Z_95", "pce_space_sobol", "pick_freeze_sobol"]

#: The two-sided 95 % normal quantile of the CLT interval.
Z_95 = 1.959963984540054


def pce_space_sobol(coefficients: np.ndarray, multi_indices: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Space-aggregated first and total Sobol indices from PCE coefficients (module docstring).

    Args:
        coefficients: ``(N_P, n_comp, n_times, *space)`` in an orthonormal basis.
        multi_indices: ``(N_P, M)`` the basis' α, row k for coefficient k.

    Returns:
        ``first (M, n_times)``, ``total (M, n_times)``; NaN at a time whose variance is zero.
    """
    c = np.asarray(coefficients, dtype=np.float64)
    alpha = np.asarray(multi_indices)
    if c.ndim < 3 or alpha.ndim != 2 or alpha.shape[0] != c.shape[0]:
        raise AnalysisError(f"pce_space_sobol: coefficients {c.shape} and multi_indices "
                            f"{alpha.shape} must be (N_P, n_comp, n_times, *space) and (N_P, M)")
    squares = np.moveaxis(c**2, 2, 1).reshape(c.shape[0], c.shape[2], -1).sum(axis=2)
    active = alpha > 0                                         # (N_P, M)
    only = active & (active.sum(axis=1, keepdims=True) == 1)
    variance = squares[active.any(axis=1)].sum(axis=0)         # (n_times,)
    with np.errstate(divide="ignore", invalid="ignore"):
        first = np.where(variance > 0, (only.T.astype(np.float64) @ squares) / variance, np.nan)
        total = np.where(variance > 0, (active.T.astype(np.float64) @ squares) / variance, np.nan)
    return first, total


@dataclass(frozen=True)
class PickFreezeEstimate:
    """Pick-freeze estimates with their CLT 95 % half-widths, all ``(M, n_times)``;
    ``samples``: N (the model ran N(M + 2) times plus one pilot chunk)."""

    first: np.ndarray
    total: np.ndarray
    first_halfwidth: np.ndarray
    total_halfwidth: np.ndarray
    samples: int


def _ratio_with_interval(numerator: np.ndarray, variance: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """S = mean(u)/mean(d) and its delta-method 95 % half-width; ``u (M, N, T)``, ``d (N, T)``."""
    d_bar = variance.mean(axis=0)                               # (T,)
    ratio = numerator.mean(axis=1) / d_bar                      # (M, T)
    residual = numerator - ratio[:, None, :] * variance[None]   # (M, N, T)
    n = variance.shape[0]
    return ratio, Z_95 * residual.std(axis=1, ddof=1) / (np.sqrt(n) * d_bar)


def pick_freeze_sobol(model: Callable[[np.ndarray], np.ndarray],
                      draw: Callable[[np.random.Generator, tuple[int, ...]], np.ndarray],
                      dim: int, n_samples: int, seed: int, chunk: int) -> PickFreezeEstimate:
    """Saltelli/Jansen pick-freeze indices of ``model`` aggregated over space (module docstring).

    Args:
        model: ``xi (b, M) -> (b, n_comp, n_times, *space)`` float64 values.
        draw: ``(rng, (b, M)) -> xi (b, M)`` independent draws of ξ.
        dim: M; n_samples: N; seed: of the generator; chunk: draws per model call.
    """
    if dim < 2 or n_samples < 2 or chunk < 1:
        raise AnalysisError(f"pick_freeze_sobol: needs M >= 2, N >= 2, chunk >= 1; got M = "
                            f"{dim}, N = {n_samples}, chunk = {chunk}")
    rng = np.random.default_rng(seed)
    pilot = np.asarray(model(draw(rng, (min(chunk, n_samples), dim)))).mean(axis=0)
    first_terms, total_terms, variance_terms = [], [], []
    done = 0
    while done < n_samples:
        b = min(chunk, n_samples - done)
        a_xi, b_xi = draw(rng, (b, dim)), draw(rng, (b, dim))
        f_a, f_b = model(a_xi) - pilot, model(b_xi) - pilot
        space = tuple(range(2, f_a.ndim))
        u, v = np.empty((dim, b, f_a.shape[2])), np.empty((dim, b, f_a.shape[2]))
        for i in range(dim):
            ab_xi = a_xi.copy()
            ab_xi[:, i] = b_xi[:, i]
            f_ab = model(ab_xi) - pilot
            u[i] = np.sum(f_b * (f_ab - f_a), axis=(1, *space[1:]))
            v[i] = 0.5 * np.sum((f_a - f_ab) ** 2, axis=(1, *space[1:]))
        first_terms.append(u)
        total_terms.append(v)
        variance_terms.append(0.5 * np.sum((f_a - f_b) ** 2, axis=(1, *space[1:])))
        done += b
    d = np.concatenate(variance_terms, axis=0)
    first, first_hw = _ratio_with_interval(np.concatenate(first_terms, axis=1), d)
    total, total_hw = _ratio_with_interval(np.concatenate(total_terms, axis=1), d)
    return PickFreezeEstimate(first=first, total=total, first_halfwidth=first_hw,
                              total_halfwidth=total_hw, samples=int(n_samples))
