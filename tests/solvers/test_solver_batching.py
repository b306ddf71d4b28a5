"""Blocked/threaded batches, the FFT backends and the low-mode ETDRK4 split.

Every sample's trajectory must not depend on how the batch is cut into blocks or on
how many threads run them (up to rounding: blocks of < fft.TORCH_MIN_ROWS rows use
numpy's FFT, larger ones torch's), and the low/high-mode split of the spectral step
must equal stepping all modes with the full dealiased nonlinearity.
"""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import get_case
from pinnpce.pdes.base import periodic_grid
from pinnpce.solvers import SolverInputError, SpectralSolver1D, UpwindImplicitBurgers, fft
from pinnpce.solvers.batching import BatchChunks
from pinnpce.solvers.exponential import advance_semilinear, scheme_coefficients


def _batch(case_name: str, nx: int, b: int) -> tuple[object, np.ndarray, np.ndarray]:
    case = get_case(case_name)
    nu = case.parameter.from_standard(np.linspace(-1.0, 1.0, b))
    x = periodic_grid(case.lengths[0], nx)
    u0 = case.initial_condition(x[None, :], nu=nu[:, None])["u"] * np.ones((b, 1))
    return case, nu, u0


def test_chunks_cover_the_batch_in_order() -> None:
    chunks = BatchChunks(chunk=4)
    assert chunks.slices(10) == [slice(0, 4), slice(4, 8), slice(8, 10)]
    out = chunks.run(lambda rows: np.arange(rows.start, rows.stop)[:, None] * 2.0, 10)
    np.testing.assert_array_equal(out[:, 0], 2.0 * np.arange(10))


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_bad_chunking_is_named(bad: object) -> None:
    with pytest.raises(SolverInputError, match="chunk"):
        SpectralSolver1D(get_case("burgers"), 64, 0.01, chunk=bad)
    with pytest.raises(SolverInputError, match="workers"):
        UpwindImplicitBurgers(get_case("burgers"), 64, 0.01, workers=bad)


@pytest.mark.parametrize("rows", [1, fft.TORCH_MIN_ROWS - 1, fft.TORCH_MIN_ROWS, 40])
def test_fft_backends_match_numpy(rows: int) -> None:
    a = np.random.default_rng(rows).standard_normal((rows, 96))
    spec = fft.rfft(a)
    np.testing.assert_allclose(spec, np.fft.rfft(a, axis=-1), rtol=0, atol=1e-12)
    np.testing.assert_allclose(fft.irfft(spec, 96), a, rtol=0, atol=1e-13)


@pytest.mark.parametrize("solver_cls", [SpectralSolver1D, UpwindImplicitBurgers])
@pytest.mark.parametrize("forcing", ["none", "uniform", "field"])
def test_blocking_and_threads_do_not_change_results(solver_cls: type, forcing: str) -> None:
    case, nu, u0 = _batch("burgers", 64, 37)
    x = periodic_grid(case.lengths[0], 64)
    f = {"none": 0.0, "uniform": np.linspace(-0.2, 0.3, 37),
         "field": 0.1 * np.sin(np.pi * x)[None, :] * np.linspace(0.5, 1.5, 37)[:, None]}[forcing]
    whole = solver_cls(case, 64, 0.02, chunk=1000).step(u0, nu, forcing=f, n_steps=20)
    for chunk, workers in ((1, 1), (5, 1), (16, 2), (20, 3)):
        part = solver_cls(case, 64, 0.02, chunk=chunk, workers=workers).step(
            u0, nu, forcing=f, n_steps=20)
        np.testing.assert_allclose(part, whole, rtol=0, atol=1e-12)


@pytest.mark.parametrize("solver_cls", [SpectralSolver1D, UpwindImplicitBurgers])
def test_blocked_solve_matches_one_block(solver_cls: type) -> None:
    case, nu, u0 = _batch("burgers", 64, 21)
    t = np.linspace(0.0, 0.5, 6)

    def control(tau: float) -> float:
        return 0.1 if tau < 0.25 else -0.05

    whole = solver_cls(case, 64, 0.02, chunk=1000).solve(u0, nu, t, forcing=control)
    part = solver_cls(case, 64, 0.02, chunk=4, workers=2).solve(u0, nu, t, forcing=control)
    assert part.shape == (21, 6, 64)
    np.testing.assert_allclose(part, whole, rtol=0, atol=1e-12)


@pytest.mark.parametrize("solver_cls,options", [
    (SpectralSolver1D, {}), (UpwindImplicitBurgers, {"backend": "numpy"}),
    (UpwindImplicitBurgers, {"backend": "auto"})])
def test_step_inputs_equals_successive_steps(solver_cls: type, options: dict) -> None:
    """Piecewise-constant inputs in one call equal one :meth:`step` call per input."""
    case, nu, u0 = _batch("burgers", 64, 9)
    solver = solver_cls(case, 64, 0.02, chunk=4, **options)
    inputs = [0.3, -0.2, np.linspace(-1.0, 1.0, nu.size), 0.0]
    expected = u0
    for f in inputs:
        expected = solver.step(expected, nu, forcing=f, n_steps=3)
    np.testing.assert_allclose(solver.step_inputs(u0, nu, inputs, n_steps=3), expected,
                               rtol=0, atol=1e-13)


@pytest.mark.parametrize("case_name", ["burgers", "kdv"])
@pytest.mark.parametrize("scheme", ["etdrk4", "ifrk4"])
@pytest.mark.parametrize("forcing", ["none", "uniform", "field"])
def test_low_mode_split_equals_stepping_all_modes(case_name: str, scheme: str,
                                                  forcing: str) -> None:
    """The split step vs advance_semilinear on every mode with the full N̂ (_nonlinear),
    with a state and a field forcing that have high-mode content (n >= nx/3)."""
    nx, b, h = 48, 6, 0.002 if case_name == "kdv" else 0.01
    case, nu, u0 = _batch(case_name, nx, b)
    rng = np.random.default_rng(3)
    u0 = u0 + 1e-3 * rng.standard_normal(u0.shape)  # excite every mode
    field = 0.05 * rng.standard_normal((b, nx))
    f = {"none": 0.0, "uniform": np.linspace(-0.1, 0.1, b), "field": field}[forcing]
    solver = SpectralSolver1D(case, nx, h, scheme=scheme)
    split = solver.step(u0, nu, forcing=f, n_steps=15)
    coeffs = scheme_coefficients(solver.linear_symbol(nu), h, scheme)
    v = advance_semilinear(solver._nonlinear, np.fft.rfft(u0, axis=-1), coeffs, h,
                           solver.forcing_hat(f, b), 15, scheme)
    full = np.fft.irfft(v, n=nx, axis=-1)
    np.testing.assert_allclose(split, full, rtol=0, atol=1e-12 * np.abs(full).max())
