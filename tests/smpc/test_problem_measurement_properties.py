"""Property tests of the SMPC problem builders and measurement models: ValueError or a result.

Arguments mix valid draws with junk (None, strings, NaN/inf, complex, ragged lists,
wrong shapes, negative or zero sizes). A call must either raise a one-line
ValueError that starts with the name of an argument, or return a result that passes
a closed-form check (the Gaussian back-off has tail probability δ, a clipped input
lies in its box, the cost's gradients match finite differences, the measured
ε_P is the brute-force maximum, interpolating sensors reproduce constants and
grid values, an offset estimate recovers an offset state). Any other exception
fails. Derandomized.
"""

from __future__ import annotations

import re

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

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
    plant_rng,
)

SETTINGS = settings(max_examples=50, deadline=None, derandomize=True, database=None)

JUNK = st.one_of(
    st.none(), st.text(max_size=3), st.sampled_from([float("nan"), float("inf"), -1.0, 0.0]),
    st.integers(-5, 0), st.booleans(), st.just([1.0, [2.0]]), st.just(1 + 1j),
    st.just(np.array([1.0, 1j])), st.just(np.ones((2, 3, 4))), st.just({}), st.just(object()),
)


def value_error_or(call, *arguments: str):
    """``call()``'s result, or ``None`` after checking a one-line ValueError naming an argument."""
    try:
        return call()
    except ValueError as exc:
        message = str(exc)
        assert "\n" not in message, message
        assert any(re.search(rf"\b{re.escape(name)}\b", message) for name in arguments), message
        return None


def _vector(size: int) -> st.SearchStrategy:
    return st.lists(st.floats(-3, 3), min_size=size, max_size=size).map(np.array)


@SETTINGS
@given(st.one_of(st.floats(1e-4, 0.5), JUNK), st.one_of(_vector(3).map(np.abs), JUNK),
       st.one_of(st.floats(0, 2), JUNK))
def test_the_gaussian_back_off_has_tail_probability_delta(delta, std, epsilon_p) -> None:
    row_norm = np.array([1.0, 2.0, 0.5])
    margin = value_error_or(lambda: tightening_margin(delta, std, row_norm, epsilon_p),
                            "delta", "std", "row_norm", "epsilon_p")
    if margin is None:
        return
    assert margin.shape == (3,)
    error_part = row_norm * float(epsilon_p)
    sigma = np.asarray(std)
    spread = sigma > 1e-3
    np.testing.assert_allclose(norm.sf((margin - error_part)[spread] / sigma[spread]),
                               float(delta), rtol=1e-9)


@SETTINGS
@given(st.one_of(st.just("ok"), st.sampled_from(["rows", "bounds", "delta", "epsilon_p"])),
       JUNK, st.sampled_from(["gaussian", "cantelli"]), st.floats(1e-3, 0.4),
       st.integers(0, 2**31 - 1))
def test_chance_constraints_are_refused_or_give_the_stated_margins(slot, junk, kind, delta,
                                                                   seed) -> None:
    rng = np.random.default_rng(seed)
    arguments = {"rows": rng.standard_normal((3, 4)), "bounds": rng.standard_normal(3),
                 "delta": np.full(3, delta), "epsilon_p": np.abs(rng.standard_normal(3))}
    if slot != "ok":
        arguments[slot] = junk
    built = value_error_or(lambda: ChanceConstraints(**arguments, quantile_kind=kind),
                           "rows", "bounds", "delta", "epsilon_p", "epsilon_P")
    if built is None:
        assert slot != "ok"
        return
    rows = np.atleast_2d(np.asarray(arguments["rows"], dtype=float))
    eps = np.broadcast_to(np.asarray(arguments["epsilon_p"], dtype=float), (rows.shape[0],))
    np.testing.assert_allclose(built.error_margin(), np.linalg.norm(rows, axis=1) * eps)
    kappa = built.quantile()
    d = built.delta_rows
    expected = norm.ppf(1 - d) if kind == "gaussian" else np.sqrt((1 - d) / d)
    np.testing.assert_allclose(kappa, expected, rtol=1e-12)


@SETTINGS
@given(st.one_of(_vector(2), st.just(np.array([-np.inf, 0.0])), JUNK),
       st.one_of(_vector(2).map(lambda v: np.abs(v) + 3.0), JUNK), _vector(2))
def test_input_sets_are_refused_or_clip_into_the_box(lower, upper, v) -> None:
    box = value_error_or(lambda: InputSet(lower, upper), "lower", "upper", "input bounds")
    if box is None:
        return
    clipped = box.clip(v)
    assert np.all(clipped >= np.asarray(lower)) and np.all(clipped <= np.asarray(upper))
    np.testing.assert_array_equal(box.clip(clipped), clipped)
    inside = (v >= np.asarray(lower)) & (v <= np.asarray(upper))
    np.testing.assert_array_equal(clipped[inside], v[inside])


