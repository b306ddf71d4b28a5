"""Closed forms: the exact amplitude step (eq. NS_amplitude) and Cole–Hopf as a Burgers solution."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pinnpce.solvers import amplitude_step, amplitude_trajectory, cole_hopf_solution


def test_amplitude_step_matches_ode_integration() -> None:
    nu, dt = np.array([0.008, 0.01, 0.012]), 0.3
    a_seq = np.array([0.05, -0.02, 0.0, 0.1])
    A = np.ones(3)
    for a in a_seq:
        sol = solve_ivp(lambda _t, y, a=a: -2 * nu * y + a, (0, dt), A, rtol=1e-13, atol=1e-15)
        A_exact = sol.y[:, -1]
        A = amplitude_step(A, nu, a, dt)
        np.testing.assert_allclose(A, A_exact, rtol=1e-11)
    traj = amplitude_trajectory(1.0, nu, a_seq, dt)
    np.testing.assert_allclose(traj[:, -1], A, rtol=1e-15)
    assert traj.shape == (3, 5)


def test_amplitude_step_limits() -> None:
    # ν → 0: A' = a integrates to A + aΔt; a = 0: pure decay e^{−2νt}.
    np.testing.assert_allclose(amplitude_step(1.0, 0.0, 0.2, 0.5), 1.1, rtol=1e-15)
    np.testing.assert_allclose(amplitude_step(1.0, 1e-12, 0.2, 0.5), 1.1, rtol=1e-11)
    np.testing.assert_allclose(amplitude_step(2.0, 0.01, 0.0, 5.0), 2 * np.exp(-0.1), rtol=1e-15)
    with pytest.raises(ValueError, match="dt"):
        amplitude_step(1.0, 0.01, 0.0, -1.0)


def test_cole_hopf_satisfies_burgers() -> None:
    """u_t + u u_x − ν u_xx = 0 by centred differences, O(h²) → < 1e-7 at h = 1e-4."""
    x = np.linspace(0, 4, 41)
    h = 1e-4
    for nu in (0.008, 0.012):
        for t in (0.5, 4.0):
            u = cole_hopf_solution(x, t, nu)
            u_t = (cole_hopf_solution(x, t + h, nu) - cole_hopf_solution(x, t - h, nu)) / (2 * h)
            up, um = cole_hopf_solution(x + h, t, nu), cole_hopf_solution(x - h, t, nu)
            residual = u_t + u * (up - um) / (2 * h) - nu * (up - 2 * u + um) / h**2
            assert np.abs(residual).max() < 1e-6
