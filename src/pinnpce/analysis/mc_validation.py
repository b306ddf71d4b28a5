"""PCE moments against Monte Carlo moments of the same model (the paper's NS check, every case).

Two comparisons separate the error sources:

* PINN-PCE mean/std (eq. pinn_pce_surrogate moments, ``fields.h5``) against
  Monte Carlo of the *same PINN*: the projection (truncation + quadrature)
  error of the surrogate actually used, plus Monte Carlo noise;
* reference-PCE mean/std (Gauss projection of the solver, ``reference.h5``)
  against Monte Carlo of the *reference solver*.

Metric (the paper's "relative discrepancy of the temporal mean / std over the
full horizon"), for mean m and std s on the Monte Carlo grid G (a strided
subset of the output grid, all components passed in):

    mean_rel = ‖m_PCE − m_MC‖₂ / ‖m_MC‖₂,   std_rel = ‖s_PCE − s_MC‖₂ / ‖s_MC‖₂,

‖·‖₂ the Euclidean norm over every point of G (components × times × space).
For the Taylor–Green amplitude (u = A(t)φ) this equals the discrepancy of the
amplitude series ‖m_PCE(t) − m_MC(t)‖₂ / ‖m_MC(t)‖₂ over the t grid, because
the spatial factor cancels. Each Monte Carlo run uses ``n_samples`` seeded
draws; repeating it over seeds 0..S−1 (offset by the stage seed) gives the
spread, i.e. the Monte Carlo noise, beside the CLT prediction
``mean_noise = ‖σ_MC/√N‖₂ / ‖m_MC‖₂`` (the expected size of mean_rel when the
PCE is exact).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce.analysis.spacetime_norms import AnalysisError

__all__ = [
    "MonteCarloRuns",
    "MonteCarloComparison",
    "compare_moments",
    "relative_discrepancy",
    "run_monte_carlo",
]

FieldFunction = Callable[[np.ndarray], np.ndarray]


def relative_discrepancy(estimate: np.ndarray, reference: np.ndarray) -> float:
    """‖estimate − reference‖₂ / ‖reference‖₂ over all entries.

    ``estimate``, ``reference``: ``(*field)`` arrays of the same shape (e.g. a moment
    field ``(n_comp, nt, *space)``).
    """
    est = np.asarray(estimate, dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    if est.shape != ref.shape:
        raise AnalysisError(f"estimate, reference: shapes differ, {est.shape} vs {ref.shape}")
    denom = float(np.linalg.norm(ref.ravel()))
    if denom == 0.0:
        raise AnalysisError("reference: all zero, the relative discrepancy is undefined")
    return float(np.linalg.norm((est - ref).ravel()) / denom)


@dataclass(frozen=True)
class MonteCarloRuns:
    """Monte Carlo moments from independent seeded runs.

    Attributes:
        means, stds: ``(S, *field)`` one row per seed.
        seeds: ``(S,)``.
        n_samples: samples per run.
        seconds: wall time of all runs.
    """

    means: np.ndarray
    stds: np.ndarray
    seeds: np.ndarray
    n_samples: int
    seconds: float


def _run_key(checkpoint_key: str, n_samples: int, chunk: int, family: str, dim: int) -> str:
    """The checkpoint key of :func:`run_monte_carlo`: the caller's key with the settings a
    run depends on (``|dim=M`` only for M != 1, so M = 1 keys are those of before)."""
    key = f"{checkpoint_key}|n={int(n_samples)}|chunk={int(chunk)}|family={family}"
    if dim != 1:
        key += f"|dim={int(dim)}"
    return key


def _finished_runs(field_fn: FieldFunction, n_samples: int, seeds: Sequence[int], chunk: int,
                   sampler: Callable[..., np.ndarray], dim: int, progress: bool, label: str,
                   checkpoint: Path | None, key: str) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """seed -> (mean, std) ``(*field,)`` of every run of :func:`run_monte_carlo`: those in a
    checkpoint of the same ``key`` reused, the others run (and checkpointed) in seed order."""
    import logging
    import time

    from pinnpce.progress import Progress
    from pinnpce.solvers import monte_carlo_moments

    logger = logging.getLogger("pinnpce")
    done = _load_checkpoint(checkpoint, key)
    if done:
        logger.info("%s: resuming, %d run(s) from %s", label, len(done), checkpoint)
    bar = Progress(len(seeds) * n_samples, label, "sample", terminal=bool(progress),
                   initial=sum(int(s) in done for s in seeds) * n_samples)
    for i, seed in enumerate(seeds):  # a handful of independent runs, each chunk-vectorised
        if int(seed) in done:
            continue
        run_start = time.perf_counter()
        moments = monte_carlo_moments(field_fn, n_samples=n_samples, seed=int(seed),
                                      chunk=chunk, family=sampler, dim=dim, progress=bar)
        done[int(seed)] = (np.asarray(moments.mean, dtype=np.float64),
                           np.asarray(moments.std, dtype=np.float64))
        logger.info("%s: run %d/%d (seed %d, %d samples) in %.1f s", label, i + 1, len(seeds),
                    int(seed), n_samples, time.perf_counter() - run_start)
        if checkpoint is not None:
            _save_checkpoint(checkpoint, key, done)
    bar.close()
    return done


def run_monte_carlo(field_fn: FieldFunction, n_samples: int, seeds: Sequence[int], chunk: int,
                    family: str = "legendre", progress: bool = False,
                    label: str = "Monte Carlo", checkpoint: Path | None = None,
                    checkpoint_key: str = "", sampler: Callable[..., np.ndarray] | None = None,
                    dim: int = 1) -> MonteCarloRuns:
    """Seeded Monte Carlo mean and std of ``field_fn`` (ξ ``(b, M)`` -> ``(b, *field)``).

    Streams ``chunk`` samples at a time through
    :func:`pinnpce.solvers.monte_carlo_moments` (Welford), once per seed; each finished
    run is logged (logger ``pinnpce``, INFO) with its wall time; a
    :class:`pinnpce.progress.Progress` over all runs' samples logs the ETA every 10 % (or
    minute) and ``progress`` also shows it as a tqdm bar on the terminal. ξ is drawn by
    the sampler of the ``pinnpce.pce`` family named ``family`` (``"legendre"``,
    ``"jacobi(alpha=…,beta=…)"``…).

    With ``checkpoint`` (an ``.npz`` path) the finished runs are saved after each run
    (atomically) and a restarted call reuses them when the stored key, which combines
    ``checkpoint_key`` (say, a hash of the model and the settings) with n_samples, chunk
    and family, is the same; a different key starts afresh. The result is identical to an
    uninterrupted call (each run depends only on its seed).

    ``sampler`` ``(rng, (b, dim)) -> ξ (b, dim)`` and ``dim`` = M draw ξ ∈ R^M instead
    (several uncertain parameters, :func:`pinnpce.analysis.multi_validation.xi_sampler`);
    ``family`` then only labels the checkpoint key.
    """
    import time

    if n_samples < 2:
        raise AnalysisError(f"validate.mc_samples: need >= 2 samples, got {n_samples}")
    if len(seeds) < 1:
        raise AnalysisError("validate.mc_seeds: need >= 1 seed")
    start = time.perf_counter()
    key = _run_key(checkpoint_key, n_samples, chunk, family, dim)
    done = _finished_runs(field_fn, int(n_samples), seeds, int(chunk),
                          sampler if sampler is not None else _family_sampler(family), int(dim),
                          progress, label, checkpoint, key)
    return MonteCarloRuns(np.stack([done[int(sd)][0] for sd in seeds]),
                          np.stack([done[int(sd)][1] for sd in seeds]),
                          np.asarray(seeds, dtype=np.int64), int(n_samples),
                          time.perf_counter() - start)


def _family_sampler(family: str) -> Any:
    """The sampler of the ``pinnpce.pce`` family named ``family`` (for legendre/hermite the
    same draws as the solvers'); an unknown family is an :class:`AnalysisError`."""
    from pinnpce import pce

    try:
        return pce.get_family(family).sampler
    except pce.PCEError as exc:
        raise AnalysisError(f"validate: {exc}") from None


def _load_checkpoint(checkpoint: Path | None, key: str
                     ) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """The finished runs ``seed -> (mean, std)`` stored in ``checkpoint`` under ``key``;
    empty without a file, with another key, or with an unreadable file."""
    if checkpoint is None or not Path(checkpoint).exists():
        return {}
    try:
        with np.load(checkpoint) as stored:
            if str(stored["key"]) == key:
                return {int(sd): (m, sg) for sd, m, sg in
                        zip(stored["seeds"], stored["means"], stored["stds"], strict=True)}
    except (OSError, KeyError, ValueError):
        return {}
    return {}


def _save_checkpoint(checkpoint: Path, key: str,
                     done: dict[int, tuple[np.ndarray, np.ndarray]]) -> None:
    """Write the finished runs ``seed -> (mean, std)`` under ``key`` to ``checkpoint``
    (``.npz``, atomically)."""
    from pinnpce.io import atomic_output

    with atomic_output(checkpoint, suffix=".npz") as tmp:
        order = sorted(done)
        np.savez(tmp, key=np.asarray(key), seeds=np.asarray(order),
                 means=np.stack([done[k][0] for k in order]),
                 stds=np.stack([done[k][1] for k in order]))


@dataclass(frozen=True)
class MonteCarloComparison:
    """PCE moments against each Monte Carlo run (see module docstring for the metric).

    Attributes:
        mean_rel, std_rel: ``(S,)`` discrepancy per seed.
        mean_noise: CLT-predicted mean_rel of an exact PCE, ‖σ/√N‖₂/‖m‖₂ (seed 0).
    """

    mean_rel: np.ndarray
    std_rel: np.ndarray
    mean_noise: float

    def summary(self, prefix: str) -> dict[str, float]:
        """``{prefix.mean_rel: mean over seeds, ..._seed_std, ..._seed_min/max, std_rel ...}``."""
        out: dict[str, float] = {}
        for name, values in (("mean_rel", self.mean_rel), ("std_rel", self.std_rel)):
            out[f"{prefix}{name}"] = float(np.mean(values))
            spread = float(np.std(values, ddof=1)) if values.size > 1 else 0.0
            out[f"{prefix}{name}_seed_std"] = spread
            out[f"{prefix}{name}_seed_min"] = float(np.min(values))
            out[f"{prefix}{name}_seed_max"] = float(np.max(values))
        out[f"{prefix}mean_noise"] = self.mean_noise
        return out


def compare_moments(pce_mean: np.ndarray, pce_std: np.ndarray, runs: MonteCarloRuns
                    ) -> MonteCarloComparison:
    """Discrepancies of the PCE mean/std against every run of ``runs``.

    ``pce_mean``, ``pce_std``: ``(*field)`` the PCE moments, the field shape of
    ``runs.means[s]`` and ``runs.stds[s]``.
    """
    mean_rel = np.array([relative_discrepancy(pce_mean, m) for m in runs.means])
    std_rel = np.array([relative_discrepancy(pce_std, s) for s in runs.stds])
    noise = float(np.linalg.norm(runs.stds[0].ravel()) / np.sqrt(runs.n_samples)
                  / np.linalg.norm(runs.means[0].ravel()))
    return MonteCarloComparison(mean_rel, std_rel, noise)