@SETTINGS
@given(st.one_of(_vector(2).map(np.abs), JUNK), st.one_of(st.floats(0, 3), JUNK),
       st.one_of(st.floats(0, 2), JUNK), st.integers(0, 2**31 - 1))
def test_tracking_costs_are_refused_or_have_exact_gradients(state_weight, variance_weight,
                                                           terminal, seed) -> None:
    cost = value_error_or(lambda: TrackingCost(state_weight, np.array([0.3]), variance_weight,
                                               terminal),
                          "state_weight", "variance_weight", "terminal_factor")
    if cost is None:
        return
    rng = np.random.default_rng(seed)
    mean, dev = rng.standard_normal((3, 2)), rng.standard_normal((3, 2, 2))
    reference, v = rng.standard_normal((3, 2)), rng.standard_normal((3, 1))
    value, d_mean, d_dev, d_v = cost.evaluate(mean, dev, reference, v)
    assert value >= 0 and np.isclose(value, sum(cost.parts(mean, dev, reference, v).values()))
    step = 1e-6
    for array, grad in ((mean, d_mean), (dev, d_dev), (v, d_v)):
        index = tuple(rng.integers(0, s) for s in array.shape)
        moved = array.copy()
        moved[index] += step
        args = [moved if a is array else a for a in (mean, dev, reference, v)]
        slope = (cost.evaluate(*args)[0] - value) / step
        assert abs(slope - grad[index]) <= 1e-4 * (1 + abs(grad[index]))


@SETTINGS
@given(st.one_of(st.none(), st.integers(1, 6), JUNK), st.one_of(st.integers(1, 8), JUNK))
def test_move_blocking_is_refused_or_holds_the_last_move(n_moves, n_steps) -> None:
    blocking = value_error_or(lambda: MoveBlocking(n_moves), "n_moves")
    if blocking is None:
        return
    b = value_error_or(lambda: blocking.matrix(n_steps), "n_steps")
    if b is None:
        return
    moves = n_steps if n_moves is None else min(n_moves, n_steps)
    assert b.shape == (n_steps, moves) and np.all(b.sum(axis=1) == 1.0)
    theta = np.arange(1.0, moves + 1)
    np.testing.assert_array_equal(b @ theta, theta[np.minimum(np.arange(n_steps), moves - 1)])


@SETTINGS
@given(st.sampled_from(["ok", "rows", "predicted", "reference"]), JUNK,
       st.booleans(), st.integers(0, 2**31 - 1))
def test_measured_output_error_is_refused_or_the_brute_force_maximum(slot, junk, translations,
                                                                     seed) -> None:
    rng = np.random.default_rng(seed)
    arguments = {"rows": rng.standard_normal((2, 5)), "predicted": rng.standard_normal((3, 4, 5)),
                 "reference": rng.standard_normal((3, 4, 5))}
    if slot != "ok":
        arguments[slot] = junk
    eps = value_error_or(lambda: measured_output_error(**arguments, translations=translations),
                         "rows", "predicted", "reference", "epsilon_P", "epsilon")
    if eps is None:
        assert slot != "ok"
        return
    c, diff = arguments["rows"], arguments["predicted"] - arguments["reference"]
    shifts = range(5) if translations else [0]
    brute = [max(abs(c[j] @ np.roll(diff[i, k], r)) for i in range(3) for k in range(4)
                 for r in shifts) / np.linalg.norm(c[j]) for j in range(2)]
    np.testing.assert_allclose(eps, brute, rtol=1e-12)


@SETTINGS
@given(st.one_of(st.integers(4, 16), JUNK), st.one_of(st.floats(0.5, 10), JUNK),
       st.one_of(st.lists(st.floats(0, 1), min_size=1, max_size=4), JUNK),
       st.sampled_from(["linear", "nearest", "cubic", None]), st.floats(-2, 2))
def test_point_sensors_are_refused_or_interpolate(n, length, fractions, interpolation,
                                                  level) -> None:
    real_length = isinstance(length, float) and np.isfinite(length) and length > 0
    period = length if real_length else 1.0
    valid_n = isinstance(n, int) and not isinstance(n, bool) and n > 0
    grid = np.arange(n) * (period / n) if valid_n else n
    drawn = isinstance(fractions, list) and all(isinstance(f, float) for f in fractions)
    positions = np.asarray(fractions) * period if drawn else fractions
    sensors = value_error_or(lambda: PointSensors(grid, length, positions, interpolation),
                             "grid", "length", "positions", "interpolation")
    if sensors is None:
        return
    h = sensors.matrix
    assert h.shape == (np.size(positions), n) and np.all(h >= 0)
    np.testing.assert_allclose(h.sum(axis=1), 1.0)
    np.testing.assert_allclose(sensors.observe(np.full(n, level)), level)
    at_grid = PointSensors(sensors.grid, sensors.length, sensors.grid[:3], interpolation)
    z = np.arange(n, dtype=float)
    np.testing.assert_allclose(at_grid.observe(z), z[:3], atol=1e-12)
    bad = value_error_or(lambda: sensors.observe(np.ones(n + 1)), "state")
    assert bad is None


