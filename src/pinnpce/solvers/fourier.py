"""Exact trigonometric (Fourier) interpolation of periodic grid functions.

A grid function sampled at x_j = jL/n is identified with its trigonometric
interpolant (rfft convention, the Nyquist mode read as a cosine). These
helpers evaluate that interpolant elsewhere: shifted by X (Galilean
translation u(x − X)), or on another uniform grid (exact subsampling when the
target grid is a subset, band-limited evaluation otherwise).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pinnpce.pdes.base import periodic_grid
from pinnpce.solvers.arguments import (
    SolverInputError,
    check_grid_size,
    check_positive_step,
    finite_array,
    float_array,
    shown,
)

__all__ = ["fourier_shift", "fourier_resample"]


def fourier_shift(values: np.ndarray, length: float, shift: Any) -> np.ndarray:
    """u(x − X) on the same grid, by the phase factor e^{−ikX} on every Fourier mode.

    Args:
        values: (..., n) samples on periodic_grid(length, n) (last axis).
        length: period L.
        shift: X, broadcastable to values.shape[:-1] (e.g. (B,) per sample).

    Returns:
        (..., n) float64.
    """
    values = float_array(values, "values")
    if values.ndim < 1 or values.shape[-1] < 1:
        raise SolverInputError(f"values must be (..., n) samples with n >= 1, got {values.shape}")
    n = values.shape[-1]
    length = check_positive_step(length, "length")
    shift = finite_array(shift, "shift")
    try:
        np.broadcast_shapes(shift.shape, values.shape[:-1])
    except ValueError:
        raise SolverInputError(f"shift of shape {shift.shape} does not broadcast to the "
                               f"batch shape {values.shape[:-1]} of values") from None
    # u is L-periodic: a shift beyond one period is reduced first (fmod is exact), so k·X
    # keeps its digits; |X| <= L is used as given
    shift = np.where(np.abs(shift) > length, np.fmod(shift, length), shift)
    k = 2.0 * np.pi / length * np.arange(n // 2 + 1)
    phase = np.exp(-1j * k * shift[..., None])
    return np.fft.irfft(np.fft.rfft(values, axis=-1) * phase, n=n, axis=-1)


def fourier_resample(values: np.ndarray, length: float, n_out: int, axis: int = -1) -> np.ndarray:
    """Values of the trigonometric interpolant on periodic_grid(length, n_out) along ``axis``.

    If n_in is a multiple of n_out the target points are grid points and the
    result is plain subsampling (exact). Otherwise the interpolant is evaluated
    at the target points directly (exact for band-limited data; for n_out < n_in
    this is interpolation, not truncation, so no information is averaged away).

    Args:
        values: (..., n_in, ...) samples on periodic_grid(length, n_in) along ``axis``.
        length: period L.
        n_out: target number of points.
        axis: the periodic axis.

    Returns:
        ``(..., n_out, ...)``: ``values`` with that axis of length n_out.
    """
    values = float_array(values, "values")
    if values.ndim < 1:
        raise SolverInputError(f"values must have the periodic axis {axis}, got a scalar")
    length = check_positive_step(length, "length")
    n_out = check_grid_size(n_out, "n_out", 1)
    if (isinstance(axis, bool) or not isinstance(axis, int | np.integer)
            or not -values.ndim <= axis < values.ndim):
        raise SolverInputError(f"axis must be an axis of values (ndim {values.ndim}), "
                               f"got {shown(axis)}")
    values = np.moveaxis(values, axis, -1)
    n_in = values.shape[-1]
    if n_in < 1:
        raise SolverInputError(f"values must have n_in >= 1 samples along axis {axis}")
    if n_in == n_out:
        out = values
    elif n_in % n_out == 0:
        out = values[..., :: n_in // n_out]
    else:
        coeffs = np.fft.rfft(values, axis=-1) / n_in
        k = 2.0 * np.pi / length * np.arange(n_in // 2 + 1)
        weight = np.full(k.shape, 2.0)
        weight[0] = 1.0
        if n_in % 2 == 0:
            weight[-1] = 1.0
        x_out = periodic_grid(length, n_out)
        modes = np.exp(1j * np.outer(k, x_out))  # (n_modes, n_out)
        out = np.real((coeffs * weight) @ modes)
        if n_in % 2 == 0:  # the Nyquist mode is the cosine on the input grid
            nyq = np.real(coeffs[..., -1:]) * np.cos(k[-1] * x_out)
            out = out - np.real((coeffs[..., -1:] * weight[-1]) * modes[-1]) + nyq
    return np.moveaxis(out, -1, axis)
