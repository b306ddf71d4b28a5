"""Property tests over the public pinnpce.solvers API: a SolverInputError or a correct result.

Each test draws arguments that mix valid values (grid sizes, steps, batches, fields) with
junk (None, strings, NaN/inf, negative, fractional or absurd sizes, wrong shapes, NaN/inf
initial conditions) and calls a solver. The call must either raise a one-line
:class:`pinnpce.solvers.SolverInputError` that starts with the name of an argument it was
given, or return a result that passes a check: the documented shape, float64, finite for a
finite initial condition, the state itself for zero steps, the closed form where one
exists (Taylor-Green amplitudes, the mean of a Monte Carlo sample of a constant). Any
other exception fails the test. Derandomized: the same examples on every run.
"""

from __future__ import annotations

import re

import numpy as np
from hypothesis import Phase, event, given, settings
from hypothesis import strategies as st

from pinnpce.pdes import get_case
from pinnpce.solvers import (
    SolverInputError,
    SpectralNS2D,
    SpectralSolver1D,
    UpwindImplicitBurgers,
    amplitude_step,
    amplitude_trajectory,
    fourier_resample,
    fourier_shift,
    monte_carlo_moments,
)

#: No shrinking: a failure is reported as drawn (the draws are small already).
PHASES = (Phase.explicit, Phase.generate)
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    phases=PHASES)
FEW = settings(max_examples=25, deadline=None, derandomize=True, database=None, phases=PHASES)

BURGERS, KDV, NS = get_case("burgers"), get_case("kdv"), get_case("ns")


class _Junk:
    """An object numpy cannot make a number of."""

    def __repr__(self) -> str:
        return "<junk>"


#: Values no size or step argument accepts (sizes among them are absurd, >= 10^9).
JUNK = st.one_of(
    st.none(), st.text(max_size=3), st.sampled_from([float("nan"), float("inf"), -float("inf")]),
    st.integers(-10**6, 0), st.integers(10**9, 10**15), st.just(2.5), st.just(1 + 2j),
    st.just(_Junk()), st.just([3, [4]]), st.just(np.ones((2, 2))),
)


def or_junk(valid):
    """``valid`` three times in four, else :data:`JUNK` (nested one_of would flatten to
    mostly junk)."""
    return st.integers(0, 3).flatmap(lambda i: valid if i else JUNK)


def solver_error_or(call, *arguments: str):
    """``call()``'s result, or ``None`` after checking a one-line SolverInputError that
    starts with one of ``arguments``."""
    try:
        result = call()
    except SolverInputError as exc:
        message = str(exc)
        assert "\n" not in message, message
        assert any(re.match(rf"^{re.escape(name)}\b", message) for name in arguments), message
        event("refused")
        return None
    event("result")
    return result


def _state(draw, batch: int, shape: tuple[int, ...]):
    """A finite small field ``(batch, *shape)``, or one with a NaN/inf, or a wrong shape."""
    kind = draw(st.sampled_from(["ok", "ok", "ok", "nan", "nan", "inf", "shape", "junk"]))
    rng = np.random.default_rng(draw(st.integers(0, 3)))
    u = 0.3 * rng.standard_normal((batch, *shape))
    if kind == "nan":
        u.flat[draw(st.integers(0, u.size - 1))] = np.nan
    elif kind == "inf":
        u.flat[draw(st.integers(0, u.size - 1))] = -np.inf
    elif kind == "shape":
        return u[..., :-1] if draw(st.booleans()) else u[0, ...][None, None]
    elif kind == "junk":
        return draw(JUNK)
    return u


def _parameter(draw, low: float, high: float, batch: int):
    """A parameter inside the case's range (scalar or (batch,)), or junk."""
    kind = draw(st.sampled_from(["scalar", "batch", "batch", "junk"]))
    if kind == "scalar":
        return draw(st.floats(low, high))
    if kind == "batch":
        return np.linspace(low, high, batch)
    return draw(or_junk(st.one_of(st.just(np.full(batch, np.nan)), st.just(np.ones((batch, 2))))))


def _steps(draw):
    return draw(st.one_of(st.integers(0, 3), st.sampled_from([-1, 2.5, None, "2", np.nan])))


def _check_trajectory(out, u, n_steps, shape) -> None:
    assert out.dtype == np.float64 and out.shape == shape, (out.dtype, out.shape, shape)
    assert np.all(np.isfinite(out))
    if n_steps == 0:  # the state itself, up to the round trip through Fourier space
        np.testing.assert_allclose(out, np.broadcast_to(u, shape), rtol=0, atol=1e-14)


