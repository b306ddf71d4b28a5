"""Real FFTs along the last axis of a (rows, n) batch, by the fastest backend for its size.

numpy's pocketfft has the lowest per-call overhead, torch's FFT (MKL on x86
wheels) the highest throughput on a batch of transforms. Measured on this
project's 2-core machines, 1 thread, n = 256 float64, per transform (µs):

    rows      numpy rfft / irfft     torch rfft / irfft
    1         5.3 / 5.9              7.8 / 6.5
    128       0.39 / 0.48            0.22 / 0.22

so a block of at least :data:`TORCH_MIN_ROWS` rows goes to torch, a smaller one
to numpy. Both compute the same discrete transform (results agree to rounding,
~1e-16 relative; tests/solvers/test_batching.py).
"""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

__all__ = ["rfft", "irfft", "TORCH_MIN_ROWS"]

TORCH_MIN_ROWS = 16
_torch: Any = None


def _backend(a: np.ndarray) -> Any:
    """torch for a 2D block of >= TORCH_MIN_ROWS rows, else None (numpy)."""
    global _torch
    if a.ndim != 2 or a.shape[0] < TORCH_MIN_ROWS:
        return None
    if _torch is None:
        _torch = importlib.import_module("torch")
    return _torch


def rfft(a: np.ndarray) -> np.ndarray:
    """``numpy.fft.rfft(a, axis=-1)``: (rows, n) float64 -> (rows, n//2 + 1) complex128."""
    torch = _backend(a)
    if torch is None:
        return np.fft.rfft(a, axis=-1)
    return torch.fft.rfft(torch.from_numpy(a), dim=-1).numpy()


def irfft(a: np.ndarray, n: int) -> np.ndarray:
    """``numpy.fft.irfft(a, n=n, axis=-1)``: (rows, n//2 + 1) complex128 -> (rows, n) float64."""
    torch = _backend(a)
    if torch is None:
        return np.fft.irfft(a, n=n, axis=-1)
    return torch.fft.irfft(torch.from_numpy(a), n=n, dim=-1).numpy()
