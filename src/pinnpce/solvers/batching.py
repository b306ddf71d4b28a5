"""Cache-sized chunks of a sample batch, optionally run on worker threads.

A batched solver step costs a fixed Python overhead per call plus work per
sample. Vectorising over the whole batch at once removes the per-sample
overhead but, for 10³ samples, streams every temporary (B × nx float64, 2 MB
at B = 1000, nx = 256) through main memory. Splitting the batch into chunks of
``chunk`` samples keeps a chunk's temporaries in the CPU cache (measured on 2
cores, nx = 256: 64–128 samples per chunk is 1.2–1.4× faster per sample than
one block of 1000), and independent chunks can run on ``workers`` threads, since
numpy ufuncs and FFTs release the GIL on large arrays. Measured for the 1D
solvers at nx = 256 (benchmarks/solver_bench.py, 2 cores): 2 threads are *not*
faster than 1 (the many short operations of a step contend for the GIL, and
LAPACK's dgtsv holds it), so ``workers`` defaults to 1.

Chunking changes no formula: each sample's result is the same whatever the
chunk size or worker count, up to rounding (the FFT backend depends on the
block size, :mod:`pinnpce.solvers.fft`; tests/solvers/test_solver_batching.py).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

__all__ = ["BatchChunks", "batch_rows", "check_chunking"]


def check_chunking(chunk: Any, workers: Any) -> tuple[int, int]:
    """``(chunk, workers)`` as positive ints; ValueError naming the argument otherwise."""
    for name, value in (("chunk", chunk), ("workers", workers)):
        if (isinstance(value, bool) or not isinstance(value, numbers.Real)
                or not math.isfinite(value) or int(value) != value or value < 1):
            shown = " ".join(repr(value).split())[:60]
            raise ValueError(f"{name} must be an integer >= 1, got {shown}")
    return int(chunk), int(workers)


def batch_rows(array: Any, rows: slice) -> Any:
    """Rows ``rows`` of a batch-leading array; arrays with leading size 1 (broadcast over
    the batch), scalars and None pass through unchanged."""
    if array is None:
        return None
    arr = np.asarray(array)
    if arr.ndim == 0 or arr.shape[0] == 1:
        return array
    return arr[rows]


class BatchChunks:
    """Run ``fn(rows) -> (len(rows), *tail)`` over consecutive chunks of a batch.

    Args:
        chunk: samples per chunk (≥ 1).
        workers: threads running chunks concurrently (≥ 1; 1 = in the calling thread).
    """

    def __init__(self, chunk: int = 128, workers: int = 1) -> None:
        self.chunk, self.workers = check_chunking(chunk, workers)

    def slices(self, batch: int) -> list[slice]:
        """Consecutive row slices covering ``range(batch)``, each at most ``chunk`` long."""
        return [slice(i, min(i + self.chunk, batch)) for i in range(0, batch, self.chunk)]

    def run(self, fn: Callable[[slice], np.ndarray], batch: int,
            dtype: Any = np.float64) -> np.ndarray:
        """Concatenation of ``fn`` over the chunks along axis 0: (batch, *tail)."""
        slices = self.slices(batch)
        if len(slices) == 1:
            return np.asarray(fn(slices[0]), dtype=dtype)
        if self.workers == 1:
            parts = [fn(s) for s in slices]
        else:
            with ThreadPoolExecutor(max_workers=min(self.workers, len(slices))) as pool:
                parts = list(pool.map(fn, slices))
        out = np.empty((batch, *np.shape(parts[0])[1:]), dtype=dtype)
        for s, part in zip(slices, parts, strict=True):
            out[s] = part
        return out
