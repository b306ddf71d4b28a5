"""Spectral Burgers/KdV solver vs closed forms: accuracy and observed 4th-order time convergence."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import get_case
from pinnpce.pdes.kdv import periodised_soliton
from pinnpce.solvers import SpectralSolver1D, cole_hopf_solution

NU_BURGERS = np.array([0.008, 0.01, 0.012])
NU_KDV = np.array([0.8, 1.0, 1.2])


def observed_order(dts: np.ndarray, errors: np.ndarray) -> float:
    """Least-squares slope of log(error) against log(dt)."""
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])


def burgers_error(dt: float, nx: int = 256, scheme: str = "etdrk4") -> float:
    """max over x and ν of |u − u_Cole–Hopf| at t = 5."""
    solver = SpectralSolver1D(get_case("burgers"), nx, dt, scheme=scheme)
    u0 = cole_hopf_solution(solver.x[None, :], 0.0, NU_BURGERS[:, None])
    u = solver.solve(u0, NU_BURGERS, np.array([0.0, 5.0]))[:, -1]
    return float(np.abs(u - cole_hopf_solution(solver.x[None, :], 5.0, NU_BURGERS[:, None])).max())


# A long domain (L = 80) so that the periodised soliton equals the exact one to 1e-15.
KDV_LONG = get_case("kdv", L=80.0)
KDV_SPEED, KDV_X0 = 1.0, 40.0


def kdv_error(dt: float, nx: int = 512, scheme: str = "etdrk4") -> float:
    """max over x and ν of |u − soliton| at t = 2 on the long domain."""
    solver = SpectralSolver1D(KDV_LONG, nx, dt, scheme=scheme)
    nu = NU_KDV[:, None]
    u0 = periodised_soliton(solver.x[None, :], 0.0, KDV_SPEED, nu, KDV_X0, KDV_LONG.L)
    u = solver.solve(u0, NU_KDV, np.array([0.0, 2.0]))[:, -1]
    exact = periodised_soliton(solver.x[None, :], 2.0, KDV_SPEED, nu, KDV_X0, KDV_LONG.L)
    return float(np.abs(u - exact).max())


def test_burgers_matches_cole_hopf_at_t5() -> None:
    assert burgers_error(0.01) < 1e-8


def test_burgers_time_order_is_four() -> None:
    dts = np.array([0.25, 0.125, 0.0625, 0.03125])
    order = observed_order(dts, np.array([burgers_error(dt) for dt in dts]))
    assert 3.7 < order < 4.3, order


def test_kdv_matches_travelling_soliton_at_t2() -> None:
    assert kdv_error(0.005) < 1e-6


def test_kdv_time_order_is_four() -> None:
    dts = np.array([0.1, 0.05, 0.025, 0.0125])
    order = observed_order(dts, np.array([kdv_error(dt) for dt in dts]))
    assert 3.7 < order < 4.3, order


@pytest.mark.parametrize("case_error", [burgers_error, kdv_error])
def test_ifrk4_is_fourth_order_too(case_error) -> None:
    # IF-RK4 reaches its asymptotic regime at smaller steps than ETDRK4 on stiff KdV.
    dts = np.array([0.0125, 0.00625, 0.003125]) if case_error is kdv_error else np.array(
        [0.125, 0.0625, 0.03125])
    errors = np.array([case_error(dt, scheme="ifrk4") for dt in dts])
    assert 3.5 < observed_order(dts, errors) < 4.5


def test_batched_solve_equals_per_sample_solves() -> None:
    solver = SpectralSolver1D(get_case("burgers"), 64, 0.05)
    u0 = cole_hopf_solution(solver.x[None, :], 0.0, NU_BURGERS[:, None])
    t = np.linspace(0.0, 1.0, 6)
    batched = solver.solve(u0, NU_BURGERS, t)
    for b, nu in enumerate(NU_BURGERS):
        single = solver.solve(u0[b:b + 1], nu, t)
        np.testing.assert_allclose(batched[b], single[0], rtol=0, atol=1e-14)


def test_step_and_solve_agree() -> None:
    solver = SpectralSolver1D(get_case("kdv"), 128, 0.01)
    u0 = get_case("kdv").initial_condition(solver.x)["u"][None, :]
    stepped = solver.step(u0, 1.0, forcing=0.0, n_steps=50)
    solved = solver.solve(u0, 1.0, np.array([0.0, 0.5]))[:, -1]
    np.testing.assert_allclose(stepped, solved, rtol=0, atol=1e-13)


def test_kdv_conserves_mass_and_l2_norm() -> None:
    """KdV conserves ∫u and ∫u² (the paper's periodised two-soliton data, ν = 1.2)."""
    case = get_case("kdv")
    solver = SpectralSolver1D(case, 256, 0.005)
    u0 = case.initial_condition(solver.x)["u"][None, :]
    u = solver.solve(u0, 1.2, np.linspace(0.0, case.T, 5))[0]
    mass, energy = u.sum(axis=-1), (u**2).sum(axis=-1)
    assert np.abs(mass / mass[0] - 1).max() < 1e-12
    assert np.abs(energy / energy[0] - 1).max() < 1e-7


def test_bad_arguments_name_the_argument() -> None:
    burgers = get_case("burgers")
    with pytest.raises(ValueError, match="nx"):
        SpectralSolver1D(burgers, 63, 0.01)
    with pytest.raises(ValueError, match="dt"):
        SpectralSolver1D(burgers, 64, 0.0)
    with pytest.raises(ValueError, match="scheme"):
        SpectralSolver1D(burgers, 64, 0.01, scheme="rk45")
    solver = SpectralSolver1D(burgers, 64, 0.01)
    with pytest.raises(ValueError, match="u must have shape"):
        solver.step(np.zeros((2, 32)), 0.01)
    with pytest.raises(ValueError, match="nu has 3 values"):
        solver.step(np.zeros((2, 64)), np.ones(3) * 0.01)
    with pytest.raises(ValueError, match="forcing"):
        solver.step(np.zeros((2, 64)), 0.01, forcing=np.zeros((2, 7)))
    no_case = type("NoSuchCase", (), {"name": "no_such_case", "space_names": ("x",),
                                      "lengths": (1.0,), "galilean_speed": None})()
    with pytest.raises(ValueError, match="case .no_such_case. has no SpectralModel"):
        SpectralSolver1D(no_case, 64, 0.01)


@pytest.mark.parametrize("name, nu", [("burgers", 0.01), ("kdv", 1.0)])
def test_field_forcing_keeps_a_manufactured_steady_state(name: str, nu: float) -> None:
    """(B, nx) forcing f = c u u_x − 𝓛_ν u makes u_s = 0.1 sin(2πx/L) + 0.05 cos(4πx/L) steady."""
    case = get_case(name)
    solver = SpectralSolver1D(case, 64, 0.01)
    k = 2 * np.pi / case.lengths[0]
    x = solver.x
    u = 0.1 * np.sin(k * x) + 0.05 * np.cos(2 * k * x)
    u_x = 0.1 * k * np.cos(k * x) - 0.1 * k * np.sin(2 * k * x)
    u_xx = -0.1 * k**2 * np.sin(k * x) - 0.2 * k**2 * np.cos(2 * k * x)
    u_xxx = -0.1 * k**3 * np.cos(k * x) + 0.4 * k**3 * np.sin(2 * k * x)
    if name == "burgers":
        f = u * u_x - nu * u_xx
    else:
        f = 6.0 * u * u_x + nu * u_xxx
    out = solver.step(u[None, :], nu, forcing=f[None, :], n_steps=100)
    assert np.abs(out[0] - u).max() < 1e-12
    unforced = solver.step(u[None, :], nu, forcing=0.0, n_steps=100)
    assert np.abs(unforced[0] - u).max() > 1e-3  # without the forcing it is not steady


class _Reaction:
    """u_t = ν u_xx + u − u³ on [0, 1) (Allen–Cahn form; a name no real case would take): the
    SpectralModel capability with a reaction term, 𝓜 = 1 and g(u) = u − u³."""

    name = "reaction_case_for_tests"
    space_names = ("x",)
    lengths = (1.0,)

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        return -nu * k**2 + 0j

    def nonlinear_multiplier(self, k: np.ndarray, k_odd: np.ndarray) -> np.ndarray:
        return np.ones_like(k) + 0j

    def nonlinearity(self, u: np.ndarray) -> np.ndarray:
        return u - u**3

    def nonlinearity_derivative(self, u: np.ndarray) -> np.ndarray:
        return 1.0 - 3.0 * u**2


def test_a_reaction_nonlinearity_is_integrated_to_fourth_order() -> None:
    """A uniform state stays uniform and follows u' = u − u³ exactly:
    u(t) = a e^t / sqrt(1 + a² (e^{2t} − 1)); the error falls as dt⁴."""
    a, t_end = 0.1, 3.0
    exact = a * np.exp(t_end) / np.sqrt(1.0 + a**2 * (np.exp(2 * t_end) - 1.0))
    errors = []
    dts = np.array([0.1, 0.05, 0.025])
    for dt in dts:
        solver = SpectralSolver1D(_Reaction(), 16, dt)
        u = solver.solve(np.full((2, 16), a), np.array([1e-3, 2e-3]), np.array([0.0, t_end]))
        assert np.ptp(u[:, -1], axis=-1).max() < 1e-14  # uniform stays uniform
        errors.append(np.abs(u[:, -1] - exact).max())
    assert errors[-1] < 1e-7
    assert observed_order(dts, np.array(errors)) == pytest.approx(4.0, abs=0.3)
