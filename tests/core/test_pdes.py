"""PDE cases: parameter maps, initial conditions and residuals against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import CASES, PDECase, PDEConfigError, get_case, output_grid
from pinnpce.pdes.burgers import cole_hopf_solution
from pinnpce.pdes.kdv import periodised_soliton
from pinnpce.pdes.navier_stokes import taylor_green_amplitude, taylor_green_fields


@pytest.mark.parametrize("name", sorted(CASES))
def test_cases_satisfy_protocol(name: str) -> None:
    case = get_case(name)
    assert isinstance(case, PDECase)
    grid = output_grid(case)
    assert grid["t"][0] == 0.0 and grid["t"][-1] == case.T
    for space, length in zip(case.space_names, case.lengths, strict=True):
        assert grid[space][0] == 0.0 and grid[space][-1] < length


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_case_fits_the_shapes_it_declares(name: str) -> None:
    """What every stage assumes of any registered case (a module of pinnpce/pdes or of a
    package named in PINNPCE_CASE_PACKAGES): its grid keys, derivative names, initial
    condition, residual and SMPC target on the point arrays it is given, and its ξ map."""
    case = get_case(name)
    assert {"nt", *(f"n{s}" for s in case.space_names)} <= set(case.default_grid)
    assert len(case.lengths) == len(case.space_names) and case.T > 0
    assert set(case.ic_components) <= set(case.components)
    for derivative in case.derivatives_needed:
        component, _, variables = derivative.partition("_")
        assert component in case.components, derivative
        assert set(variables) <= {"t", *case.space_names}, derivative
    grid = output_grid(case, {"nt": 4, **{f"n{s}": 8 for s in case.space_names}})
    mesh = np.meshgrid(*(grid[s] for s in case.space_names), indexing="ij")
    nu = case.parameter.from_standard(np.float64(0.3))
    initial = case.initial_condition(*mesh, nu=nu)
    for component in case.ic_components:
        values = np.broadcast_to(initial[component], mesh[0].shape)
        assert np.all(np.isfinite(values)), component
    rng = np.random.default_rng(0)
    derivatives = {d: rng.standard_normal(mesh[0].shape) for d in case.derivatives_needed}
    residuals = case.residual(derivatives, nu)
    assert isinstance(residuals, tuple) and residuals
    for residual in residuals:
        assert np.shape(residual) == mesh[0].shape and np.all(np.isfinite(residual))
    t = grid["t"].reshape(-1, *([1] * len(mesh)))
    target = np.asarray(case.reference_trajectory(t, *(m[None] for m in mesh)))
    assert target.shape[-len(mesh) - 1:] == (grid["t"].size, *mesh[0].shape)
    assert np.all(np.isfinite(target))
    xi = np.linspace(-0.9, 0.9, 5)
    np.testing.assert_allclose(case.parameter.to_standard(case.parameter.from_standard(xi)),
                               xi, atol=1e-12)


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
        get_case("no_such_case")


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


# -- the parameter families ----------------------------------------------------------------

FAMILY_SETTINGS = {
    "legendre": {},
    "jacobi": {"jacobi_alpha": 1.5, "jacobi_beta": 0.5},
    "hermite": {},
    "laguerre": {"laguerre_shape": 3.0},
    "lognormal": {},
}


def _scipy_distribution(family: str, low: float, high: float):
    """The distribution of ν each family promises (UncertainParameter's table), from scipy."""
    from scipy import stats

    c, h = 0.5 * (low + high), 0.5 * (high - low)
    if family == "legendre":
        return stats.uniform(low, high - low)
    if family == "jacobi":  # (ν - low)/(high - low) ~ Beta(β + 1, α + 1)
        return stats.beta(0.5 + 1, 1.5 + 1, loc=low, scale=high - low)
    if family == "hermite":
        return stats.norm(c, h)
    if family == "laguerre":  # Gamma(k, θ) shifted so that mean = c, std = h
        k = 3.0
        return stats.gamma(k, loc=c - np.sqrt(k) * h, scale=h / np.sqrt(k))
    sigma = np.sqrt(np.log1p((h / c) ** 2))
    return stats.lognorm(sigma, scale=c * np.exp(-0.5 * sigma**2))


@pytest.mark.parametrize("family", list(FAMILY_SETTINGS))
def test_each_family_maps_xi_to_the_promised_distribution(family) -> None:
    """Gauss quadrature of ν(ξ) in ξ's family gives scipy's mean, variance and skewness of
    ν; the map inverts, ν's support is right, and the pce family name is canonical."""
    from pinnpce import pce

    case = get_case("burgers", family=family, **FAMILY_SETTINGS[family])
    p = case.parameter
    assert pce.family_key(p.pce_family) == p.pce_family
    nodes, weights = pce.gauss_rule_1d(p.pce_family, 40)
    nu = p.from_standard(nodes)
    mean = weights @ nu
    var = weights @ (nu - mean) ** 2
    skew = weights @ (nu - mean) ** 3 / var**1.5
    truth = _scipy_distribution(family, *case.nu_range)
    t_mean, t_var, t_skew = (float(v) for v in truth.stats(moments="mvs"))
    assert mean == pytest.approx(t_mean, rel=1e-13)
    assert var == pytest.approx(t_var, rel=1e-10)
    assert skew == pytest.approx(t_skew, rel=1e-7, abs=1e-11)
    np.testing.assert_allclose(p.to_standard(nu), nodes, rtol=1e-12, atol=1e-12)
    lower, upper = p.support
    assert lower == pytest.approx(float(truth.support()[0]), abs=1e-15)
    assert upper == pytest.approx(float(truth.support()[1]))
    fam = pce.get_family(p.pce_family)
    assert fam.support == p.standard_support
    xi = fam.sampler(np.random.default_rng(3), (100_000,))
    assert xi.std() == pytest.approx(p.standard_std, rel=0.02)


def test_lognormal_mean_and_variance_by_gauss_hermite_match_the_closed_form() -> None:
    """ν = exp(μ + σ ξ): E ν = exp(μ + σ²/2), Var ν = (e^{σ²} - 1) e^{2μ + σ²}."""
    from pinnpce import pce

    p = get_case("burgers", family="lognormal", nu_range=[0.004, 0.016]).parameter
    mu, sigma = p._lognormal_map()
    nodes, weights = pce.gauss_rule_1d("hermite", 30)
    nu = p.from_standard(nodes)
    assert weights @ nu == pytest.approx(np.exp(mu + sigma**2 / 2), rel=1e-14)
    assert weights @ (nu - weights @ nu) ** 2 == pytest.approx(
        np.expm1(sigma**2) * np.exp(2 * mu + sigma**2), rel=1e-12)
    assert weights @ nu == pytest.approx(p.centre, rel=1e-14)  # [low, high] = mean -+ std
    assert np.sqrt(weights @ (nu - p.centre) ** 2) == pytest.approx(p.half_width, rel=1e-12)


def test_paper_maps_are_unchanged_bit_for_bit() -> None:
    xi = np.linspace(-1, 1, 7)
    for name in ("burgers", "kdv", "ns"):
        p = get_case(name).parameter
        assert p.family == "legendre" and p.pce_family == "legendre" and p.bounded
        assert np.array_equal(p.from_standard(xi), p.centre + p.half_width * xi)
    hermite = get_case("burgers", family="hermite").parameter
    assert np.array_equal(hermite.from_standard(xi), hermite.centre + hermite.half_width * xi)


def test_maps_accept_torch_tensors_with_gradients() -> None:
    torch = pytest.importorskip("torch")
    for family, settings in FAMILY_SETTINGS.items():
        p = get_case("burgers", family=family, **settings).parameter
        xi = torch.tensor([0.2, 0.7], dtype=torch.float64, requires_grad=True)
        nu = p.from_standard(xi)
        nu.sum().backward()
        np.testing.assert_allclose(nu.detach().numpy(), p.from_standard(xi.detach().numpy()),
                                   rtol=1e-15)
        assert torch.all(xi.grad > 0)
        np.testing.assert_allclose(p.to_standard(nu).detach().numpy(), [0.2, 0.7], rtol=1e-12)


@pytest.mark.parametrize(("overrides", "pattern"), [
    ({"family": "jacobi", "jacobi_alpha": 1.0}, r"^pde\.jacobi_beta is required for family "
                                               r"jacobi \(set pde\.jacobi_alpha and "
                                               r"pde\.jacobi_beta\)$"),
    ({"family": "jacobi", "jacobi_alpha": -1.0, "jacobi_beta": 0.0},
     r"^pde\.jacobi_alpha must be > -1 .*got -1\.0$"),
    ({"family": "jacobi", "jacobi_alpha": 0.0, "jacobi_beta": -2},
     r"^pde\.jacobi_beta must be > -1"),
    ({"family": "laguerre", "laguerre_shape": 0.0}, r"^pde\.laguerre_shape \(the Gamma shape "
                                                    r"k\) must be > 0, got 0\.0$"),
    ({"family": "laguerre"}, r"^pde\.laguerre_shape is required for family laguerre"),
    ({"family": "laguerre", "laguerre_shape": "2"}, r"^pde\.laguerre_shape must be a finite "
                                                    r"number, got '2'$"),
    ({"laguerre_shape": 2.0}, r"^pde\.laguerre_shape applies only to family laguerre; "
                              r"pde\.family is 'legendre': remove the key or change the family$"),
    ({"family": "hermite", "jacobi_alpha": 1.0}, r"^pde\.jacobi_alpha applies only to family "
                                                 r"jacobi"),
    ({"family": "lognormal", "nu_range": [-0.3, 0.2]},
     r"^pde\.nu_range = \[-0\.3, 0\.2\] is the mean -\+ std of a log-normal nu, whose mean "
     r"\(low \+ high\)/2 must be > 0$"),
    ({"family": "beta"}, r"^pde\.family must be one of \['legendre', 'jacobi', 'hermite', "
                         r"'laguerre', 'lognormal'\], got 'beta'$"),
])
def test_bad_family_settings_are_one_line_errors_naming_the_key(overrides, pattern) -> None:
    with pytest.raises(PDEConfigError, match=pattern):
        get_case("burgers", **overrides)


def test_burgers_amplitude_a_keeps_cole_hopf_exact() -> None:
    """u_an with the potential constant a != 2 still solves u_t + u u_x = nu u_xx (central
    differences of the closed form, h = 1e-4: truncation ~1e-8 against |u_t| up to ~0.1),
    and a viscosity off by 10 % in the residual is caught (the check can fail)."""
    x = np.linspace(0.0, 4.0, 41)[:, None]
    t = np.array([0.3, 2.0, 4.7])[None, :]
    h = 1e-4
    for nu, a in ((0.008, 1.9), (0.012, 2.5), (0.01, 2.2)):
        def u(xx: np.ndarray, tt: np.ndarray, nu: float = nu, a: float = a) -> np.ndarray:
            return cole_hopf_solution(xx, tt, nu, amplitude=a)

        u_t = (u(x, t + h) - u(x, t - h)) / (2 * h)
        u_x = (u(x + h, t) - u(x - h, t)) / (2 * h)
        u_xx = (u(x + h, t) - 2 * u(x, t) + u(x - h, t)) / h**2
        residual = u_t + u(x, t) * u_x - nu * u_xx
        assert np.max(np.abs(residual)) < 1e-6
        assert np.max(np.abs(residual - 0.1 * nu * u_xx)) > 1e-4
    assert np.array_equal(cole_hopf_solution(x, t, 0.01),
                          cole_hopf_solution(x, t, 0.01, amplitude=2.0))


def test_burgers_a_range_is_a_second_dimension_of_xi() -> None:
    from pinnpce.pdes.base import parameter_values, uncertain_parameters

    assert [p.name for p in uncertain_parameters(get_case("burgers"))] == ["nu"]
    case = get_case("burgers", a_range=[1.9, 2.5])
    parameters = uncertain_parameters(case)
    assert [p.name for p in parameters] == ["nu", "a"]
    nu, extra = parameter_values(parameters, np.array([[-1.0, 1.0], [1.0, -1.0]]))
    np.testing.assert_allclose(nu, [0.008, 0.012], rtol=1e-14)
    np.testing.assert_allclose(extra["a"], [2.5, 1.9], rtol=1e-14)
    # the further parameter enters the initial condition and the closed form by keyword
    x = np.linspace(0, 4, 9)
    np.testing.assert_allclose(case.initial_condition(x, nu=0.01, a=2.3)["u"],
                               cole_hopf_solution(x, 0.0, 0.01, amplitude=2.3), rtol=1e-15)
    np.testing.assert_allclose(case.exact_solution(x, 1.0, 0.01),  # a fixed: the field a = 2
                               cole_hopf_solution(x, 1.0, 0.01), rtol=1e-15)


@pytest.mark.parametrize(("overrides", "message"), [
    ({"a_range": [1.5, 2.5]}, r"pde.a_range: the Cole-Hopf amplitude a must exceed "
                              r"exp\(5 pi\^2 nu\) = 1.808"),
    ({"a": 1.7}, r"pde.a: the Cole-Hopf amplitude"),
    ({"a_jacobi_alpha": 1.0}, r"pde.a_jacobi_alpha describe\(s\) an uncertain a, but "
                              r"pde.a_range is not set"),
    ({"a_range": [1.9, 2.5], "a_jacobi_alpha": 1.0},
     r"pde.a_jacobi_alpha applies only to family jacobi; pde.a_family is 'legendre'"),
    ({"a_range": [1.9, 2.5], "a_family": "laguerre"}, r"pde.a_laguerre_shape is required"),
    ({"b_range": [1.0, 2.0]}, r"burgers.pde: unknown key\(s\) \['b_range'\]"),
])
def test_bad_further_parameters_are_named(overrides: dict, message: str) -> None:
    with pytest.raises(PDEConfigError, match=message):
        get_case("burgers", **overrides)
