"""The Taylor–Green amplitude plant with M = 2 uncertain parameters (ν, A_0): each plant starts
at its own A_0 and takes the exact step of eq. NS_amplitude; M = 1 is unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes.navier_stokes import TaylorGreen
from pinnpce.smpc.experiments.builders import amplitude_plant
from pinnpce.smpc.experiments.plant_batch import true_parameter_batch
from pinnpce.smpc.loops.plant import AmplitudePlant


def exact_trajectory(nu: np.ndarray, a0: np.ndarray, inputs: np.ndarray, dt: float
                     ) -> np.ndarray:
    """(K, B) the closed form of A' = −2νA + a from A(0) = A_0, the input held per step:
    A_k = A_0 e^{−2ν t_k} + Σ_l a_l e^{−2ν (t_k − t_{l+1})} (1 − e^{−2νΔt})/(2ν)."""
    out = np.empty((len(inputs), nu.size))
    gain = (1.0 - np.exp(-2.0 * nu * dt)) / (2.0 * nu)
    for k in range(1, len(inputs) + 1):
        forced = sum(a * np.exp(-2.0 * nu * (k - 1 - l) * dt) * gain
                     for l, a in enumerate(inputs[:k]))
        out[k - 1] = a0 * np.exp(-2.0 * nu * k * dt) + forced
    return out


def test_m2_plants_start_at_their_own_amplitude_and_step_exactly() -> None:
    case = TaylorGreen(amplitude_range=(0.9, 1.1))
    _, values = true_parameter_batch(case, 6, seed=3)               # (6, 2): (ν, A_0)
    assert values.shape == (6, 2) and np.ptp(values[:, 1]) > 0.05
    dt = 0.1
    plant = amplitude_plant(case, values, dt)
    np.testing.assert_array_equal(plant.states()[:, 0], values[:, 1])
    np.testing.assert_array_equal(plant.nu, values[:, 0])
    inputs = np.array([0.05, -0.1, 0.0, 0.1, 0.02])
    states = plant.advance(inputs[:, None])                          # (K, B, 1)
    np.testing.assert_allclose(states[..., 0],
                               exact_trajectory(values[:, 0], values[:, 1], inputs, dt),
                               rtol=1e-13, atol=1e-15)
    plant.reset()                                                    # back to each A_0
    np.testing.assert_array_equal(plant.states()[:, 0], values[:, 1])
    one = amplitude_plant(case, values[2:3], dt)                     # one plant of the batch
    np.testing.assert_array_equal(one.advance(inputs[:, None])[:, 0], states[:, 2])


def test_m1_plant_is_the_plant_from_the_fixed_amplitude() -> None:
    nu = np.array([0.008, 0.01, 0.012])
    inputs = np.array([[0.1], [-0.05], [0.0]])
    plant = amplitude_plant(TaylorGreen(), nu, 0.1)
    np.testing.assert_array_equal(plant.states()[:, 0], np.ones(3))
    np.testing.assert_array_equal(plant.advance(inputs),
                                  AmplitudePlant(nu, 0.1).advance(inputs))
    fixed = amplitude_plant(TaylorGreen(amplitude=1.2), nu, 0.1)     # pde.amplitude, no range
    np.testing.assert_array_equal(fixed.states()[:, 0], np.full(3, 1.2))


def test_amplitude_plant_refuses_other_parameter_shapes() -> None:
    with pytest.raises(ValueError, match=r"\(B,\) or \(B, 2\)"):
        AmplitudePlant(np.ones((4, 3)), 0.1)
    with pytest.raises(ValueError, match="one per plant"):
        AmplitudePlant(np.ones(4), 0.1, initial=np.ones(3))
    with pytest.raises(ValueError, match=r"ns\.pde: the amplitude plant"):
        amplitude_plant(TaylorGreen(), np.ones((4, 2)), 0.1)
