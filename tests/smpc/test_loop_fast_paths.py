"""The closed loop's internal fast paths compute bitwise what the paths they replace do.

The posterior's dense-grid log density (powers of ξ and the quadratic form by columns), the
plant's fixed-parameter stepper and the cached estimate-noise quantiles: each against the
reference formula on random inputs of the shapes the loop uses, with exact equality.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from pinnpce.pdes import get_case
from pinnpce.smpc.estimation import xi_posterior
from pinnpce.smpc.loops import loop
from pinnpce.smpc.loops.plant import SpectralPlant
from pinnpce.solvers.arguments import SolverInputError
from pinnpce.solvers.spectral1d import SpectralSolver1D


@pytest.mark.parametrize("n_points", [5, 256, 511, 512, 4096, 8192])
@pytest.mark.parametrize("n_tail", [1, 2, 3, 4])
def test_quadratic_form_is_einsum_bitwise(n_points: int, n_tail: int) -> None:
    rng = np.random.default_rng(n_points * 10 + n_tail)
    for scale in (1e-3, 1.0, 40.0):
        psi = rng.normal(size=(n_points, n_tail + 1)) * scale
        tail = psi[:, 1:]  # a strided view, as in log_likelihood
        gram = rng.normal(size=(n_tail, n_tail))
        quadratic = gram @ gram.T * rng.uniform(1.0, 1e6)
        expected = np.einsum("...a,ab,...b->...", tail, quadratic, tail)
        np.testing.assert_array_equal(xi_posterior._quadratic_form(tail, quadratic), expected)


@pytest.mark.parametrize("n_terms", [1, 2, 3, 4, 6])
def test_powers_are_vander_bitwise(n_terms: int) -> None:
    rng = np.random.default_rng(n_terms)
    xi = rng.uniform(-1.0, 1.0, 8192) * 37.0
    powers = xi_posterior._powers(xi, n_terms)
    np.testing.assert_array_equal(powers, np.vander(xi, n_terms, increasing=True))
    transform = rng.normal(size=(n_terms, n_terms))
    np.testing.assert_array_equal(powers @ transform.T,
                                  np.vander(xi, n_terms, increasing=True) @ transform.T)
    with pytest.raises(ValueError, match="xi: expected"):
        xi_posterior._powers(np.float64(0.3), n_terms)


def test_posterior_cdf_unchanged_by_the_dense_path() -> None:
    """The dense CDF grid (8192 points) takes the column path; its log density equals the
    einsum formula at every point."""
    settings = xi_posterior.PosteriorSettings(noise_std=0.05, n_nodes=5, order=3)
    post = xi_posterior.prior_posterior(settings)
    rng = np.random.default_rng(3)
    model = rng.normal(size=(4, 16)) * np.array([[1.0], [0.3], [0.1], [0.02]])
    post = xi_posterior.update_posterior(post, model[0] + 0.2 * model[1], model)
    x, _ = post.density.cdf_table
    stats = post.statistics
    tail = post.density.prior_basis(x)[:, 1:]
    expected = tail @ stats.linear - 0.5 * np.einsum("...a,ab,...b->...", tail,
                                                     stats.quadratic, tail)
    np.testing.assert_array_equal(stats.log_likelihood(post.density.prior_basis(x)), expected)


@pytest.mark.parametrize("name", ["burgers", "kdv"])
def test_stepper_is_step_bitwise(name: str) -> None:
    case = get_case(name)
    solver = SpectralSolver1D(case, 64, 2e-3)
    nu = case.parameter.from_standard(np.array([-0.7, 0.1, 0.9]))
    rng = np.random.default_rng(0)
    u = np.stack([case.initial_condition(solver.x, nu=v)[case.components[0]] for v in nu])
    step = solver.stepper(nu)
    a = b = u
    for forcing in (0.0, 0.3, rng.normal(size=3), rng.normal(size=(3, 64))):
        a = solver.step(a, nu, forcing=forcing, n_steps=3)
        b = step(b, forcing, 3)
        np.testing.assert_array_equal(a, b)
    with pytest.raises(SolverInputError, match="u must be finite"):
        step(np.full_like(u, np.nan), 0.0, 1)
    with pytest.raises(SolverInputError, match="forcing"):
        step(u, np.nan, 1)


def test_plant_advance_is_solver_step_bitwise() -> None:
    case = get_case("burgers")
    x = np.linspace(0.0, float(case.lengths[0]), 64, endpoint=False)
    nu = case.parameter.from_standard(np.array([0.4]))
    plant = SpectralPlant(case, nu, x, dt=0.01, substeps=4)
    inputs = np.array([[0.2], [-0.1], [0.0], [0.5]])
    states = plant.advance(inputs)
    solver = SpectralSolver1D(case, 64, 0.01 / 4)
    u = SpectralPlant(case, nu, x, dt=0.01, substeps=4).states()
    for i, vi in enumerate(inputs):
        u = solver.step(u, nu, forcing=float(vi[0]), n_steps=4)
        np.testing.assert_array_equal(states[i], u)


def test_noise_quantiles_cached_equal_scipy() -> None:
    delta = np.array([0.05, 0.2, 0.01])
    first = loop._noise_quantiles(delta.tobytes())
    np.testing.assert_array_equal(first, norm.ppf(1.0 - delta))
    assert loop._noise_quantiles(delta.copy().tobytes()) is first
    assert not first.flags.writeable


def test_offset_fit_kept_is_the_fresh_fit_bitwise() -> None:
    from pinnpce.smpc.estimation import measurement

    n = 64
    sensors = measurement.FullStateSensors(n)
    x = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    correction = np.stack([np.ones(n), np.sin(x), np.cos(x)], axis=1)
    rng = np.random.default_rng(5)
    m, y = rng.normal(size=n), rng.normal(size=n)
    first = measurement._offset_estimate(y, m, 0.1, sensors, correction)
    kept = measurement._offset_estimate(y, m, 0.1, sensors, correction)
    measurement._OFFSET_FIT.clear()
    fresh = measurement._offset_estimate(y, m, 0.1, sensors, correction)
    for a, b, c in zip(first, kept, fresh, strict=True):
        np.testing.assert_array_equal(a, c)
        np.testing.assert_array_equal(b, c)
    design = sensors.matrix @ correction
    theta, *_ = np.linalg.lstsq(design, y - m, rcond=None)
    np.testing.assert_array_equal(fresh[0], m + correction @ theta)
    other = correction.copy()
    other[:, 1] = np.sin(2.0 * x) * (1.0 + 0.5 * np.cos(x))  # other fields: a new fit
    changed = measurement._offset_estimate(y, m, 0.1, sensors, other)
    assert not np.array_equal(changed[1], fresh[1])
    fresh[1][:] = 0.0  # the returned variance is the caller's copy
    np.testing.assert_array_equal(measurement._offset_estimate(y, m, 0.1, sensors, other)[1],
                                  changed[1])
    with pytest.raises(ValueError, match="correction: .* not identifiable"):
        measurement._offset_estimate(y, m, 0.1, sensors, np.ones((n, 2)))


def test_shift_maps_share_row_spectra_and_kinematics_bitwise() -> None:
    """Maps rebuilt at every update share the rows' spectra and the kinematic matrices: the
    same values as a map computing them alone, read-only."""
    from pinnpce.smpc.prediction import shift_map

    rng = np.random.default_rng(7)
    fields = rng.normal(size=(3, 12, 32))
    rows = rng.normal(size=(2, 32))
    v = rng.normal(size=(6, 1)) * 0.1
    first = shift_map.GalileanShiftMap(fields, 2.0 * np.pi, 0.5, 0.01)
    values_first, _ = first.rows_linearization(v, rows)
    second = shift_map.GalileanShiftMap(fields * 1.5, 2.0 * np.pi, 0.5, 0.01)
    second.rows_linearization(v, rows)
    assert second._row_spectra(rows) is first._row_spectra(rows)
    assert second._kinematics(6)[0] is first._kinematics(6)[0]
    assert not first._row_spectra(rows).flags.writeable
    np.testing.assert_array_equal(
        first._row_spectra(rows), shift_map._row_spectra(rows, 32, first._wavenumbers))
    for kept, fresh in zip(first._kinematics(6), shift_map.shift_kinematics(6, 0.01, 0.5),
                           strict=True):
        np.testing.assert_array_equal(kept, fresh)
    shift_map._ROW_SPECTRA.clear()
    alone = shift_map.GalileanShiftMap(fields, 2.0 * np.pi, 0.5, 0.01)
    np.testing.assert_array_equal(alone.rows_linearization(v, rows)[0], values_first)


def test_posterior_gauss_rule_is_pce_gauss_rule_bitwise() -> None:
    settings = xi_posterior.PosteriorSettings(noise_std=0.02, n_nodes=5, order=3)
    post = xi_posterior.prior_posterior(settings)
    rng = np.random.default_rng(11)
    model = rng.normal(size=(4, 32)) * np.array([[1.0], [0.2], [0.05], [0.01]])
    for _ in range(3):
        post = xi_posterior.update_posterior(post, model[0] + 0.4 * model[1], model)
    for n in (1, 2, 5, 6):
        mine = xi_posterior._gauss_rule(post.family, n)
        reference = xi_posterior.pce.gauss_rule([post.family], n)
        np.testing.assert_array_equal(mine.nodes, reference.nodes)
        np.testing.assert_array_equal(mine.weights, reference.weights)
        assert mine.nodes.shape == reference.nodes.shape == (n, 1)
        for name in ("families", "degree_per_dimension", "total_degree", "description",
                     "points_per_dimension", "level"):
            assert getattr(mine, name) == getattr(reference, name), name


def test_bernstein_collocation_kept_per_order() -> None:
    from math import comb

    from pinnpce.smpc.control import chance_quantile

    for order in (1, 2, 3, 5):
        t, collocation = chance_quantile._bernstein_collocation(order)
        fresh_t = 0.5 - 0.5 * np.cos(np.pi * (np.arange(order) + 0.5) / order)
        k = np.arange(order)
        fresh = (np.array([comb(order - 1, int(j)) for j in k])
                 * fresh_t[:, None] ** k * (1.0 - fresh_t[:, None]) ** (order - 1 - k))
        np.testing.assert_array_equal(t, fresh_t)
        np.testing.assert_array_equal(collocation, fresh)
        assert chance_quantile._bernstein_collocation(order)[1] is collocation
        assert not collocation.flags.writeable
