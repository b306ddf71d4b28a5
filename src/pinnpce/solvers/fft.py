"""Real FFTs along the last axis of a (rows, n) batch, by the fastest backend for its size.

numpy's pocketfft has the lowest per-call overhead, torch's FFT (MKL on x86
wheels) the highest throughput on a batch of transforms. Measured on this
project's 2-core machines, 1 thread, n = 256 float64, per transform (µs):

    rows      numpy rfft / irfft     torch rfft / irfft
    1         5.3 / 5.9              7.8 / 6.5
    128       0.39 / 0.48            0.22 / 0.22

so a block of at least :data:`TORCH_MIN_ROWS` rows goes to torch, a smaller one
to numpy. Both compute the same discrete transform (results agree to rounding,
~1e-16 relative; tests/solvers/test_solver_batching.py).

Small batches (:func:`rfft_small`, :func:`irfft_small`, and the numpy path of
:func:`rfft`/:func:`irfft`) skip numpy's Python wrapper (normalisation, axis and dtype
handling), which costs as much as the transform there: they call the C++ pocketfft that
both numpy (>= 2.0) and scipy.fft are built on, through scipy's binding
(``scipy.fft._pocketfft.pypocketfft``) or, without it, numpy's ufuncs
(``numpy.fft._pocketfft_umath``), else :mod:`numpy.fft` itself. All three give bitwise the
same transform (tests/solvers/test_fft_backend.py checks it for this install). Measured
side by side on this project's 2-core machine, 1 thread, (5, 256) float64, per call (µs):

    numpy.fft rfft / irfft     numpy ufunc          scipy binding
    10.9 / 11.5                5.6 / 5.9            4.2 / 4.7

(the discretized SMPC map's tangent and adjoint rollouts make ~10⁴ such calls per update).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["rfft", "irfft", "rfft_small", "irfft_small", "last_axis_kernels",
           "TORCH_MIN_ROWS"]

TORCH_MIN_ROWS = 16
_torch: Any = None

try:  # scipy's binding of the C++ pocketfft (the lowest per-call overhead)
    from scipy.fft._pocketfft import pypocketfft as _scipy_pocketfft
except ImportError:  # pragma: no cover - scipy without it
    _scipy_pocketfft = None
try:  # numpy >= 2.0: the ufuncs numpy.fft's wrappers call
    from numpy.fft import _pocketfft_umath as _numpy_pocketfft
except ImportError:  # pragma: no cover - numpy < 2.0
    _numpy_pocketfft = None


def rfft_small(a: np.ndarray) -> np.ndarray:
    """``numpy.fft.rfft(a, axis=-1)`` bitwise, without numpy's wrapper (module docstring).

    ``a``: float64 ``(..., n)``; returns complex128 ``(..., n//2 + 1)``.
    """
    n = a.shape[-1] if a.ndim else 0
    if n < 1 or a.dtype != np.float64:
        return np.fft.rfft(a, axis=-1)
    if _scipy_pocketfft is not None:  # inorm 0: no scaling (numpy's "backward")
        return _scipy_pocketfft.r2c(a, (a.ndim - 1,), True, 0, None, 1)
    if _numpy_pocketfft is not None:
        kernel = _numpy_pocketfft.rfft_n_even if n % 2 == 0 else _numpy_pocketfft.rfft_n_odd
        return kernel(a, 1.0, out=np.empty((*a.shape[:-1], n // 2 + 1), dtype=np.complex128))
    return np.fft.rfft(a, axis=-1)  # pragma: no cover


def irfft_small(a: np.ndarray, n: int) -> np.ndarray:
    """``numpy.fft.irfft(a, n=n, axis=-1)`` bitwise, without numpy's wrapper (module
    docstring).

    ``a``: complex128 ``(..., n//2 + 1)``; returns float64 ``(..., n)``.
    """
    if n < 1 or a.ndim == 0 or a.dtype != np.complex128 or a.shape[-1] != n // 2 + 1:
        return np.fft.irfft(a, n=n, axis=-1)
    if _scipy_pocketfft is not None:  # inorm 2: scaled by 1/n (numpy's "backward")
        return _scipy_pocketfft.c2r(a, (a.ndim - 1,), int(n), False, 2, None, 1)
    if _numpy_pocketfft is not None:
        return _numpy_pocketfft.irfft(a, 1.0 / n,
                                      out=np.empty((*a.shape[:-1], n), dtype=np.float64))
    return np.fft.irfft(a, n=n, axis=-1)  # pragma: no cover


def _backend(a: np.ndarray) -> Any:
    """torch for a 2D block of >= TORCH_MIN_ROWS rows, else None (numpy)."""
    global _torch
    if a.ndim != 2 or a.shape[0] < TORCH_MIN_ROWS:
        return None
    if _torch is None:
        _torch = importlib.import_module("torch")
    return _torch


def last_axis_kernels(n: int) -> tuple[Callable[[np.ndarray], np.ndarray],
                                      Callable[[np.ndarray], np.ndarray]]:
    """(rfft, irfft) along the last axis for a fixed length n, with no checks per call: for
    hot loops whose arrays are known to be float64 (..., n) and complex128 (..., n//2 + 1).
    Bitwise :func:`rfft_small` / :func:`irfft_small` (module docstring)."""
    n = int(n)
    if n < 1:
        raise ValueError(f"FFT length must be >= 1, got {n}")
    if _scipy_pocketfft is not None:
        r2c, c2r = _scipy_pocketfft.r2c, _scipy_pocketfft.c2r
        return (lambda a: r2c(a, (-1,), True, 0, None, 1),
                lambda a: c2r(a, (-1,), n, False, 2, None, 1))
    return rfft_small, lambda a: irfft_small(a, n)


def rfft(a: np.ndarray) -> np.ndarray:
    """``numpy.fft.rfft(a, axis=-1)``: (rows, n) float64 -> (rows, n//2 + 1) complex128."""
    torch = _backend(a)
    if torch is None:
        return rfft_small(a)
    return torch.fft.rfft(torch.from_numpy(a), dim=-1).numpy()


def irfft(a: np.ndarray, n: int) -> np.ndarray:
    """``numpy.fft.irfft(a, n=n, axis=-1)``: (rows, n//2 + 1) complex128 -> (rows, n) float64."""
    torch = _backend(a)
    if torch is None:
        return irfft_small(a, n)
    return torch.fft.irfft(torch.from_numpy(a), n=n, dim=-1).numpy()
