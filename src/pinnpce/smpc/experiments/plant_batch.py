"""The batch of plants an SMPC experiment runs, shared by the measured and the verification one.

The plants are simulated at B seeded true draws of ξ (:func:`true_parameter_batch`) followed
by the N_s Gauss nodes of the PCE; :class:`PlantBatchViews` reads their states
(K + 1, B + N_s, n) as true-draw states, node states and quadrature moments. The
chance-constrained runs are labelled (suffix :data:`CONSTRAINED_SUFFIX` of their metrics and
datasets) and the risk sweep runs one closed loop per δ of :func:`sweep_deltas`.

:func:`map_plants` runs one function per plant of a batch, in this process or split into
chunks over forked worker processes (the stage's ``--threads``); each plant's inputs depend
only on its own index (its noise stream is ``plant_rng(seed, index)``, the controller's warm
state reset before it). Its arithmetic can still depend, at round-off, on what its process
computed before it (not tracked down; numpy's SIMD loops can round by the operands' memory
alignment, which follows the process's allocation history). Measured: none on the shift and
amplitude maps and on the discretized map with matrix stage transforms (grids up to
``discretized_map.MATRIX_TRANSFORM_MAX_NX``; tests/smpc/test_plant_processes.py, bitwise
for any split); the discretized map's FFT path (paper KdV actuator sweep, nx 256, 4 Fourier
actuators) moved the loops' arrays by up to 1e-12 relative between 1 and 2 processes. So
the chunks go to the workers in a fixed order (worker w runs chunks w, w + P, ...; all
forked at once): for a given number of processes every run gives the same results bitwise,
whatever the scheduling.
"""

from __future__ import annotations

import multiprocessing
import queue as queue_module
import sys
import traceback
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np

from pinnpce import pce
from pinnpce.pdes.base import PDECase, parameter_values, uncertain_parameters
from pinnpce.smpc.experiments.builders import SMPCSetup
from pinnpce.smpc.experiments.settings import SMPCSettings

__all__ = ["CONSTRAINED_SUFFIX", "WARM_STATE", "PlantBatchViews", "PlantRunError", "map_plants",
           "physical_parameters", "plant_chunks", "reset_warm_state", "sweep_deltas",
           "true_parameter_batch", "worker_chunks"]

#: What a controller carries from one solve to the next that depends on the plant it
#: controlled (attribute -> its empty value): the last SQP's / dense QP's working set (time
#: index, rows, moves, set), the box SQP's active bounds (``box_sqp``: time index, moves,
#: set) and the Gauss-Newton preconditioners, built from the moments of the first solve
#: that needed them (with learning, a plant's posterior). Caches of plant-independent data
#: (condensed gains, factorised Hessians of the prior map) are kept.
WARM_STATE: dict[str, Callable[[], Any]] = {"_sqp_state": lambda: None,
                                            "_dense_ws": lambda: None,
                                            "_box_state": lambda: None,
                                            "_gn_precond": dict}

T = TypeVar("T")

#: the per-plant function of the running :func:`map_plants` (inherited by forked workers)
_RUN_ONE: Callable[[int], Any] | None = None

#: closed-loop label -> suffix of its metrics and closed_loop.h5 datasets
CONSTRAINED_SUFFIX = {"tightened": "", "untightened": "_untightened", "tightened_eps0": "_eps0"}


