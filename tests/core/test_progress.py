"""Progress lines with an ETA in the log, and the one-line stage summary."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from pinnpce.cli import summary_line
from pinnpce.progress import Progress, format_seconds
from pinnpce.solvers import monte_carlo_moments


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_eta_is_the_mean_rate_so_far_and_lines_come_every_tenth(
        caplog: pytest.LogCaptureFixture) -> None:
    clock = FakeClock()
    with caplog.at_level(logging.INFO, logger="pinnpce"):
        bar = Progress(100, "train burgers", "step", terminal=False, clock=clock,
                       log_seconds=1e9)
        for _ in range(40):
            clock.now += 0.5
            bar.update(1, loss=3.0e-3)
        assert bar.eta() == pytest.approx(20.0 * 60 / 40)   # 20 s for 40 steps, 60 left
        bar.close()
        bar.close()  # idempotent
    lines = [r.getMessage() for r in caplog.records]
    assert lines[:4] == [f"train burgers: {k}/100 step ({k} %), {k / 2:.1f} s elapsed, "
                         f"ETA {(100 - k) / 2:.1f} s, loss=3.000e-03" for k in (10, 20, 30, 40)]
    assert lines[4] == "train burgers: done 40/100 step in 20.0 s, 2 step/s"
    assert len(lines) == 5


def test_a_slow_loop_logs_by_time_and_a_resumed_one_counts_its_own_rate(
        caplog: pytest.LogCaptureFixture) -> None:
    clock = FakeClock()
    with caplog.at_level(logging.INFO, logger="pinnpce"):
        bar = Progress(1000, "validate kdv MC pinn", "sample", initial=500, terminal=False,
                       clock=clock, log_seconds=60.0)
        clock.now += 61.0
        bar.update(1)
    assert caplog.records[0].getMessage().startswith(
        "validate kdv MC pinn: 501/1000 sample (50 %), 1 min 01 s elapsed, ETA 8 h 27 min")


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"total": 0}, "total must be a positive integer"),
    ({"total": 2.5}, "total must be a positive integer"),
    ({"total": 10, "log_fraction": 0}, "log_fraction"),
    ({"total": 10, "log_seconds": -1}, "log_seconds"),
])
def test_bad_progress_arguments_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Progress(desc="x", terminal=False, **kwargs)


def test_format_seconds() -> None:
    assert [format_seconds(s) for s in (0.04, 59.96, 60, 3599, 3600, 7322)] == [
        "0.0 s", "60.0 s", "1 min 00 s", "59 min 59 s", "1 h 00 min", "2 h 02 min"]
    assert format_seconds(float("nan")) == "?"


def test_monte_carlo_counts_into_a_larger_progress_without_closing_it() -> None:
    bar = Progress(3000, "two runs", "sample", terminal=False)
    for seed in (0, 1):
        monte_carlo_moments(lambda xi: np.sin(xi), n_samples=1500, seed=seed, chunk=400,
                            progress=bar)
    assert bar.done == 3000 and not bar._closed
    bar.close()


def test_a_loop_shorter_than_quiet_seconds_logs_only_its_closing_line(
        caplog: pytest.LogCaptureFixture) -> None:
    """quiet_seconds: no ETA line before that much wall time (a closed loop of 0.5 s logs one
    line, not ten); after it, the lines come as usual."""
    clock = FakeClock()
    with caplog.at_level(logging.INFO, logger="pinnpce"):
        bar = Progress(100, "closed loop", "step", terminal=False, clock=clock,
                       quiet_seconds=5.0, log_seconds=1e9)
        for _ in range(100):
            clock.now += 0.01
            bar.update(1)
        bar.close()
        slow = Progress(10, "slow loop", "step", terminal=False, clock=clock, quiet_seconds=5.0,
                        log_seconds=1e9)
        for _ in range(10):
            clock.now += 1.0
            slow.update(1)
        slow.close()
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0] == "closed loop: done 100/100 step in 1.0 s, 100 step/s"
    assert [line.split(":")[1].split(" step")[0] for line in lines[1:-1]] == [
        " 5/10", " 6/10", " 7/10", " 8/10", " 9/10", " 10/10"]


def test_the_summary_line_leaves_timings_out_of_the_headline() -> None:
    metrics = {"burgers.pinn.train_seconds": 158.2, "burgers.pinn.val_rel_l2": 0.0165,
               "burgers.pinn.final_loss": 2.5e-4, "burgers.pinn.steps": 3429.0}
    line = summary_line("train", "burgers", 158.24, 150.2, metrics)
    assert line == ("pinnpce train burgers: done in 2 min 38 s wall, 2 min 30 s CPU; "
                    "4 metrics: burgers.pinn.val_rel_l2 = 0.0165, "
                    "burgers.pinn.final_loss = 0.00025")
    smpc = {"ns.smpc.constrained_solve_ms_median": 5.6, "ns.smpc.n_updates": 50.0,
            "ns.smpc.violation_rate": 0.0, "ns.smpc.tracking_error": 1e-7,
            "ns.smpc.control_max": 0.1, "ns.smpc.solve_ms_median": 0.2}
    assert summary_line("smpc", "ns", 1.0, 1.0, smpc).endswith(
        "6 metrics: ns.smpc.tracking_error = 1e-07, ns.smpc.violation_rate = 0, "
        "ns.smpc.control_max = 0.1")
    assert summary_line("figures", None, 1.0, 0.5, {}) == (
        "pinnpce figures: done in 1.0 s wall, 0.5 s CPU; 0 metrics")
