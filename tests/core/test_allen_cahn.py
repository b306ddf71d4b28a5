"""The allen_cahn case: its declaration, its residual against its spectral model, the
ETDRK4 reference's convergence order and its agreement with a refined solution, the
uncontrolled dynamics its docstring states, and its config sections."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pinnpce import config as cfg
from pinnpce.pdes import CASES, PDECase, get_case, output_grid
from pinnpce.pdes.allen_cahn import AllenCahn, benchmark_initial_condition
from pinnpce.pdes.base import (
    ActuatorShapes,
    AmplitudeMode,
    ClosedForm,
    GalileanShift,
    ParameterLowerBound,
    ReferenceResolution,
    SpectralModel,
)
from pinnpce.solvers import reference_solution
from pinnpce.solvers.spectral1d import SpectralSolver1D

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "config" / "config.yaml"
QUICK = REPO / "config" / "quick.yaml"
EPS = np.array([0.002, 0.004, 0.006])  # the ends and the centre of eps_range


@pytest.fixture(scope="module")
def case() -> AllenCahn:
    return get_case("allen_cahn")  # type: ignore[return-value]


def _solve(case: AllenCahn, nx: int, dt: float, t: np.ndarray, u0: np.ndarray | None = None
           ) -> np.ndarray:
    solver = SpectralSolver1D(case, nx, dt)
    if u0 is None:
        u0 = benchmark_initial_condition(solver.x)
    return solver.solve(np.tile(u0, (EPS.size, 1)), EPS, t)


def test_discovered_with_its_declared_capabilities(case: AllenCahn) -> None:
    assert CASES["allen_cahn"] is AllenCahn
    assert isinstance(case, PDECase)
    for capability in (SpectralModel, ActuatorShapes, ParameterLowerBound, ReferenceResolution):
        assert isinstance(case, capability), capability
    for capability in (ClosedForm, GalileanShift, AmplitudeMode):
        assert not isinstance(case, capability), capability
    parameter = case.parameter
    assert parameter.name == "eps"
    np.testing.assert_allclose(parameter.from_standard(np.array([-1.0, 0.0, 1.0])), EPS,
                               rtol=1e-14)
    grid = output_grid(case)
    assert grid["x"].size == 256 and grid["t"][-1] == case.T == 5.0 and case.lengths == (2.0,)


def test_initial_condition_is_the_shifted_benchmark(case: AllenCahn) -> None:
    s = np.linspace(-1.0, 1.0, 201)  # the benchmark's x in [-1, 1]
    np.testing.assert_allclose(case.initial_condition(s + 1.0)["u"], s**2 * np.cos(np.pi * s),
                               atol=1e-15)
    u0 = case.initial_condition(np.array([0.0, 2.0]))["u"]
    np.testing.assert_allclose(u0, [-1.0, -1.0], atol=1e-15)  # continuous across x = 0 = 2


def test_residual_is_the_spectral_model(case: AllenCahn) -> None:
    """u_t from the SpectralModel (1 − εk² on û, then 𝓜 g(u) = −u³) makes residual() vanish:
    the PINN loss and the solvers integrate the same equation, with and without forcing."""
    nx, length = 64, case.L
    x = np.arange(nx) * length / nx
    u = 0.4 * np.cos(np.pi * x) + 0.3 * np.sin(2 * np.pi * x) - 0.1
    k = 2 * np.pi * np.fft.rfftfreq(nx, d=length / nx)
    forcing = 0.2 * np.cos(np.pi * x)
    for eps in EPS:
        u_hat = np.fft.rfft(u)
        rhs = np.fft.irfft(case.linear_symbol(k, k, np.array([[eps]]))[0] * u_hat, nx)
        rhs += np.fft.irfft(case.nonlinear_multiplier(k, k) * np.fft.rfft(
            case.nonlinearity(u)), nx)
        u_xx = np.fft.irfft(-(k**2) * u_hat, nx)
        (res,) = case.residual({"u": u, "u_t": rhs + forcing, "u_xx": u_xx}, eps, forcing)
        np.testing.assert_allclose(res, 0.0, atol=1e-13)
    np.testing.assert_allclose(case.nonlinearity_derivative(u), -3 * u**2, rtol=1e-15)
    torch = pytest.importorskip("torch")
    ut = torch.tensor(u, requires_grad=True)
    (res_t,) = case.residual({"u": ut, "u_t": ut * 0, "u_xx": ut * 0}, 0.004)
    np.testing.assert_allclose(res_t.detach().numpy(), -u + u**3, atol=1e-14)


def test_etdrk4_reference_is_fourth_order_in_time(case: AllenCahn) -> None:
    """Max error over t ∈ [0, 5] and the three ε against a 1/8-step solution: order ≈ 4
    (measured 4.12, 4.06 for dt 0.1 → 0.05 → 0.025 at nx 128)."""
    t = np.linspace(0.0, 5.0, 6)
    fine = _solve(case, 128, 0.025 / 8, t)
    errors = np.array([np.abs(_solve(case, 128, dt, t) - fine).max()
                       for dt in (0.1, 0.05, 0.025)])
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(orders > 3.7) and np.all(orders < 4.5), (errors, orders)
    assert errors[-1] < 2e-8, errors


def test_reference_agrees_with_a_refined_solution(case: AllenCahn) -> None:
    """The reference stage's solve (reference.method spectral at the case's
    reference_resolution: nx 512, dt 5e-3, resampled to the output grid) against the same
    solve at nx 2048, on the quick output grid: max error < 1e-4 (measured
    4.7e-5, at t = 0.2), < 1e-7 at t = 5. The space error is second order in nx (the slope
    jump of u₀ at x = 0; Richardson: e_512/e_1024 = 5 against the 2048 solution)."""
    grid = output_grid(case, {"nx": 64, "nt": 26})

    def solve(**resolution: float) -> np.ndarray:
        return reference_solution(case, EPS, grid, cfg.fill_section(
            "reference", {"method": "spectral", **resolution}))

    ref, finer = solve(), solve(nx=1024)  # dt 5e-3: time error ~1e-11
    finest = solve(nx=2048)
    assert ref.shape == (3, 1, 26, 64)
    error, error_finer = np.abs(ref - finest), np.abs(finer - finest)
    assert error.max() < 1e-4 and error[:, :, -1].max() < 1e-7, (error.max(),
                                                               error[:, :, -1].max())
    ratio = error.max() / error_finer.max()
    assert 4.0 < ratio < 6.0, ratio


def test_uncontrolled_dynamics_are_non_trivial_and_depend_on_eps(case: AllenCahn) -> None:
    """The numbers of the module docstring (nx 256, dt 5e-3)."""
    t = np.array([0.0, 2.0, 3.0, 5.0])
    u = _solve(case, 256, 5e-3, t)
    centre = u[:, :, 128]  # x = 1, the bottom of the benchmark's well
    np.testing.assert_allclose(centre[:, 2], [0.195, 0.309, 0.363], atol=2e-3)
    assert np.all(np.diff(centre[:, 2]) > 0)  # the well fills faster for larger eps
    np.testing.assert_allclose(u[:, 3].max(axis=1), [0.970, 0.947, 0.938], atol=2e-3)
    assert np.all(u[:, 1].min(axis=1) < -0.985)  # the negative phase has saturated
    assert u[:, 0].max() < 0.06  # ... from a small positive lump
    spread = u[:, 3].std(axis=0).max()  # over the three eps, max over x, at t = 5
    assert spread > 0.1, spread


def test_pce_coefficients_of_the_final_state_decay_geometrically(case: AllenCahn) -> None:
    """Legendre coefficient norms (RMS over x) of u(·, 5) fall by > 4x per degree up to
    degree 4 (measured ~7x): order 3 resolves the ε-dependence."""
    from numpy.polynomial import legendre

    xi, weights = legendre.leggauss(10)
    eps = case.parameter.from_standard(xi)
    solver = SpectralSolver1D(case, 128, 0.01)
    u0 = np.tile(benchmark_initial_condition(solver.x), (xi.size, 1))
    final = solver.solve(u0, eps, np.array([0.0, 5.0]))[:, -1]
    norms = []
    for degree in range(5):
        basis = legendre.legval(xi, [0] * degree + [1]) * np.sqrt(2 * degree + 1)
        coefficient = np.einsum("n,n,nx->x", weights / 2, basis, final)
        norms.append(np.sqrt(np.mean(coefficient**2)))
    ratios = np.array(norms[1:-1]) / np.array(norms[2:])
    assert np.all(ratios > 4.0), (norms, ratios)


def test_fourier_actuators(case: AllenCahn) -> None:
    x = output_grid(case, {"nx": 16, "nt": 2})["x"]
    shapes = case.actuator_shapes("fourier", 5, x)
    expected = [np.ones_like(x), np.cos(np.pi * x), np.sin(np.pi * x), np.cos(2 * np.pi * x),
                np.sin(2 * np.pi * x)]
    np.testing.assert_allclose(shapes, expected, atol=1e-15)


def test_solvers_refuse_a_non_positive_eps(case: AllenCahn) -> None:
    grid = output_grid(case, {"nx": 16, "nt": 2})
    with pytest.raises(ValueError, match=r"parameter eps must be > 0.*pde.eps_range"):
        reference_solution(case, np.array([0.004, 0.0]), grid,
                           cfg.fill_section("reference", {"method": "spectral"}))


def test_config_sections_validate_and_an_overlay_runs_it_alone() -> None:
    known = dict(CASES)
    for files in ([PAPER], [PAPER, QUICK]):
        config = cfg.load_config(files, known_cases=known)
        assert "allen_cahn" in config["cases"], files
        section = config["allen_cahn"]
        assert section["smpc"]["loop_actuators"] == {"kind": "fourier", "count": 5,
                                                     "width": None}
        assert section["reference"]["method"] == "spectral"
        assert get_case("allen_cahn", **section["pde"]).parameter.support == (0.002, 0.006)
    merged = cfg.merge_configs(cfg.merge_configs(cfg.load_yaml(PAPER), cfg.load_yaml(QUICK)),
                               {"cases": ["allen_cahn"]})
    assert cfg.validate_config(merged, known_cases=known)["cases"] == ["allen_cahn"]


@pytest.mark.parametrize(("pde", "message"), [
    ({"eps_range": [-0.001, 0.006]}, "allen_cahn.pde.eps_range: must be positive, got "
                                     "[-0.001, 0.006]"),
    ({"eps_range": [0.006, 0.002]}, "allen_cahn.pde.eps_range: lower end 0.006 must be below"),
    ({"nu_range": [0.002, 0.006]}, "allen_cahn.pde.nu_range: the allen_cahn case has no "
                                   "parameter 'nu_range' (did you mean 'eps_range'?)"),
])
def test_bad_pde_settings_are_named(pde: dict, message: str) -> None:
    config = cfg.merge_configs(cfg.load_yaml(PAPER), {"allen_cahn": {"pde": pde}})
    with pytest.raises(cfg.ConfigError) as info:
        cfg.validate_config(config, known_cases=dict(CASES))
    assert message in str(info.value)


@pytest.mark.parametrize(("case", "smpc", "message"), [
    ("ns", {"loop_actuators": {"kind": "fourier", "count": 3}},
     "ns.smpc.loop_actuators.kind: case ns has no actuator shapes"),
    ("allen_cahn", {"map": "surrogate"},
     "allen_cahn.smpc.loop_actuators.kind: 'fourier' needs the discretized map"),
    ("burgers", {"loop_actuators": {"kind": "uniform", "count": 2}},
     "burgers.smpc.loop_actuators.count: the uniform input is one actuator"),
])
def test_bad_loop_actuators_are_named(case: str, smpc: dict, message: str) -> None:
    """smpc.loop_actuators (the actuator set of the smpc stage's own loops) is checked against
    the case: shapes needed, the shift map only for the uniform input, uniform = 1."""
    config = cfg.merge_configs(cfg.load_yaml(PAPER), {case: {"smpc": smpc}})
    with pytest.raises(cfg.ConfigError) as info:
        cfg.validate_config(config, known_cases=dict(CASES))
    assert message in str(info.value)