def true_parameter_batch(case: PDECase, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(ξ (n,), ν(ξ) (n,)): seeded true draws of the standard variable from its family's
    sampler (U[−1, 1]: ``rng.uniform(-1, 1, n)``; N(0, 1): ``rng.standard_normal(n)``);
    M > 1 (:func:`~pinnpce.pdes.base.uncertain_parameters`): (ξ (n, M), values (n, M))."""
    rng = np.random.default_rng(seed)
    parameters = uncertain_parameters(case)
    if len(parameters) > 1:  # M > 1: ξ (n, M) and the physical values (n, M), each in turn
        xi = np.stack([pce.get_family(p.pce_family).sampler(rng, (int(n),))
                       for p in parameters], axis=1)
        return xi, physical_parameters(case, xi)
    xi = pce.get_family(case.parameter.pce_family).sampler(rng, (int(n),))
    return xi, case.parameter.from_standard(xi)


def physical_parameters(case: PDECase, xi: np.ndarray) -> np.ndarray:
    """The plants' parameters: ν(ξ) ``(n,)`` of ``xi (n,)`` (M = 1), or the M physical values
    ``(n, M)`` of ``xi (n, M)`` in ``uncertain_parameters`` order (the plant's input)."""
    xi = np.asarray(xi, dtype=np.float64)
    if xi.ndim == 1:
        return case.parameter.from_standard(xi)
    first, further = parameter_values(uncertain_parameters(case), xi)
    return np.column_stack([first, *further.values()])


class PlantBatchViews:
    """Views of plant states simulated at the B true draws followed by the N_s Gauss nodes.

    Needs ``setup``, ``weights`` (N_s,) and ``xi_true`` (B,); states are (K + 1, B + N_s, n).
    """

    setup: SMPCSetup
    weights: np.ndarray
    xi_true: np.ndarray

    @property
    def n_true(self) -> int:
        return int(self.xi_true.shape[0])

    def reference_series(self) -> np.ndarray:
        """(K + 1, n) the tracking target at t_0..t_K."""
        return self.setup.reference(np.arange(self.setup.n_steps + 1))

    def node_states(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, N_s, n) plant states at the Gauss nodes (the last N_s of the batch)."""
        return states[:, self.n_true:]

    def true_states(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, B, n) plant states at the true draws."""
        return states[:, : self.n_true]

    def quadrature_mean(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, n) E over the nodes of ``states`` (K + 1, B + N_s, n)."""
        return np.einsum("kjn,j->kn", self.node_states(states), self.weights)

    def quadrature_std(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, n) the standard deviation over the nodes of ``states`` (K + 1, B + N_s, n)."""
        mean = self.quadrature_mean(states)
        var = np.einsum("kjn,j->kn", (self.node_states(states) - mean[:, None]) ** 2,
                        self.weights)
        return np.sqrt(np.maximum(var, 0.0))


def sweep_deltas(settings: SMPCSettings) -> list[float]:
    """The sorted distinct δ of ``smpc.chance.delta_sweep`` (each in (0, 1)); [] = no sweep."""
    values = settings.chance.delta_sweep
    out = sorted({float(d) for d in values})
    bad = [d for d in out if not 0.0 < d < 1.0]
    if bad:
        raise ValueError(f"smpc.chance.delta_sweep: every δ must lie in (0, 1), got {bad}; "
                         "e.g. delta_sweep: [0.01, 0.05, 0.1, 0.2]")
    return out


def reset_warm_state(controller: Any) -> None:
    """Drop the :data:`WARM_STATE` a controller holds, so that the next plant's loop does
    not depend on the plants run before it (nor on the batch's chunking)."""
    for name, empty in WARM_STATE.items():
        if name in vars(controller):
            setattr(controller, name, empty())


class PlantRunError(RuntimeError):
    """A plant of :func:`map_plants` failed in a worker process (names the plant)."""


def plant_chunks(n: int, processes: int, chunk: int | None = None) -> list[range]:
    """Consecutive index ranges covering 0..n−1: ``chunk`` plants each (default ⌈n / (4 P)⌉,
    P = ``processes``, so a slow chunk holds up at most a quarter of a worker's share)."""
    if isinstance(n, bool) or int(n) < 0:
        raise ValueError(f"plants: need n >= 0, got {n!r}")
    size = max(1, -(-int(n) // (4 * max(1, int(processes))))) if chunk is None else int(chunk)
    if size < 1:
        raise ValueError(f"plant chunk: need >= 1 plant per chunk, got {chunk!r}")
    return [range(start, min(start + size, int(n))) for start in range(0, int(n), size)]


def _init_worker() -> None:
    """One thread per worker: the pool's processes are the parallelism."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _run_chunk(indices: Sequence[int]) -> tuple[list[Any], int | None, str, str]:
    """(results, None, "", "") of the chunk's plants, or (partial, failing index,
    ``"Type: message"``, traceback)."""
    assert _RUN_ONE is not None, "map_plants: no per-plant function in this worker"
    out = []
    for index in indices:
        try:
            out.append(_RUN_ONE(int(index)))
        except Exception as err:  # noqa: BLE001 - sent back to the parent, which raises it
            return out, int(index), f"{type(err).__name__}: {err}", traceback.format_exc()
    return out, None, "", ""


def map_plants(run_one: Callable[[int], T], n: int, processes: int = 1,
               chunk: int | None = None, on_done: Callable[[int], None] | None = None
               ) -> list[T]:
    """[run_one(0), …, run_one(n − 1)], in plant order.

    ``processes`` ≤ 1: a plain loop in this process. Otherwise the plants are split into
    :func:`plant_chunks` (``chunk`` plants each) run by ``min(processes, chunks)`` workers
    forked at once, each with its fixed :func:`worker_chunks` (each inherits ``run_one`` and
    its set-up, sets torch to one thread and sends back only the results, which must
    pickle). ``run_one(p)`` must depend on p only
    (seeds per plant); then the results equal the in-process ones bitwise wherever a plant's
    arithmetic does not depend on its process's history (module docstring), and a given
    ``processes`` gives the same results in every run. ``on_done(k)``:
    called in this process as k more plants finish (a progress bar). A plant that raises
    raises :class:`PlantRunError` naming it, with the worker's traceback.
    """
    global _RUN_ONE
    if int(processes) <= 1 or int(n) <= 1:
        results = []
        for index in range(int(n)):
            results.append(run_one(index))
            if on_done is not None:
                on_done(1)
        return results
    chunks = plant_chunks(n, processes, chunk)
    _RUN_ONE = run_one
    try:
        parts = _run_fixed_workers(chunks, min(int(processes), len(chunks)), on_done)
    finally:
        _RUN_ONE = None
    return [result for part in parts for result in part]


def worker_chunks(n_chunks: int, workers: int) -> list[list[int]]:
    """The chunks each worker runs, in order: worker w gets chunks w, w + P, w + 2P, ...
    (P = ``workers``), a fixed assignment, so a plant's process history never depends on
    the scheduling."""
    return [list(range(w, int(n_chunks), int(workers))) for w in range(int(workers))]


def _worker_main(chunks: Sequence[range], first: Sequence[int], queue: Any) -> None:
    """A worker: its chunks in order, each result put on ``queue`` as (chunk number,
    results, failing index, summary, traceback); stops after a failing plant."""
    _init_worker()
    for number, indices in zip(first, chunks, strict=True):
        part, failed, summary, trace = _run_chunk(indices)
        queue.put((number, part, failed, summary, trace))
        if failed is not None:
            return


def _run_fixed_workers(chunks: list[range], workers: int,
                       on_done: Callable[[int], None] | None) -> list[list[Any]]:
    """The chunks' results in chunk order, from ``workers`` processes forked at once, each
    running its :func:`worker_chunks`; a failing plant raises :class:`PlantRunError`, a
    worker that dies without a result too."""
    if "fork" not in multiprocessing.get_all_start_methods():
        raise PlantRunError("map_plants: processes > 1 needs the fork start method (Linux/"
                            "macOS); run with --threads 1")
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    plan = worker_chunks(len(chunks), workers)
    procs = [context.Process(target=_worker_main, args=([chunks[c] for c in own], own, queue),
                             daemon=True) for own in plan]
    for proc in procs:  # all forked before any result comes back: the same history each
        proc.start()
    parts: list[list[Any] | None] = [None] * len(chunks)
    try:
        for _ in range(len(chunks)):
            number, part, failed, summary, trace = _next_result(queue, procs)
            parts[number] = part
            if on_done is not None:
                on_done(len(part))
            if failed is not None:
                raise PlantRunError(f"plant {failed}: {summary} (in a worker process; "
                                    f"its traceback:\n{trace.rstrip()})")
    finally:
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
            proc.join()
    return [part if part is not None else [] for part in parts]


def _next_result(queue: Any, procs: list[Any]) -> tuple:
    """The next chunk result from ``queue``; PlantRunError where every worker has ended
    (a worker killed, or out of memory) and none is left to send it."""
    while True:
        try:
            return queue.get(timeout=1.0)
        except queue_module.Empty:
            if not any(proc.is_alive() for proc in procs):
                codes = [proc.exitcode for proc in procs]
                raise PlantRunError(f"map_plants: the worker processes ended (exit codes "
                                    f"{codes}) before sending every chunk") from None