@SETTINGS
@given(st.data())
def test_spectral_1d_refuses_bad_input_or_steps_correctly(data) -> None:
    case = data.draw(st.sampled_from([BURGERS, KDV]))
    nx = data.draw(or_junk(st.one_of(st.sampled_from([8, 16, 32]), st.sampled_from([7, 9, 6]))))
    dt = data.draw(or_junk(st.sampled_from([1e-3, 5e-3])))
    scheme = data.draw(or_junk(st.sampled_from(["etdrk4", "ifrk4"])))
    chunk = data.draw(or_junk(st.one_of(st.just(128), st.just(2))))
    solver = solver_error_or(lambda: SpectralSolver1D(case, nx, dt, scheme, chunk=chunk),
                             "nx", "dt", "scheme", "chunk") or SpectralSolver1D(case, 16, 1e-3)
    batch = data.draw(st.integers(1, 3))
    u = _state(data.draw, batch, (solver.nx,))
    low, high = sorted(case.parameter.from_standard(np.array([-1.0, 1.0])))
    nu = _parameter(data.draw, float(low), float(high), batch)
    n_steps = _steps(data.draw)
    out = solver_error_or(lambda: solver.step(u, nu, 0.0, n_steps), "u", "nu", "n_steps")
    if out is not None:
        _check_trajectory(out, u, n_steps, (batch, solver.nx))
    t_out = data.draw(or_junk(st.sampled_from([
        np.array([0.0, 2e-3, 5e-3]), np.array([0.0]), np.array([0.0, 0.0]),
        np.array([0.0, np.nan])])))
    traj = solver_error_or(lambda: solver.solve(u, nu, t_out), "u", "nu", "t_out")
    if traj is not None:
        assert traj.shape == (batch, len(t_out), solver.nx) and np.all(np.isfinite(traj))
        np.testing.assert_array_equal(traj[:, 0], np.broadcast_to(u, traj[:, 0].shape))


@SETTINGS
@given(st.data())
def test_upwind_burgers_refuses_bad_input_or_steps_correctly(data) -> None:
    nx = data.draw(or_junk(st.sampled_from([3, 8, 16])))
    dt = data.draw(or_junk(st.just(1e-3)))
    picard = data.draw(or_junk(st.sampled_from([1, 2])))
    backend = data.draw(or_junk(st.sampled_from(["auto", "numpy"])))
    solver = solver_error_or(
        lambda: UpwindImplicitBurgers(BURGERS, nx, dt, picard_iterations=picard,
                                      backend=backend),
        "nx", "dt", "picard_iterations", "backend") or UpwindImplicitBurgers(BURGERS, 8, 1e-3)
    batch = data.draw(st.integers(1, 3))
    u = _state(data.draw, batch, (solver.nx,))
    nu = _parameter(data.draw, 0.01, 0.1, batch)
    n_steps = _steps(data.draw)
    forcing = data.draw(or_junk(st.one_of(st.just(0.0), st.just(np.full(batch, 0.2)))))
    out = solver_error_or(lambda: solver.step(u, nu, forcing, n_steps),
                          "u", "nu", "n_steps", "forcing")
    if out is not None:
        _check_trajectory(out, u, n_steps, (batch, solver.nx))


@FEW
@given(st.data())
def test_spectral_ns2d_refuses_bad_input_or_steps_correctly(data) -> None:
    n = data.draw(or_junk(st.one_of(st.sampled_from([8, 16]), st.just(7))))
    dt = data.draw(or_junk(st.just(1e-2)))
    scheme = data.draw(or_junk(st.just("etdrk4")))
    solver = solver_error_or(lambda: SpectralNS2D(NS, n, dt, scheme), "n", "dt",
                             "scheme") or SpectralNS2D(NS, 8, 1e-2)
    batch = data.draw(st.integers(1, 2))
    omega = _state(data.draw, batch, (solver.n, solver.n))
    nu = _parameter(data.draw, 0.01, 0.1, batch)
    n_steps = _steps(data.draw)
    out = solver_error_or(lambda: solver.step(omega, nu, 0.0, n_steps), "omega", "nu",
                          "n_steps")
    if out is not None:
        _check_trajectory(out, omega, n_steps, (batch, solver.n, solver.n))
    t_out = data.draw(or_junk(st.sampled_from([np.array([0.0, 0.02]), np.array([1.0, 0.5])])))
    traj = solver_error_or(lambda: solver.solve(nu, t_out), "nu", "t_out")
    if traj is not None:
        assert traj.shape[1:3] == (3, len(t_out)) and np.all(np.isfinite(traj))


