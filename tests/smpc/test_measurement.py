"""Sensors, seeded measurement noise and state estimates of the measured-state loop."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from pinnpce.pdes.navier_stokes import taylor_green_mode_amplitude
from pinnpce.smpc.estimation.measurement import (
    FullStateSensors,
    PointSensors,
    TaylorGreenSensors,
    default_noise_std,
    estimate_state,
    fourier_correction,
    plant_rng,
)

L, N = 4.0, 64
GRID = np.arange(N) * L / N


def test_plant_noise_is_reproducible_per_plant() -> None:
    first = [plant_rng(7, p).standard_normal(5) for p in range(64)]
    again = [plant_rng(7, p).standard_normal(5) for p in reversed(range(64))][::-1]
    np.testing.assert_array_equal(np.array(first), np.array(again))
    assert not np.allclose(first[0], first[1])
    assert not np.allclose(first[0], plant_rng(8, 0).standard_normal(5))
    sensors = FullStateSensors(N)
    z = np.sin(GRID)
    np.testing.assert_array_equal(sensors.measure(z, 0.01, plant_rng(1, 3)),
                                  sensors.measure(z, 0.01, plant_rng(1, 3)))
    with pytest.raises(ValueError, match="plant"):
        plant_rng(1, -1)


def test_default_noise_is_one_percent_of_the_reference_rms() -> None:
    reference = 2.0 * np.sin(np.linspace(0, 2 * np.pi, 1000, endpoint=False))
    assert default_noise_std(reference) == pytest.approx(0.01 * np.sqrt(2.0), rel=1e-12)
    with pytest.raises(ValueError, match="give noise_std explicitly"):
        default_noise_std(np.zeros(10))


@pytest.mark.parametrize("noise", [0.0, -0.1, np.nan, "a"])
def test_bad_noise_std_is_refused(noise: object) -> None:
    with pytest.raises(ValueError, match="noise_std: the measurement noise"):
        FullStateSensors(N).measure(np.zeros(N), noise, plant_rng(0, 0))  # type: ignore[arg-type]


def test_noise_has_the_requested_std() -> None:
    y = FullStateSensors(20_000).measure(np.zeros(20_000), 0.03, plant_rng(0, 0))
    assert np.std(y) == pytest.approx(0.03, rel=0.03)


def test_point_sensors_interpolate_linearly_and_nearest() -> None:
    positions = np.array([0.0, 0.03, 1.234, 3.99, 4.0])
    linear = PointSensors(GRID, L, positions)
    z = np.sin(2 * np.pi * GRID / L)
    exact = np.sin(2 * np.pi * positions / L)
    h = L / N
    assert np.max(np.abs(linear.observe(z) - exact)) <= (2 * np.pi / L) ** 2 * h**2 / 8 + 1e-15
    np.testing.assert_allclose(linear.matrix.sum(axis=1), 1.0)
    assert linear.matrix[-1, 0] == 1.0                  # x = L is x_0 (periodic)
    nearest = PointSensors(GRID, L, positions, interpolation="nearest")
    np.testing.assert_array_equal(np.argmax(nearest.matrix, axis=1), [0, 0, 20, 0, 0])
    coefficients = np.random.default_rng(0).normal(size=(4, N))
    np.testing.assert_allclose(linear.output_coefficients(coefficients),
                               coefficients @ linear.matrix.T)


@pytest.mark.parametrize("bad", [[-0.1], [4.01], [np.nan]])
def test_point_sensor_outside_the_domain_is_refused(bad: list) -> None:
    with pytest.raises(ValueError, match="positions: sensor position"):
        PointSensors(GRID, L, np.array(bad))


def test_point_sensors_refuse_a_non_uniform_grid_and_unknown_interpolation() -> None:
    with pytest.raises(ValueError, match="grid/length"):
        PointSensors(GRID**2, L, np.array([1.0]))
    with pytest.raises(ValueError, match="interpolation: unknown 'cubic'"):
        PointSensors(GRID, L, np.array([1.0]), interpolation="cubic")


def test_taylor_green_sensors_recover_the_amplitude_with_the_projected_noise() -> None:
    n = 16
    x = y = np.arange(n) * 2 * np.pi / n
    sensors = TaylorGreenSensors(x, y)
    velocity = sensors.velocity(np.array([0.8]))
    np.testing.assert_allclose(sensors.amplitude_of(velocity), [0.8], rtol=1e-14)
    np.testing.assert_allclose(
        taylor_green_mode_amplitude(velocity[:, :, None], x, y)[:, 0], [0.8], rtol=1e-14)
    rng = plant_rng(3, 0)
    draws = np.array([sensors.measure(np.array([0.8]), 0.05, rng)[0] for _ in range(4000)])
    assert np.mean(draws) == pytest.approx(0.8, abs=4 * sensors.output_noise_std(0.05) / 60)
    assert np.std(draws) == pytest.approx(sensors.output_noise_std(0.05), rel=0.05)
    # ‖φ‖² = Σ (sin²y cos²x + sin²x cos²y) = n²/2 on the n × n periodic grid
    assert sensors.output_noise_std(0.05) == pytest.approx(0.05 / np.sqrt(n * n / 2), rel=1e-12)


def test_measured_and_blend_estimates() -> None:
    rng = np.random.default_rng(1)
    truth = np.sin(GRID)
    prediction = truth + 0.005 * rng.standard_normal(N)     # unbiased, std 0.005
    y = truth + 0.01 * rng.standard_normal(N)
    measured, var = estimate_state("measured", y, prediction, noise_std=0.01)
    np.testing.assert_array_equal(measured, y)
    np.testing.assert_allclose(var, 1e-4)
    blended, bvar = estimate_state("blend", y, prediction, noise_std=0.01,
                                   prediction_var=np.full(N, 0.005**2))
    np.testing.assert_allclose(blended, prediction + 0.2 * (y - prediction), rtol=1e-12)
    np.testing.assert_allclose(bvar, 0.2 * 1e-4, rtol=1e-12)
    assert np.sqrt(np.mean((blended - truth) ** 2)) < np.sqrt(np.mean((y - truth) ** 2))
    trust_sensor, _ = estimate_state("blend", y, prediction, noise_std=0.01,
                                     prediction_var=np.full(N, np.inf))
    np.testing.assert_array_equal(trust_sensor, y)
    trust_model, _ = estimate_state("blend", y, prediction, noise_std=0.01,
                                    prediction_var=np.zeros(N))
    np.testing.assert_array_equal(trust_model, prediction)


def test_offset_estimate_recovers_a_smooth_correction() -> None:
    sensors = PointSensors(GRID, L, np.linspace(0.1, 3.9, 9))
    prediction = np.cos(2 * np.pi * GRID / L)
    basis = fourier_correction(N, 2)                                  # 5 fields, 9 sensors
    theta = np.array([0.1, -0.05, 0.02, 0.03, -0.01])
    truth = prediction + basis @ theta
    y = sensors.observe(truth)
    estimate, _ = estimate_state("offset", y, prediction, noise_std=1e-3, sensors=sensors,
                                 correction=basis)
    np.testing.assert_allclose(estimate, truth, atol=2e-3)   # linear interpolation error only
    shifted = estimate_state("offset", sensors.observe(prediction) + 0.2, prediction,
                             noise_std=1e-3, sensors=sensors)[0]
    np.testing.assert_allclose(shifted, prediction + 0.2, atol=1e-12)   # the constant default
    with pytest.raises(ValueError, match="not identifiable"):
        estimate_state("offset", y, prediction, noise_std=1e-3, sensors=sensors,
                       correction=fourier_correction(N, 6))


def test_bad_estimate_input_is_refused() -> None:
    z = np.zeros(N)
    with pytest.raises(ValueError, match="smpc.measurement.estimate: unknown estimate 'kalman'"):
        estimate_state("kalman", z, z, noise_std=0.1)
    with pytest.raises(ValueError, match="measurement: non-finite"):
        estimate_state("measured", np.full(N, np.nan), z, noise_std=0.1)
    with pytest.raises(ValueError, match="prediction_var"):
        estimate_state("blend", z, z, noise_std=0.1)
    with pytest.raises(ValueError, match="sensors"):
        estimate_state("offset", z, z, noise_std=0.1)


NEW_MODULES = ["control/chance_quantile", "estimation/measurement", "prediction/reprojection",
               "estimation/xi_posterior"]


@pytest.mark.parametrize("name", NEW_MODULES)
def test_new_modules_import_no_torch_and_no_upper_layer(name: str) -> None:
    source = Path(__file__).parents[2] / "src" / "pinnpce" / "smpc" / f"{name}.py"
    imported = set()
    for node in ast.walk(ast.parse(source.read_text())):
        if isinstance(node, ast.Import):
            imported.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module == "pinnpce":
            imported.update(f"pinnpce.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module)
    allowed = ("numpy", "scipy", "pinnpce.pce", "pinnpce.pdes", "pinnpce.smpc.", "__future__",
               "dataclasses", "functools", "math", "typing", "collections", "logging")
    assert imported and all(module.startswith(allowed) for module in imported), imported
