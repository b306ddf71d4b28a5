"""The plant batch split over worker processes: the same loops bitwise, errors name the plant."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from pinnpce.config import load_config
from pinnpce.pdes import CASES, get_case
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.experiment import BatchRun, run_batch
from pinnpce.smpc.experiments.feedback import measurement_model
from pinnpce.smpc.experiments.plant_batch import (
    PlantRunError,
    map_plants,
    plant_chunks,
    worker_chunks,
)
from pinnpce.smpc.experiments.settings import SMPCSettings

CONFIG = Path(__file__).resolve().parents[2] / "config"

#: the per-plant arrays of a loop compared bitwise
LOOP_ARRAYS = ("inputs", "states", "predicted_mean", "predicted_std", "costs", "slack",
               "estimate_error", "posterior_mean", "posterior_std", "posterior_ess",
               "posterior_event", "backoff_first", "backoff_mean", "backoff_noise",
               "backoff_epsilon")


def _quick_settings(case: str) -> SMPCSettings:
    """The quick config's smpc section of ``case``, shortened to 12 steps, ε_P a number."""
    config = load_config([CONFIG / "config.yaml", CONFIG / "quick.yaml"], known_cases=CASES)
    section = dict(config[case]["smpc"])
    section.update(n_steps=12, n_true=5)
    section["chance"] = dict(section["chance"], epsilon_p=0.01, enabled=True)
    return SMPCSettings.from_section(section, f"{case}.smpc")


@pytest.mark.parametrize("name", ["burgers", "ns", "allen_cahn"])
def test_processes_and_chunks_give_the_same_loops_bitwise(name: str, request) -> None:
    """1 process, then 2 processes in chunks of 1 and of 3: every plant's loop the same
    (Burgers: the SQP route; NS: the dense QP route with its carried working set)."""
    fields = request.getfixturevalue(f"{name}_fields")
    case = get_case(name)
    settings = _quick_settings(name)
    setup = build_setup(case, fields, settings, epsilon_p=0.01 if name == "burgers" else 1e-3,
                        with_constraints=True)
    assert setup.constraints is not None
    model = measurement_model(case, fields, settings, setup, model_error_std=0.01)
    assert model.learning
    nu = case.parameter.from_standard(np.array([-0.8, -0.3, 0.1, 0.5, 0.9]))
    ids = np.arange(nu.size)
    runs = [run_batch(case, setup, model, nu, ids, 7, fields)]
    for chunk in (1, 3):
        runs.append(run_batch(case, setup, model, nu, ids, 7, fields,
                                       processes=2, chunk=chunk))
    reference = runs[0]
    assert len(reference.loops) == nu.size
    assert np.ptp(reference.states()[-1, :, 0]) > 0           # the plants differ
    # the in-process batch again, in another order of plants: the same loop per plant
    again = run_batch(case, setup, model, nu[::-1], ids[::-1], 7, fields)
    runs.append(BatchRun(again.loops[::-1]))
    for run in runs[1:]:
        assert len(run.loops) == nu.size
        for p, (one, other) in enumerate(zip(reference.loops, run.loops, strict=True)):
            for name in LOOP_ARRAYS:
                np.testing.assert_array_equal(getattr(one, name), getattr(other, name),
                                              err_msg=f"plant {p}: {name}")
            assert one.statuses == other.statuses and one.routes == other.routes


def _fails_at_two(p: int) -> int:
    if p == 2:
        raise FloatingPointError("diverged")
    return p * p


def test_map_plants_keeps_order_and_names_a_failing_plant() -> None:
    assert map_plants(lambda p: p * p, 7, processes=2, chunk=2) == [p * p for p in range(7)]
    assert map_plants(lambda p: p + 1, 3, processes=1) == [1, 2, 3]
    failed = r"^plant 2: FloatingPointError: diverged \(in a worker"
    with pytest.raises(PlantRunError, match=failed):
        map_plants(_fails_at_two, 5, processes=2, chunk=1)


def test_plant_chunks_cover_the_batch_in_order() -> None:
    chunks = plant_chunks(10, 2)
    assert [i for part in chunks for i in part] == list(range(10))
    assert [len(c) for c in plant_chunks(5, 2, chunk=3)] == [3, 2]
    with pytest.raises(ValueError, match="chunk"):
        plant_chunks(5, 2, chunk=0)


def test_worker_chunks_is_a_fixed_round_robin() -> None:
    assert worker_chunks(7, 2) == [[0, 2, 4, 6], [1, 3, 5]]
    assert worker_chunks(3, 4) == [[0], [1], [2], []]
    assert sorted(c for own in worker_chunks(11, 3) for c in own) == list(range(11))


#: plants this process has run: a result that depends on the process's history
_SEEN: list[int] = []


def _history_sensitive(p: int) -> tuple[int, tuple[int, ...]]:
    _SEEN.append(p)
    return p, tuple(_SEEN)


def test_split_plants_see_the_same_process_history_in_every_run() -> None:
    """A plant's result that depends on what its process ran before (as the discretized
    map's FFT path does at round-off) is the same in every run: each worker runs its fixed
    chunks in order, whatever the scheduling."""
    _SEEN.clear()
    runs = [map_plants(_history_sensitive, 10, processes=2, chunk=2) for _ in range(3)]
    assert runs[0] == runs[1] == runs[2]
    assert [p for p, _ in runs[0]] == list(range(10))
    # worker 0 runs chunks 0, 2, 4 (plants 0-1, 4-5, 8-9), worker 1 chunks 1, 3
    assert runs[0][5][1] == (0, 1, 4, 5) and runs[0][3][1] == (2, 3)
    assert _SEEN == []  # the parent ran none of them


def _dies_at_three(p: int) -> int:
    if p == 3:
        os._exit(3)  # a worker killed (out of memory, a signal): no result, no traceback
    return p


def test_a_worker_that_dies_without_a_result_is_an_error_not_a_hang() -> None:
    with pytest.raises(PlantRunError, match="worker processes ended"):
        map_plants(_dies_at_three, 6, processes=2, chunk=1)