@SETTINGS
@given(st.sampled_from(["measured", "blend", "offset", "kalman", None]),
       st.sampled_from(["ok", "measurement", "prediction_mean", "prediction_var", "noise_std",
                        "correction", "sensors"]), JUNK,
       st.integers(0, 2**31 - 1))
def test_state_estimates_are_refused_or_consistent(kind, slot, junk, seed) -> None:
    rng = np.random.default_rng(seed)
    n = 6
    m = rng.standard_normal(n)
    offset = 0.7
    arguments = {"measurement": m + offset, "prediction_mean": m, "noise_std": 0.1,
                 "prediction_var": np.abs(rng.standard_normal(n)),
                 "sensors": FullStateSensors(n), "correction": None}
    if slot != "ok":
        arguments[slot] = junk
    result = value_error_or(lambda: estimate_state(kind, **arguments), "kind", "estimate",
                            "measurement", "prediction_mean", "prediction_var", "noise_std",
                            "correction", "sensors")
    if result is None:
        return
    estimate, variance = result
    y, sigma = np.asarray(arguments["measurement"]), float(arguments["noise_std"])
    assert estimate.shape == variance.shape == (n,) and np.all(variance >= 0)
    if kind == "measured":
        np.testing.assert_array_equal(estimate, y)
    elif kind == "blend":
        lo, hi = np.minimum(m, y), np.maximum(m, y)
        assert np.all(estimate >= lo - 1e-12) and np.all(estimate <= hi + 1e-12)
        assert np.all(variance <= sigma**2 * (1 + 1e-12))
    elif arguments["correction"] is None:  # offset with the constant field: exact
        np.testing.assert_allclose(estimate, y, atol=1e-12)
        np.testing.assert_allclose(variance, sigma**2 / n)


@SETTINGS
@given(st.one_of(st.floats(1e-6, 10), JUNK), st.one_of(st.integers(4, 32), JUNK),
       st.one_of(st.integers(0, 2), JUNK), st.one_of(st.integers(0, 10**6), JUNK),
       st.one_of(st.integers(0, 100), JUNK))
def test_noise_rng_and_correction_helpers_are_refused_or_exact(noise_std, n, modes, seed,
                                                               plant) -> None:
    sigma = value_error_or(lambda: check_noise_std(noise_std), "noise_std")
    if sigma is not None:
        assert sigma == float(noise_std) and sigma > 0
        reference = np.full(7, 3.0)
        assert np.isclose(default_noise_std(reference, 0.01), 0.03)
    assert value_error_or(lambda: default_noise_std(np.zeros(3)), "reference") is None
    basis = value_error_or(lambda: fourier_correction(n, modes), "n", "modes")
    if basis is not None:
        assert basis.shape == (n, 2 * modes + 1)
        if 2 * modes < n:  # the discrete Fourier columns are orthogonal
            gram = basis.T @ basis
            np.testing.assert_allclose(gram, np.diag(np.diag(gram)), atol=1e-9)
    generator = value_error_or(lambda: plant_rng(seed, plant), "seed", "plant")
    if generator is not None:
        assert generator.standard_normal() == plant_rng(seed, plant).standard_normal()


@SETTINGS
@given(st.one_of(st.integers(2, 12), JUNK), st.floats(-2, 2), st.floats(1e-3, 0.5),
       st.one_of(st.integers(0, 2**31), JUNK))
def test_taylor_green_sensors_are_refused_or_recover_the_amplitude(n, amplitude, noise_std,
                                                                   seed) -> None:
    def build() -> TaylorGreenSensors:
        grid = np.arange(n) * (2 * np.pi / n) if isinstance(n, int) and n > 0 else n
        return TaylorGreenSensors(grid, grid)

    sensors = value_error_or(build, "x", "y")
    if sensors is None:
        return
    np.testing.assert_allclose(sensors.amplitude_of(sensors.velocity(np.array(amplitude))),
                               amplitude, atol=1e-12)
    rng = seed if not isinstance(seed, int) or isinstance(seed, bool) else np.random.default_rng(
        seed)
    measured = value_error_or(lambda: sensors.measure(np.array([amplitude]), noise_std, rng),
                              "rng", "state")
    if measured is not None:
        assert measured.shape == (1,) and np.isfinite(measured[0])
        assert abs(measured[0] - amplitude) < 8 * sensors.output_noise_std(noise_std)