@SETTINGS
@given(st.data())
def test_monte_carlo_refuses_bad_input_or_estimates_the_mean(data) -> None:
    n_samples = data.draw(or_junk(st.one_of(st.sampled_from([2, 50, 101]), st.just(1))))
    seed = data.draw(or_junk(st.integers(0, 10)))
    chunk = data.draw(or_junk(st.sampled_from([1, 7, 1000])))
    family = data.draw(or_junk(st.sampled_from(["legendre", "hermite"])))
    dim = data.draw(or_junk(st.sampled_from([1, 2])))
    level = data.draw(st.floats(-3, 3))

    def fn(xi):
        return np.full((xi.shape[0], 2), level) + 0.0 * xi[:, :1]

    result = solver_error_or(
        lambda: monte_carlo_moments(fn, n_samples, seed, chunk=chunk, family=family, dim=dim),
        "n_samples", "seed", "chunk", "family", "dim")
    if result is not None:
        assert result.n == n_samples and result.mean.shape == (2,)
        np.testing.assert_allclose(result.mean, level, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(result.var, 0.0, atol=1e-20)


@SETTINGS
@given(st.data())
def test_fourier_maps_refuse_bad_input_or_are_exact_on_a_mode(data) -> None:
    n_in = data.draw(st.sampled_from([8, 12]))
    length = data.draw(or_junk(st.one_of(st.just(2.0 * np.pi), st.just(1.5))))
    sine = np.sin(np.arange(n_in) * (2.0 * np.pi / n_in))[None]  # one mode on any period
    values = data.draw(or_junk(st.one_of(st.just(sine), st.just(np.full((1, n_in), np.nan)))))
    n_out = data.draw(or_junk(st.sampled_from([4, 8, 10, 24])))
    out = solver_error_or(lambda: fourier_resample(values, length, n_out), "values", "length",
                          "n_out")
    if out is not None and values is sine:
        grid = np.arange(n_out) * (float(length) / n_out)
        np.testing.assert_allclose(out[0], np.sin(2.0 * np.pi / float(length) * grid),
                                   atol=1e-12)
    shift = data.draw(or_junk(st.one_of(st.just(0.3), st.just(np.array([0.1])))))
    shifted = solver_error_or(lambda: fourier_shift(values, length, shift), "values", "length",
                              "shift")
    if shifted is not None and values is sine:
        k = 2.0 * np.pi / float(length)
        grid = np.arange(n_in) * (float(length) / n_in)
        # the shift modulo the period (fmod is exact): a shift of 10^14 keeps its digits
        reduced = np.fmod(float(np.asarray(shift).ravel()[0]), float(length))
        np.testing.assert_allclose(shifted[0], np.sin(k * (grid - reduced)), atol=1e-12)


@SETTINGS
@given(st.data())
def test_amplitude_maps_refuse_bad_input_or_match_the_closed_form(data) -> None:
    A = data.draw(or_junk(st.just(np.array([1.0, 0.5]))))
    nu = data.draw(or_junk(st.one_of(st.just(np.array([0.01, 0.1])), st.just(0.0))))
    a = data.draw(or_junk(st.just(0.3)))
    dt = data.draw(or_junk(st.one_of(st.just(0.1), st.just(0.0))))
    out = solver_error_or(lambda: amplitude_step(A, nu, a, dt), "A", "nu", "a", "dt")
    if out is not None:
        nu_arr = np.asarray(nu, dtype=float)
        gain = dt if np.all(nu_arr == 0) else (1 - np.exp(-2 * nu_arr * dt)) / (2 * nu_arr)
        np.testing.assert_allclose(out, A * np.exp(-2 * nu_arr * dt) + a * gain, rtol=1e-12)
    a_seq = data.draw(or_junk(st.sampled_from([np.array([0.1, 0.2, 0.0]),
                                               np.full((2, 2, 2), 0.1)])))
    traj = solver_error_or(lambda: amplitude_trajectory(A, nu, a_seq, dt), "A0", "nu", "a_seq",
                           "dt")
    if traj is not None:
        assert traj.shape[-1] == np.asarray(a_seq).shape[-1] + 1 and np.all(np.isfinite(traj))
