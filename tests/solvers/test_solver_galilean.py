"""Uniform control = mean shift + translation: u = s(t) + ũ(x − X(t), t), s' = U, X' = c·s """

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import get_case
from pinnpce.solvers import SpectralSolver1D, fourier_shift

# (case, ν, nx, dt, switch times, input values U_k on [τ_k, τ_{k+1}))
SETUPS = {
    "burgers": (0.01, 256, 0.01, [0.0, 1.0, 2.5, 4.0], [0.08, -0.05, 0.03, 0.0]),
    "kdv": (1.0, 256, 0.005, [0.0, 0.5, 1.2], [0.05, -0.04, 0.02]),
}


def piecewise_input(switch: list[float], values: list[float]):
    breaks = np.asarray(switch)

    def control(t: float) -> float:  # 1e-9 guards the step start times against rounding
        return float(values[np.searchsorted(breaks, t + 1e-9, side="right") - 1])

    return control


def shift_and_phase(t: np.ndarray, switch: list[float], values: list[float], c: float):
    """s(t) = ∫U and X(t) = c ∫s, exact for piecewise-constant U (s piecewise linear)."""
    fine = np.union1d(np.linspace(0.0, t[-1], 4001), np.asarray(switch))
    control = piecewise_input(switch, values)
    rate = np.array([control(tau) for tau in fine[:-1]])
    s = np.concatenate([[0.0], np.cumsum(rate * np.diff(fine))])
    x_shift = c * np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(fine))])
    return np.interp(t, fine, s), np.interp(t, fine, x_shift)


@pytest.mark.parametrize("name", ["burgers", "kdv"])
def test_forced_solution_is_shifted_unforced_solution(name: str) -> None:
    case = get_case(name)
    nu, nx, dt, switch, values = SETUPS[name]
    solver = SpectralSolver1D(case, nx, dt)
    u0 = case.initial_condition(solver.x, nu=nu)["u"][None, :]
    t = np.linspace(0.0, case.T, 21)
    unforced = solver.solve(u0, nu, t)[0]
    forced = solver.solve(u0, nu, t, forcing=piecewise_input(switch, values))[0]
    s, x_shift = shift_and_phase(t, switch, values, case.galilean_speed)
    predicted = s[:, None] + fourier_shift(unforced, case.lengths[0], x_shift)
    assert np.abs(x_shift).max() > 0.05  # the identity is exercised, not trivially true
    assert np.abs(forced - predicted).max() < 1e-8


def test_fourier_shift_is_exact_for_trigonometric_polynomials() -> None:
    x = np.arange(32) * (3.0 / 32)
    f = np.sin(2 * np.pi * x / 3) + 0.5 * np.cos(6 * np.pi * x / 3)
    shifted = fourier_shift(f[None, :], 3.0, np.array([0.37]))[0]
    exact = np.sin(2 * np.pi * (x - 0.37) / 3) + 0.5 * np.cos(6 * np.pi * (x - 0.37) / 3)
    np.testing.assert_allclose(shifted, exact, atol=1e-14)
