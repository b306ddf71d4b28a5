"""PDE cases: parameter maps, initial conditions and residuals against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import PDECase, PDEConfigError, get_case, output_grid
from pinnpce.pdes.burgers import cole_hopf_solution
from pinnpce.pdes.kdv import periodised_soliton
from pinnpce.pdes.navier_stokes import taylor_green_amplitude, taylor_green_fields


@pytest.mark.parametrize("name", ["burgers", "kdv", "ns"])
def test_cases_satisfy_protocol(name: str) -> None:
    case = get_case(name)
    assert isinstance(case, PDECase)
    grid = output_grid(case)
    assert grid["t"][0] == 0.0 and grid["t"][-1] == case.T
    for space, length in zip(case.space_names, case.lengths, strict=True):
        assert grid[space][0] == 0.0 and grid[space][-1] < length


def test_parameter_maps_match_paper() -> None:
    assert get_case("burgers").parameter.from_standard(np.array([-1.0, 1.0])).tolist() == [
        pytest.approx(0.008), pytest.approx(0.012)]
    assert get_case("kdv").parameter.from_standard(0.0) == pytest.approx(1.0)
    ns = get_case("ns").parameter
    xi = np.linspace(-1, 1, 5)
    np.testing.assert_allclose(ns.from_standard(xi), 0.01 * (1 + 0.2 * xi), rtol=1e-14)
    np.testing.assert_allclose(ns.to_standard(ns.from_standard(xi)), xi, atol=1e-14)


def test_bad_overrides_are_named() -> None:
    with pytest.raises(PDEConfigError, match=r"burgers.pde: unknown key\(s\) \['viscosity'\]"):
        get_case("burgers", viscosity=1.0)
    with pytest.raises(PDEConfigError, match="low < high"):
        get_case("kdv", nu_range=[1.2, 0.8])
    with pytest.raises(PDEConfigError, match="has no PDE module"):
        get_case("heat")


def _fd(f, h):  # centred differences on a smooth closed form, for residual checks
    return (f(h) - f(-h)) / (2 * h)


def test_burgers_residual_vanishes_on_cole_hopf() -> None:
    case = get_case("burgers")
    x = np.linspace(0, 4, 41)[:, None]
    t = np.linspace(0, 5, 11)[None, :]
    nu = 0.0093
    h = 1e-4
    u = cole_hopf_solution(x, t, nu)
    d = {
        "u": u,
        "u_t": _fd(lambda e: cole_hopf_solution(x, t + e, nu), h),
        "u_x": _fd(lambda e: cole_hopf_solution(x + e, t, nu), h),
        "u_xx": (cole_hopf_solution(x + h, t, nu) - 2 * u + cole_hopf_solution(x - h, t, nu))
        / h**2,
    }
    (r,) = case.residual(d, nu)
    assert np.max(np.abs(r)) < 1e-6
    np.testing.assert_allclose(case.initial_condition(x[:, 0], nu=nu)["u"], u[:, 0], rtol=1e-14)


def test_kdv_initial_condition_is_periodic_and_matches_formula_inside() -> None:
    case = get_case("kdv")
    u0 = case.initial_condition(np.array([0.0, 20.0]))["u"]
    assert u0[0] == pytest.approx(u0[1], rel=1e-14)
    x = np.array([20 / 3, 40 / 3])
    raw = 0.375 / np.cosh(np.sqrt(0.75) / 2 * (x - 20 / 3)) ** 2 + 0.2 / np.cosh(
        np.sqrt(0.4) / 2 * (x - 40 / 3)) ** 2
    np.testing.assert_allclose(case.initial_condition(x)["u"], raw, rtol=2e-2)


def test_kdv_residual_vanishes_on_travelling_soliton() -> None:
    case = get_case("kdv", L=200.0)
    nu, c = 1.1, 0.6
    x = np.linspace(80, 120, 81)
    h = 1e-3

    def f(dx=0.0, dt=0.0):
        return periodised_soliton(x + dx, 0.3 + dt, c, nu, 100.0, 200.0)

    d = {
        "u": f(),
        "u_t": (f(dt=h) - f(dt=-h)) / (2 * h),
        "u_x": (f(h) - f(-h)) / (2 * h),
        "u_xxx": (f(2 * h) - 2 * f(h) + 2 * f(-h) - f(-2 * h)) / (2 * h**3),
    }
    (r,) = case.residual(d, nu)
    assert np.max(np.abs(r)) < 1e-5


def test_taylor_green_residuals_vanish_with_forcing() -> None:
    case = get_case("ns")
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 2 * np.pi, (2, 50))
    nu, amp, a = 0.011, 0.8, 0.05
    u, v, p = taylor_green_fields(x, y, amp)
    s_y, c_y, s_x, c_x = np.sin(y), np.cos(y), np.sin(x), np.cos(x)
    amp_t = -2 * nu * amp + a  # eq. NS_amplitude
    d = {
        "u": u, "v": v,
        "u_t": -amp_t * s_y * c_x, "v_t": amp_t * s_x * c_y,
        "u_x": amp * s_y * s_x, "u_y": -amp * c_y * c_x,
        "v_x": amp * c_x * c_y, "v_y": -amp * s_x * s_y,
        "u_xx": amp * s_y * c_x, "u_yy": amp * s_y * c_x,
        "v_xx": -amp * s_x * c_y, "v_yy": -amp * s_x * c_y,
        "p_x": 0.5 * amp**2 * np.sin(2 * x), "p_y": 0.5 * amp**2 * np.sin(2 * y),
    }
    fx, fy = case.forcing_shape(x, y)
    residuals = case.residual(d, nu, forcing=(a * fx, a * fy))
    for r in residuals:
        assert np.max(np.abs(r)) < 1e-14
    assert taylor_green_amplitude(5.0, 0.01) == pytest.approx(np.exp(-0.1))
    assert np.mean(p) == pytest.approx(0.0, abs=0.2)


def test_reference_trajectories() -> None:
    ns = get_case("ns")
    assert ns.reference_amplitude(0.0) == pytest.approx(1.0)
    assert ns.reference_amplitude(2.5) == pytest.approx(0.9)
    kdv = get_case("kdv")
    assert kdv.reference_trajectory(0.0, np.array([0.0]))[0] == pytest.approx(0.5)
    b = get_case("burgers")
    assert b.reference_trajectory(0.0, np.array([4 / 3]))[0] == pytest.approx(0.4 * (0.9 + 0.3))
