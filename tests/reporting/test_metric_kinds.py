"""The wall-clock rule shared by the determinism and cluster checks."""

from __future__ import annotations

import pytest

from pinnpce.reporting.metric_kinds import deterministic_keys, is_wall_clock


@pytest.mark.parametrize("key", ["ns.pinn.train_seconds", "kdv.smpc.update_ms_median",
                                 "burgers.smpc.speedup_end_to_end_b", "x.val_wall_seconds",
                                 "x.solve_time", "burgers.smpc.break_even_loops_c",
                                 "NS.PINN.TRAIN_SECONDS", "kdv.timing.smpc_cpu_seconds",
                                 "kdv.smpc.loop_seconds_median"])
def test_times_and_what_is_derived_from_them_are_wall_clock(key: str) -> None:
    assert is_wall_clock(key)


@pytest.mark.parametrize("key", ["ns.pce.mean_rel_l2_max", "burgers.smpc.violation_rate",
                                 "kdv.smpc.rmse_controlled", "burgers.smpc.reproduction_loops",
                                 "burgers.actuators.m16.tracking_rel_l2_t1"])
def test_accuracy_risk_and_counts_are_deterministic(key: str) -> None:
    assert not is_wall_clock(key)


def test_deterministic_keys_drops_only_wall_clock() -> None:
    keys = ["a.pce.err", "a.pinn.train_seconds", "a.smpc.break_even_loops_a",
            "a.timing.train_cpu_seconds", "a.smpc.loop_seconds_median"]
    assert deterministic_keys(keys) == {"a.pce.err"}
