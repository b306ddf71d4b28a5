"""Bad input to the SMPC problem builders and measurement models: a one-line ValueError naming it.

Each case was a silent wrong number (NaN accepted, a negative size giving an empty
array) or a raw TypeError/IndexError/AttributeError before.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.smpc.control.problem import (
    ChanceConstraints,
    InputSet,
    MoveBlocking,
    TrackingCost,
    measured_output_error,
    tightening_margin,
)
from pinnpce.smpc.estimation.measurement import (
    FullStateSensors,
    PointSensors,
    TaylorGreenSensors,
    check_noise_std,
    default_noise_std,
    estimate_state,
    fourier_correction,
)

ROWS = np.array([[1.0, 0.0], [0.0, -1.0]])
GRID = np.arange(8) / 8.0


@pytest.mark.parametrize(("call", "argument"), [
    (lambda: ChanceConstraints(ROWS, np.zeros(2), np.array([np.nan, 0.1])), "delta"),
    (lambda: ChanceConstraints(ROWS, np.zeros(2), np.full(3, 0.1)), "delta:"),
    (lambda: ChanceConstraints(ROWS, np.array([0.0, np.nan]), 0.1), "bounds:"),
    (lambda: ChanceConstraints([["a", "b"]], np.zeros(1), 0.1), "rows:"),
    (lambda: ChanceConstraints(np.array([[np.inf, 0.0]]), np.zeros(1), 0.1), "rows:"),
    (lambda: ChanceConstraints(ROWS, np.zeros(2), 0.1, tightened="no"), "tightened:"),
    (lambda: ChanceConstraints(ROWS, np.zeros(2), 0.1, labels=["a", "b"]), "labels:"),
    (lambda: ChanceConstraints(ROWS, np.zeros(2), 0.1, epsilon_p=1j), "epsilon_p:"),
    (lambda: InputSet(np.array([np.nan]), np.array([1.0])), "lower:"),
    (lambda: InputSet(None, np.array([1.0])), "lower:"),
    (lambda: InputSet(np.zeros(0), np.zeros(0)), "lower, upper:"),
    (lambda: TrackingCost(np.array([1.0, -1.0]), np.array([0.1])), "state_weight:"),
    (lambda: TrackingCost(np.ones(2), np.array([np.nan])), "input_weight:"),
    (lambda: TrackingCost(np.ones(2), np.ones(1), variance_weight=-0.5), "variance_weight:"),
    (lambda: TrackingCost(np.ones(2), np.ones(1), terminal_factor="1"), "terminal_factor:"),
    (lambda: TrackingCost(np.ones(2), np.ones(1)).time_weights(0), "n_steps:"),
    (lambda: MoveBlocking(0), "n_moves:"),
    (lambda: MoveBlocking(2.5), "n_moves:"),
    (lambda: MoveBlocking(2).matrix(-1), "n_steps:"),
    (lambda: tightening_margin(np.nan, np.ones(2), np.ones(2), 0.0), "delta:"),
    (lambda: tightening_margin(0.1, -np.ones(2), np.ones(2), 0.0), "std:"),
    (lambda: tightening_margin(0.1, np.ones(2), np.ones(3), 0.0), "delta, std, row_norm"),
    (lambda: measured_output_error("C", np.zeros((1, 1, 2)), np.zeros((1, 1, 2))), "rows:"),
    (lambda: measured_output_error(ROWS, [[[1, 2]], [[1]]], np.zeros((2, 1, 2))),
     "predicted:"),
    (lambda: FullStateSensors(-1), "n_state:"),
    (lambda: FullStateSensors(3).observe(np.ones(4)), "state:"),
    (lambda: FullStateSensors(3).measure(np.ones(3), 0.1, rng="abc"), "rng:"),
    (lambda: PointSensors(GRID, None, [0.5]), "length:"),
    (lambda: PointSensors(GRID, 1.0, "0.5"), "positions:"),
    (lambda: PointSensors(GRID, 1.0, [0.5], interpolation=["linear"]), "interpolation:"),
    (lambda: PointSensors(GRID, 1.0, [0.5]).observe(np.ones(7)), "state:"),
    (lambda: TaylorGreenSensors(np.array([0.0, np.nan]), np.arange(4.0)), "x, y:"),
    (lambda: TaylorGreenSensors(np.arange(4.0), np.arange(4.0)).measure(np.ones(2), 0.1,
                                                                         np.random.default_rng()),
     "state:"),
    (lambda: check_noise_std("0.1"), "noise_std:"),
    (lambda: check_noise_std(True), "noise_std:"),
    (lambda: default_noise_std([[1.0], [1.0, 2.0]]), "reference:"),
    (lambda: fourier_correction(-3, 1), "n:"),
    (lambda: estimate_state("blend", np.ones(3), np.ones(3), noise_std=0.1,
                            prediction_var=np.array([1.0, np.nan, 1.0])), "prediction_var:"),
    (lambda: estimate_state("measured", np.ones(3), np.array([1.0, np.nan, 1.0]),
                            noise_std=0.1), "prediction_mean:"),
    (lambda: estimate_state("offset", np.ones(3), np.ones(4), noise_std=0.1,
                            sensors=FullStateSensors(3)), "sensors:"),
    (lambda: estimate_state(np.array(["measured"]), np.ones(3), np.ones(3), noise_std=0.1),
     "unknown estimate"),
])
def test_bad_input_is_a_one_line_value_error_naming_it(call, argument) -> None:
    with pytest.raises(ValueError) as exc:
        call()
    message = str(exc.value)
    assert "\n" not in message and argument in message, message


def test_valid_input_still_builds_the_same_objects() -> None:
    constraints = ChanceConstraints(ROWS, np.zeros(2), 0.05, epsilon_p=np.array([0.1, 0.2]))
    np.testing.assert_allclose(constraints.error_margin(), [0.1, 0.2])
    box = InputSet(np.array([-np.inf]), np.array([np.inf]))  # an unbounded input is allowed
    assert box.clip(np.array([1e300]))[0] == 1e300
    assert MoveBlocking(None).moves(4) == 4 and MoveBlocking(np.int64(2)).moves(4) == 2
    assert FullStateSensors(np.int64(3)).n_state == 3
    diverged = FullStateSensors(2).observe(np.array([np.nan, 1.0]))  # the loop skips NaN
    assert np.isnan(diverged[0])
