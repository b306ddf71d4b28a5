"""Quadrature of the L²(D) and L¹(D) norms on an output grid, D = Ω × [0, T].

The norm used by every analysis quantity (coefficient decay, error budget,
E_p of Assumption assume:pinn_accuracy) is the *unnormalised* space–time norm

    ‖f‖²_{L²(D)} = Σ_c ∫_0^T ∫_Ω f_c(x, t)² dx dt,

summed over the field components c that are passed in, discretised as

* space: the periodic trapezoid rule, weight Δx = L/n_x per point (and Δy),
  which is the exact mean of every Fourier mode |k| < n_x, i.e. spectrally
  accurate for the smooth periodic fields here;
* time: the composite trapezoid rule on the grid ``t`` (weights Δt/2 at the
  two ends, Δt inside), second-order accurate.

So an independent computation matches bit-for-bit with
``np.sqrt(scipy.integrate.trapezoid(np.sum(f**2, axis=space) * dx, t))``
(times dy in 2D). A grid with only ``t`` (a scalar time series such as the
Taylor–Green amplitude) gives D = [0, T]. |D| = T · Π L_i is
:func:`domain_measure`; divide by it for the RMS (normalised) norm.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = [
    "AnalysisError",
    "domain_measure",
    "spacetime_weights",
    "l2_norm",
    "l2_norm_squared",
    "l1_norm",
    "per_time_relative_error",
    "NORM_DESCRIPTION",
]

NORM_DESCRIPTION = (
    "unnormalised L2(D), D = Omega x [0, T]: sqrt(sum_components int_0^T int_Omega f^2 dx dt); "
    "space: periodic trapezoid (weight L/n per point, spectrally exact for |k| < n/2 modes), "
    "time: composite trapezoid on the output t grid"
)


class AnalysisError(ValueError):
    """Invalid input to an analysis function (the message names the argument and the fix)."""


_SPACE_NAMES = ("x", "y", "z")


def _uniform_spacing(axis: np.ndarray, name: str) -> float:
    axis = np.asarray(axis, dtype=np.float64)
    if axis.ndim != 1 or axis.size < 2:
        raise AnalysisError(f"grid[{name!r}]: expected a 1D array of >= 2 points, got {axis.shape}")
    steps = np.diff(axis)
    if not np.allclose(steps, steps[0], rtol=1e-9, atol=0.0) or steps[0] <= 0:
        raise AnalysisError(
            f"grid[{name!r}]: the periodic trapezoid rule needs uniform increasing spacing"
        )
    return float(steps[0])


def spacetime_weights(grid: Mapping[str, np.ndarray]) -> np.ndarray:
    """Quadrature weights of ∫_D · dx dt on ``grid``; returns ``(nt, *space)``.

    Args:
        grid: ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}`` as from
            :func:`pinnpce.pdes.output_grid` (space periodic, endpoint excluded).
    """
    if "t" not in grid:
        raise AnalysisError("grid: needs a 't' axis (from pinnpce.pdes.output_grid)")
    t = np.asarray(grid["t"], dtype=np.float64)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise AnalysisError(f"grid['t']: expected >= 2 increasing times, got shape {t.shape}")
    dt = np.diff(t)
    weights = np.zeros_like(t)
    weights[:-1] += 0.5 * dt
    weights[1:] += 0.5 * dt
    for name in _SPACE_NAMES:
        if name in grid:
            spacing = _uniform_spacing(grid[name], name)
            n = np.asarray(grid[name]).size
            weights = np.multiply.outer(weights, np.full(n, spacing))
    return weights


def domain_measure(grid: Mapping[str, np.ndarray]) -> float:
    """|D| = T · Π L_i implied by the grid weights (sum of :func:`spacetime_weights`)."""
    return float(spacetime_weights(grid).sum())


def _check_trailing(values: np.ndarray, weights: np.ndarray, argument: str) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if v.shape[v.ndim - weights.ndim:] != weights.shape or v.ndim < weights.ndim + 1:
        raise AnalysisError(
            f"{argument}: expected shape (..., n_comp, {', '.join(map(str, weights.shape))}) "
            f"matching the grid (nt, *space); got {v.shape}"
        )
    return v


def l2_norm_squared(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """‖f‖²_{L²(D)} summed over components.

    Args:
        values: ``(..., n_comp, nt, *space)``.
        weights: ``(nt, *space)`` from :func:`spacetime_weights`.

    Returns:
        ``(...,)`` float64.
    """
    v = _check_trailing(values, weights, "values")
    axes = tuple(range(v.ndim - weights.ndim - 1, v.ndim))
    return np.sum(v * v * weights, axis=axes)


def l2_norm(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """‖f‖_{L²(D)} (see module docstring); ``values (..., n_comp, nt, *space)`` -> ``(...,)``."""
    return np.sqrt(l2_norm_squared(values, weights))


def l1_norm(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """‖f‖_{L¹(D)} = ∫_D |f(x, t)|₂ dx dt with |·|₂ the Euclidean norm over components.

    With this pointwise norm Cauchy–Schwarz gives ‖f‖_{L¹} ≤ sqrt(|D|) ‖f‖_{L²}
    exactly (Corollary cor:pinn_pce_l1_error) for vector fields too.
    ``values (..., n_comp, nt, *space)`` -> ``(...,)``.
    """
    v = _check_trailing(values, weights, "values")
    pointwise = np.sqrt(np.sum(v * v, axis=v.ndim - weights.ndim - 1))
    axes = tuple(range(pointwise.ndim - weights.ndim, pointwise.ndim))
    return np.sum(pointwise * weights, axis=axes)


#: Default skip level of :func:`per_time_relative_error` (relative to the largest norm).
SKIP_RELATIVE = 1e-10


def per_time_relative_error(estimate: np.ndarray, reference: np.ndarray, space_weights: float,
                            skip: float = SKIP_RELATIVE) -> np.ndarray:
    """‖e(t)‖_{L²(Ω)} / ‖r(t)‖_{L²(Ω)} per time for ``(n_comp, nt, *space)`` arrays -> ``(nt,)``.

    The periodic trapezoid weight ``space_weights`` (Π Δx_i) cancels in the ratio but is
    kept for clarity; times with ‖r(t)‖ ≤ ``skip`` × max_t ‖r(t)‖ give NaN.
    """
    est = np.asarray(estimate, dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    axes = (0, *range(2, ref.ndim))
    num = np.sqrt(np.sum((est - ref) ** 2, axis=axes) * space_weights)
    den = np.sqrt(np.sum(ref**2, axis=axes) * space_weights)
    out = np.full(den.shape, np.nan)
    ok = den > skip * den.max() if den.max() > 0 else np.zeros(den.shape, bool)
    out[ok] = num[ok] / den[ok]
    return out
