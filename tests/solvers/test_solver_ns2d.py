"""2D pseudo-spectral Navier–Stokes vs Taylor–Green (u, v, p), forced amplitude ODE, convergence."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import get_case
from pinnpce.solvers import SpectralNS2D, amplitude_trajectory, taylor_green_fields

NU = np.array([0.008, 0.01, 0.012])
NS = get_case("ns")


def rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-sample relative discrete L2 error ‖a − b‖₂/‖b‖₂ over the last two (grid) axes."""
    return np.sqrt(((a - b) ** 2).sum(axis=(-2, -1)) / (b**2).sum(axis=(-2, -1)))


def test_taylor_green_at_t5() -> None:
    solver = SpectralNS2D(NS, 32, 0.01)
    out = solver.solve(NU, np.array([0.0, 5.0]))  # (B, 3, 2, n, n)
    X, Y = np.meshgrid(solver.x, solver.y, indexing="ij")
    exact = taylor_green_fields(X, Y, np.exp(-2 * NU * 5.0)[:, None, None])
    for comp in range(3):
        assert rel(out[:, comp, -1], exact[comp]).max() < 1e-8, NS.components[comp]


def test_forced_amplitude_follows_exact_ode() -> None:
    """Piecewise-constant a(t): the field stays Taylor–Green with A from eq. NS_amplitude."""
    dt, n_steps = 0.05, 100
    a_seq = np.where(np.arange(n_steps) * dt < 1.5, 0.08, -0.03)
    a_seq[np.arange(n_steps) * dt >= 3.5] = 0.02

    def forcing(t: float) -> float:
        return float(a_seq[int(np.floor(t / dt + 1e-9))])

    solver = SpectralNS2D(NS, 16, dt)
    t = np.arange(n_steps + 1) * dt
    out = solver.solve(NU, t, forcing=forcing)
    amplitude = amplitude_trajectory(np.ones(3), NU, a_seq, dt)  # (B, K + 1)
    X, Y = np.meshgrid(solver.x, solver.y, indexing="ij")
    exact = taylor_green_fields(X, Y, amplitude[:, :, None, None])
    assert np.abs(amplitude[:, -1] - np.exp(-2 * NU * 5.0)).min() > 0.05  # forcing matters
    for comp in range(3):
        assert np.abs(out[:, comp] - exact[comp]).max() < 1e-11, NS.components[comp]


def random_vortical_state(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A smooth divergence-free (u, v) from a random stream function of modes |k| ≤ 4."""
    rng = np.random.default_rng(seed)
    x = np.arange(n) * (2 * np.pi / n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    u = np.zeros((n, n))
    v = np.zeros((n, n))
    for kx in range(-4, 5):
        for ky in range(-4, 5):
            if kx == ky == 0:
                continue
            amp = 0.1 * rng.normal() / (kx * kx + ky * ky)  # max speed ~0.5
            phase = rng.uniform(0, 2 * np.pi)
            arg = kx * X + ky * Y + phase
            u += amp * ky * np.cos(arg)  # u = ψ_y, v = −ψ_x for ψ = amp sin(arg)
            v -= amp * kx * np.cos(arg)
    return u, v


def test_general_initial_condition_time_order_four() -> None:
    u0, v0 = random_vortical_state(32)
    t = np.array([0.0, 2.0])
    fine = SpectralNS2D(NS, 32, 0.01).solve(0.01, t, u0=u0, v0=v0)[0, :2, -1]
    dts = np.array([0.4, 0.2, 0.1])
    errors = [np.abs(SpectralNS2D(NS, 32, dt).solve(0.01, t, u0=u0, v0=v0)[0, :2, -1] - fine).max()
              for dt in dts]
    order = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    assert 3.6 < order < 4.4, (errors, order)


def test_general_initial_condition_stays_divergence_free_and_dissipates() -> None:
    u0, v0 = random_vortical_state(32, seed=1)
    solver = SpectralNS2D(NS, 32, 0.05)
    out = solver.solve(0.01, np.linspace(0, 2, 5), u0=u0, v0=v0)[0]
    u_hat, v_hat = np.fft.rfft2(out[0]), np.fft.rfft2(out[1])
    div = np.fft.irfft2(1j * solver.kx_odd * u_hat + 1j * solver.ky_odd * v_hat, s=(32, 32))
    assert np.abs(div).max() < 1e-12
    energy = (out[0] ** 2 + out[1] ** 2).mean(axis=(-2, -1))
    assert np.all(np.diff(energy) < 0)


def test_batched_equals_per_sample_and_errors() -> None:
    solver = SpectralNS2D(NS, 16, 0.1)
    t = np.linspace(0, 1, 3)
    batched = solver.solve(NU, t)
    for b in range(3):
        np.testing.assert_allclose(batched[b], solver.solve(NU[b], t)[0], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="even integer"):
        SpectralNS2D(NS, 15, 0.1)
    with pytest.raises(ValueError, match="2D case"):
        SpectralNS2D(get_case("kdv"), 16, 0.1)
    with pytest.raises(ValueError, match="forcing amplitude"):
        solver.solve(NU, t, forcing=lambda _t: np.ones(5))
