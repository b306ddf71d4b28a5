"""The compiled FD Burgers kernel equals the numpy/LAPACK path and the dense implicit step."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import get_case
from pinnpce.solvers import SolverInputError, UpwindImplicitBurgers, cole_hopf_solution
from pinnpce.solvers.fd_kernel import HAVE_NUMBA, implicit_upwind_steps

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")

NU = np.array([0.008, 0.0093, 0.01, 0.0111, 0.012])


def solvers(nx: int, dt: float, picard: int = 1, **kw) -> tuple:
    case = get_case("burgers")
    return tuple(UpwindImplicitBurgers(case, nx, dt, picard, backend=b, **kw)
                 for b in ("numba", "numpy"))


def initial(solver: UpwindImplicitBurgers, nu: np.ndarray = NU) -> np.ndarray:
    return cole_hopf_solution(solver.x[None, :], 0.0, nu[:, None])


def test_auto_backend_is_numba() -> None:
    assert UpwindImplicitBurgers(get_case("burgers"), 16, 0.1).backend == "numba"


@pytest.mark.parametrize("picard", [1, 3])
@pytest.mark.parametrize("forcing", ["zero", "uniform", "per_sample", "field"])
def test_kernel_equals_numpy_path(picard: int, forcing: str) -> None:
    fast, ref = solvers(64, 0.05, picard)
    rng = np.random.default_rng(1)
    f = {"zero": 0.0, "uniform": 0.3, "per_sample": rng.uniform(-1, 1, NU.size),
         "field": rng.uniform(-1, 1, (NU.size, 64))}[forcing]
    u0 = initial(fast)
    np.testing.assert_allclose(fast.step(u0, NU, f, 25), ref.step(u0, NU, f, 25),
                               rtol=0, atol=1e-12)


def test_solve_with_callable_forcing_equals_numpy_path() -> None:
    fast, ref = solvers(48, 0.04, chunk=2)  # several blocks of samples
    t = np.linspace(0.0, 1.0, 6)
    def forcing(s: float) -> float:
        return 0.5 * np.sin(3.0 * s)

    u0 = initial(fast)
    np.testing.assert_allclose(fast.solve(u0, NU, t, forcing), ref.solve(u0, NU, t, forcing),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.solve(u0, NU, t), ref.solve(u0, NU, t), rtol=0, atol=1e-12)


def test_one_step_solves_the_dense_cyclic_system() -> None:
    """u¹ from the kernel satisfies the implicit upwind equations (module docstring) to 1e-13."""
    nx, h, nu = 32, 0.07, 0.01
    solver = UpwindImplicitBurgers(get_case("burgers"), nx, h, backend="numba")
    u0 = initial(solver, np.array([nu]))[0] + 0.2
    u1 = solver.step(u0[None], nu, 0.4)[0]
    dx = solver.dx
    wr = u0 * h / dx
    wp, wm = np.maximum(wr, 0.0), np.minimum(wr, 0.0)
    d = h * nu / dx**2
    a = np.zeros((nx, nx))
    for i in range(nx):
        a[i, (i - 1) % nx] += -(wp[i] + d)
        a[i, i] += 1.0 + 2.0 * d + wp[i] - wm[i]
        a[i, (i + 1) % nx] += wm[i] - d
    np.testing.assert_allclose(a @ u1, u0 + h * 0.4, rtol=0, atol=1e-13)


def test_results_do_not_depend_on_blocks_or_threads() -> None:
    case = get_case("burgers")
    nu = np.linspace(0.008, 0.012, 11)
    base = UpwindImplicitBurgers(case, 40, 0.05, chunk=128)
    u0 = initial(base, nu)
    ref = base.step(u0, nu, 0.2, 12)
    for chunk, workers in ((1, 1), (3, 2), (4, 3)):
        other = UpwindImplicitBurgers(case, 40, 0.05, chunk=chunk, workers=workers)
        np.testing.assert_array_equal(other.step(u0, nu, 0.2, 12), ref)


def test_kernel_checks_its_arrays() -> None:
    u = np.zeros((8, 3))
    with pytest.raises(ValueError, match="C-contiguous"):
        implicit_upwind_steps(u.T, np.ones(3), np.zeros((1, 3)), 0.1, 0.1, 1, 1)
    with pytest.raises(ValueError, match=r"\(1, B\) or \(nx, B\)"):
        implicit_upwind_steps(u, np.ones(3), np.zeros((2, 3)), 0.1, 0.1, 1, 1)


def test_unknown_backend_is_refused() -> None:
    with pytest.raises(SolverInputError, match="backend"):
        UpwindImplicitBurgers(get_case("burgers"), 16, 0.1, backend="fortran")


@pytest.mark.parametrize("batch", [1, 3])
def test_input_state_is_left_unchanged(batch: int) -> None:
    """The kernel works in place on a copy; a (1, nx) state's transpose is contiguous, so
    it must be copied explicitly."""
    fast, _ = solvers(32, 0.05)
    u0 = initial(fast)[:batch]
    before = u0.copy()
    fast.step(u0, NU[:batch], 0.1, 3)
    fast.solve(u0, NU[:batch], np.linspace(0.0, 0.2, 3))
    np.testing.assert_array_equal(u0, before)

