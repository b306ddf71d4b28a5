"""Monte Carlo moments of a parametric model: seeded standard samples, chunked, streaming.

ξ is drawn from ``numpy.random.default_rng(seed)`` (ξ ~ U[−1, 1]^M for the
Legendre family, ξ ~ N(0, I_M) for Hermite, or a given sampler, e.g. a
``pinnpce.pce`` family's), chunk by chunk, so 10⁴–10⁵
samples of a large field never sit in memory at once. Each chunk's mean and
sum of squared deviations are merged into the running totals by the parallel
(Chan–Golub–LeVeque) form of Welford's update,

    n = n_a + n_b,  δ = m_b − m_a,  m = m_a + δ n_b/n,  M2 = M2_a + M2_b + δ² n_a n_b/n,

which is exact and numerically stable. Variance is the unbiased estimate M2/(n − 1).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce.progress import Progress
from pinnpce.solvers.arguments import (
    MAX_GRID_POINTS,
    SolverInputError,
    check_non_negative_int,
    float_array,
    shown,
)

__all__ = ["MCMoments", "monte_carlo_moments", "StreamingMoments", "standard_samples"]

FAMILIES = ("legendre", "hermite")
#: ``(rng, (n, dim)) -> ξ (n, dim)``, e.g. ``pinnpce.pce.get_family(name).sampler``.
Sampler = Callable[[np.random.Generator, tuple[int, int]], np.ndarray]


@dataclass(frozen=True)
class MCMoments:
    """Monte Carlo estimates on the grid ``fn`` returns.

    Attributes:
        mean: (*field,) sample mean.
        var: (*field,) unbiased sample variance (ddof = 1).
        std: (*field,) sqrt(var).
        n: number of samples.
    """

    mean: np.ndarray
    var: np.ndarray
    std: np.ndarray
    n: int

    @property
    def standard_error(self) -> np.ndarray:
        """(*field,) standard error of the mean, std/√n."""
        return self.std / np.sqrt(self.n)


class StreamingMoments:
    """Running mean and M2 over batches of samples (Chan et al. parallel Welford merge)."""

    def __init__(self) -> None:
        self.n = 0
        self.mean: np.ndarray | None = None
        self.m2: np.ndarray | None = None

    def update(self, values: np.ndarray) -> None:
        """Merge a batch ``values`` (b, *field) into the totals."""
        values = np.asarray(values, dtype=np.float64)
        b = values.shape[0]
        if b == 0:
            return
        batch_mean = values.mean(axis=0)
        batch_m2 = ((values - batch_mean) ** 2).sum(axis=0)
        if self.mean is None or self.m2 is None:
            self.n, self.mean, self.m2 = b, batch_mean, batch_m2
            return
        if batch_mean.shape != self.mean.shape:
            raise ValueError(
                f"fn returned field shape {batch_mean.shape}, earlier chunks gave {self.mean.shape}"
            )
        n = self.n + b
        delta = batch_mean - self.mean
        self.mean = self.mean + delta * (b / n)
        self.m2 = self.m2 + batch_m2 + delta**2 * (self.n * b / n)
        self.n = n

    def result(self) -> MCMoments:
        if self.mean is None or self.m2 is None or self.n < 2:
            raise ValueError(f"need at least 2 samples for a variance, have {self.n}")
        var = self.m2 / (self.n - 1)
        return MCMoments(mean=self.mean, var=var, std=np.sqrt(var), n=self.n)


def standard_samples(rng: np.random.Generator, n: int, dim: int,
                     family: str | Sampler) -> np.ndarray:
    """(n, dim) standard ξ: U[−1, 1] (legendre), N(0, 1) (hermite) or ``family(rng, (n, dim))``."""
    if callable(family):
        return np.asarray(family(rng, (n, dim)), dtype=np.float64).reshape(n, dim)
    if family == "legendre":
        return rng.uniform(-1.0, 1.0, size=(n, dim))
    if family == "hermite":
        return rng.standard_normal(size=(n, dim))
    raise ValueError(f"family must be one of {FAMILIES}, got {shown(family)}")


def _check_mc_arguments(n_samples: int, seed: Any, chunk: int, family: str | Sampler,
                        dim: int) -> None:
    """Raise a one-line SolverInputError for a bad sample count, seed, chunk size, family
    or dimension (the samples of one chunk, chunk x dim, are budgeted like a grid)."""
    if check_non_negative_int(n_samples, "n_samples") < 2:
        raise SolverInputError(f"n_samples must be an integer >= 2, got {n_samples}")
    if not isinstance(seed, np.random.SeedSequence | np.random.BitGenerator):
        check_non_negative_int(seed, "seed")
    if check_non_negative_int(chunk, "chunk") < 1:
        raise SolverInputError(f"chunk must be a positive integer, got {chunk}")
    if not callable(family) and (not isinstance(family, str) or family not in FAMILIES):
        raise SolverInputError(f"family must be one of {FAMILIES} or a sampler, "
                               f"got {shown(family)}")
    if check_non_negative_int(dim, "dim") < 1:
        raise SolverInputError(f"dim must be an integer >= 1, got {dim}")
    if min(int(chunk), int(n_samples)) * int(dim) > MAX_GRID_POINTS:
        raise SolverInputError(
            f"chunk = {chunk} samples of dim = {dim} exceed the budget of {MAX_GRID_POINTS} "
            "values per chunk (pinnpce.solvers.arguments.MAX_GRID_POINTS); lower chunk")


def monte_carlo_moments(
    fn: Callable[[np.ndarray], np.ndarray],
    n_samples: int,
    seed: int,
    chunk: int = 1000,
    family: str | Sampler = "legendre",
    dim: int = 1,
    progress: bool | Progress = False,
) -> MCMoments:
    """Mean and variance of fn(ξ) by Monte Carlo.

    Args:
        fn: ξ (b, M) -> values (b, *field), vectorised over the b samples of a chunk.
        n_samples: total samples N (≥ 2).
        seed: seed of ``numpy.random.default_rng``; chunks draw consecutively from it.
        chunk: samples per call of ``fn`` (memory bound: chunk·prod(field) floats).
        family: ``"legendre"`` or ``"hermite"`` (distribution of ξ), or a sampler
            ``(rng, (b, dim)) -> ξ`` for any other distribution.
        dim: M, the number of standard variables.
        progress: ``True``: a :class:`pinnpce.progress.Progress` over the samples (tqdm bar
            on a terminal, ETA lines in the log); a ``Progress`` of a larger loop: counted
            into it (the caller closes it); ``False``: silent.

    Returns:
        :class:`MCMoments` with mean, var (ddof = 1), std of shape (*field,), n = N.
    """
    _check_mc_arguments(n_samples, seed, chunk, family, dim)
    rng = np.random.default_rng(seed)
    totals = StreamingMoments()
    remaining = int(n_samples)
    owned = progress is True
    bar = (Progress(int(n_samples), "Monte Carlo", "sample") if owned
           else progress if isinstance(progress, Progress) else None)
    while remaining > 0:
        b = min(int(chunk), remaining)
        xi = standard_samples(rng, b, dim, family)
        values = float_array(fn(xi), "fn")
        if values.ndim < 1 or values.shape[0] != b:
            raise SolverInputError(
                f"fn must return (b, *field) with b={b} samples, got {values.shape}")
        totals.update(values)
        remaining -= b
        if bar is not None:
            bar.update(b)
    if owned and bar is not None:
        bar.close()
    return totals.result()
