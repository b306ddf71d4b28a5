"""The paper's upwind/implicit-Euler Burgers solver: first order in space and time vs Cole–Hopf."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import get_case
from pinnpce.solvers import UpwindImplicitBurgers, cole_hopf_solution
from pinnpce.solvers.tridiagonal import solve_cyclic_tridiagonal

NU = np.array([0.008, 0.01, 0.012])
T_END = 1.0


def fd_error(nx: int, dt: float, picard_iterations: int = 1) -> float:
    """max over grid and ν of |u_FD − u_Cole–Hopf| at t = 1."""
    solver = UpwindImplicitBurgers(get_case("burgers"), nx, dt, picard_iterations)
    u0 = cole_hopf_solution(solver.x[None, :], 0.0, NU[:, None])
    u = solver.step(u0, NU, 0.0, int(round(T_END / dt)))
    return float(np.abs(u - cole_hopf_solution(solver.x[None, :], T_END, NU[:, None])).max())


def slope(h: np.ndarray, err: np.ndarray) -> float:
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def test_first_order_in_space() -> None:
    """dt = 2e-4 keeps the time error (~5e-6) far below the spatial error (>5e-4)."""
    nx = np.array([200, 400, 800])
    errors = np.array([fd_error(int(n), 2e-4) for n in nx])
    assert 0.85 < slope(4.0 / nx, errors) < 1.15, errors


def test_first_order_in_time() -> None:
    """nx = 2^16 keeps the spatial error (~1e-5) far below the time error (>1e-3)."""
    dts = np.array([0.2, 0.1, 0.05])
    errors = np.array([fd_error(2**16, float(dt)) for dt in dts])
    assert 0.9 < slope(dts, errors) < 1.1, errors


def test_picard_iterations_converge_to_nonlinear_implicit_euler() -> None:
    solver = [UpwindImplicitBurgers(get_case("burgers"), 128, 0.05, p) for p in (1, 4, 12, 13)]
    u0 = cole_hopf_solution(solver[0].x[None, :], 0.0, NU[:, None])
    u = [s.step(u0, NU, 0.0, 10) for s in solver]
    assert np.abs(u[3] - u[2]).max() < 1e-12 < np.abs(u[0] - u[3]).max()


def test_batched_equals_per_sample() -> None:
    solver = UpwindImplicitBurgers(get_case("burgers"), 64, 0.05)
    u0 = cole_hopf_solution(solver.x[None, :], 0.0, NU[:, None])
    t = np.linspace(0, 1, 4)
    batched = solver.solve(u0, NU, t)
    for b in range(NU.size):
        np.testing.assert_allclose(batched[b], solver.solve(u0[b:b + 1], NU[b], t)[0],
                                   rtol=0, atol=1e-15)


def test_cyclic_tridiagonal_matches_dense_solve() -> None:
    rng = np.random.default_rng(3)
    a, c = rng.uniform(-1, 0, (4, 9)), rng.uniform(-1, 0, (4, 9))
    b = 2.5 + rng.uniform(0, 1, (4, 9))
    r = rng.standard_normal((4, 9))
    inputs = [v.copy() for v in (a, b, c, r)]
    x = solve_cyclic_tridiagonal(a, b, c, r)
    for given, kept in zip((a, b, c, r), inputs, strict=True):
        np.testing.assert_array_equal(given, kept)  # inputs untouched without overwrite=True
    for m in range(4):
        dense = np.diag(b[m]) + np.diag(a[m, 1:], -1) + np.diag(c[m, :-1], 1)
        dense[0, -1], dense[-1, 0] = a[m, 0], c[m, -1]
        np.testing.assert_allclose(dense @ x[m], r[m], atol=1e-13)


def test_uniform_forcing_on_a_constant_state_is_integrated_exactly() -> None:
    """u ≡ c with uniform U: every difference vanishes, so u = c + U t (implicit Euler is exact)."""
    solver = UpwindImplicitBurgers(get_case("burgers"), 64, 0.05)
    u = solver.step(np.full((3, 64), 0.2), NU, forcing=np.array([0.3, -0.1, 0.0]), n_steps=10)
    expected = 0.2 + np.array([0.3, -0.1, 0.0])[:, None] * 0.5
    np.testing.assert_allclose(u, np.broadcast_to(expected, u.shape), atol=1e-14)


def test_rejects_other_cases_and_bad_arguments() -> None:
    with pytest.raises(ValueError, match="has no UpwindBurgersForm"):
        UpwindImplicitBurgers(get_case("kdv"), 64, 0.01)
    with pytest.raises(ValueError, match="picard_iterations"):
        UpwindImplicitBurgers(get_case("burgers"), 64, 0.01, picard_iterations=0)
