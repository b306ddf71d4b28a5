"""The paper's Monte Carlo baseline solver for Burgers: upwind finite differences + implicit Euler.

Paper, Case Study I: "an upwind finite-difference scheme was used with an
implicit Euler scheme for time integration". On the periodic grid
x_i = iΔx (Δx = L/nx) the step n → n+1 solves, for every sample,

    (u_i − u_i^n)/Δt + w_i⁺ (u_i − u_{i−1})/Δx + w_i⁻ (u_{i+1} − u_i)/Δx
        = ν (u_{i+1} − 2u_i + u_{i−1})/Δx² + f_i,

first-order upwind convection (w⁺ = max(w, 0), w⁻ = min(w, 0)), centred
diffusion, indices mod nx. The nonlinearity is resolved by **Picard
iteration** on the advecting velocity w: the first iterate uses w = u^n (the
linearised implicit Euler scheme, first order in time like implicit Euler
itself; the default, ``picard_iterations=1``); each further iteration re-solves
with w = the latest iterate, converging to the fully implicit (nonlinear)
Euler step. Each linear system is cyclic tridiagonal and diagonally dominant.
Two backends solve a whole block of samples at once (the batch is processed in
cache-sized blocks of ``chunk`` samples, on ``workers`` threads:
:mod:`pinnpce.solvers.batching`; results do not depend on the blocking):

* ``numba`` (the default where numba imports): the compiled kernel of
  :mod:`pinnpce.solvers.fd_kernel`, the state held grid-point-major so each
  elimination step is SIMD across samples, all steps inside the kernel, the
  GIL released;
* ``numpy``: coefficient arrays built with numpy and one LAPACK ``dgtsv`` call
  per block (:func:`pinnpce.solvers.tridiagonal.solve_cyclic_tridiagonal`).

They agree to rounding (tests/solvers/test_fd_kernel.py).

The scheme is first order in Δx and Δt (tests/solvers/test_fd_burgers.py
measures both against Cole–Hopf).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from pinnpce.pdes.base import PDECase, UpwindBurgersForm, periodic_grid, require
from pinnpce.solvers.arguments import (
    check_choice,
    check_grid_size,
    check_non_negative_int,
    check_parameter_bound,
    check_positive_step,
    finite_array,
)
from pinnpce.solvers.batching import BatchChunks, batch_rows
from pinnpce.solvers.fd_kernel import HAVE_NUMBA, implicit_upwind_steps
from pinnpce.solvers.spectral1d import (
    SolverInputError,
    as_batch_parameter,
    check_batch_state,
)
from pinnpce.solvers.tridiagonal import solve_cyclic_tridiagonal

__all__ = ["FD_BACKENDS", "UpwindImplicitBurgers"]

#: ``backend`` values: ``auto`` is ``numba`` where numba imports, else ``numpy``.
FD_BACKENDS = ("auto", "numba", "numpy")


class UpwindImplicitBurgers:
    """Batched upwind/implicit-Euler Burgers solver (see module docstring).

    Args:
        case: a case of the :class:`~pinnpce.pdes.base.UpwindBurgersForm` (Burgers); its
            length L sets the grid and ``case.viscosity(ν)`` the diffusion coefficient.
        nx: grid points (≥ 3); x = periodic_grid(L, nx).
        dt: time step.
        picard_iterations: Picard iterations per step (1 = linearised implicit Euler).
        chunk: samples per vectorised block (cache locality; results do not depend on it).
        workers: threads advancing blocks concurrently (1 = the calling thread only).
        backend: one of :data:`FD_BACKENDS` (module docstring).
    """

    def __init__(self, case: PDECase, nx: int, dt: float, picard_iterations: int = 1,
                 chunk: int = 128, workers: int = 1, backend: str = "auto") -> None:
        require(case, UpwindBurgersForm, "the upwind implicit-Euler finite differences")
        nx = check_grid_size(nx, "nx", 3)
        dt = check_positive_step(dt, "dt")
        if check_non_negative_int(picard_iterations, "picard_iterations") < 1:
            raise SolverInputError(
                f"picard_iterations must be an integer >= 1, got {picard_iterations}"
            )
        backend = check_choice(backend, "backend", FD_BACKENDS)
        if backend == "numba" and not HAVE_NUMBA:
            raise SolverInputError("backend 'numba' needs numba: pip install numba, "
                                   "or use backend='numpy'")
        self.backend = ("numba" if HAVE_NUMBA else "numpy") if backend == "auto" else backend
        try:
            self.chunks = BatchChunks(chunk, workers)
        except ValueError as err:
            raise SolverInputError(str(err)) from None
        self.case = case
        self.nx = int(nx)
        self.dt = float(dt)
        self.picard_iterations = int(picard_iterations)
        self.length = float(case.lengths[0])
        self.x = periodic_grid(self.length, self.nx)
        self.dx = self.length / self.nx

    def _forcing_field(self, forcing: Any, batch: int) -> np.ndarray:
        f = finite_array(0.0 if forcing is None else forcing, "forcing")
        if f.ndim == 0:
            return np.full((batch, 1), float(f))
        if f.ndim == 1 and f.shape[0] in (1, batch):
            return np.broadcast_to(f, (batch,))[:, None]
        if f.ndim == 2 and f.shape[1] == self.nx and f.shape[0] in (1, batch):
            return np.broadcast_to(f, (batch, self.nx))
        raise SolverInputError(
            f"forcing of shape {f.shape} must be a scalar, (B,)=({batch},) uniform values "
            f"or a (B, nx)=({batch}, {self.nx}) field"
        )

    def _implicit_step(
        self, u: np.ndarray, nu_col: np.ndarray, f: np.ndarray, h: float
    ) -> np.ndarray:
        diffusion = h * nu_col / self.dx**2
        rhs = u + h * f
        w = u
        for _ in range(self.picard_iterations):
            wr = w * (h / self.dx)
            w_plus = np.maximum(wr, 0.0)
            w_minus = wr - w_plus  # min(wr, 0)
            lower = w_plus + diffusion
            np.negative(lower, out=lower)
            upper = w_minus - diffusion
            diag = w_plus - w_minus  # |w| h/dx
            diag += 1.0 + 2.0 * diffusion
            w = solve_cyclic_tridiagonal(lower, diag, upper, rhs, overwrite=True)
        return w

    @staticmethod
    def _sample_nu(nu_rows: np.ndarray, batch: int) -> np.ndarray:
        """(B,) viscosities from a (B, 1) or (1, 1) column."""
        return np.ascontiguousarray(np.broadcast_to(nu_rows, (batch, 1))[:, 0])

    def _check(self, u: Any, nu: Any) -> tuple[np.ndarray, np.ndarray]:
        """(u (B, nx), the diffusion coefficient μ(ν) as a (B, 1) column)."""
        nu_col = check_parameter_bound(self.case, as_batch_parameter(nu))
        nu_col = np.asarray(self.case.viscosity(nu_col), dtype=np.float64)  # (B, 1)
        return check_batch_state(u, nu_col, self.nx), nu_col

    def step(self, u: Any, nu: Any, forcing: Any = 0.0, n_steps: int = 1) -> np.ndarray:
        """Advance ``n_steps`` implicit-Euler steps of size dt with constant forcing.

        Args:
            u: (B, nx) state; nu: scalar or (B,); forcing: scalar, (B,) uniform or (B, nx) field.

        Returns:
            (B, nx) state after n_steps·dt.
        """
        return self.step_inputs(u, nu, [forcing], n_steps)

    def step_inputs(self, u: Any, nu: Any, inputs: Any, n_steps: int = 1) -> np.ndarray:
        """Piecewise-constant forcing: ``inputs[k]`` held for ``n_steps`` steps, k = 0..K−1.

        Each forcing as in :meth:`step` (which is the case K = 1); the state stays in the
        kernel's layout between inputs, so this equals K successive :meth:`step` calls
        without their transposes. Returns the (B, nx) final state.
        """
        u, nu_col = self._check(u, nu)
        n_steps = check_non_negative_int(n_steps, "n_steps")
        fields = [self._forcing_field(f, u.shape[0]) for f in inputs]

        def advance_rows(rows: slice) -> np.ndarray:
            block = _Block(self, u[rows], batch_rows(nu_col, rows))
            for f in fields:
                block.advance(batch_rows(f, rows), self.dt, int(n_steps))
            return block.state()

        return self.chunks.run(advance_rows, u.shape[0])

    def solve(
        self, u0: Any, nu: Any, t_out: Any, forcing: Callable[[float], Any] | None = None
    ) -> np.ndarray:
        """Trajectory at ``t_out`` ((nt,) increasing): (B, nt, nx), out[:, 0] = u0.

        Each output interval is split into ceil(Δt_out/dt) equal steps; ``forcing``
        is None or a callable t -> forcing as in :meth:`step`, held over each step (called
        once per block of samples; with ``workers`` > 1 from worker threads, so it must be a
        pure function of t).
        """
        u, nu_col = self._check(u0, nu)
        t_out = finite_array(t_out, "t_out")
        if t_out.ndim != 1 or t_out.size < 1 or np.any(np.diff(t_out) <= 0):
            raise SolverInputError("t_out must be a strictly increasing (nt,) array")
        def solve_rows(rows: slice) -> np.ndarray:
            block = _Block(self, u[rows], batch_rows(nu_col, rows))
            batch = u[rows].shape[0]
            out = np.empty((batch, t_out.size, self.nx))
            out[:, 0] = u[rows]
            for j in range(1, t_out.size):
                span = t_out[j] - t_out[j - 1]
                n = max(1, int(np.ceil(span / self.dt - 1e-9)))
                h = span / n
                if forcing is None:
                    block.advance(self._forcing_field(None, batch), h, n)
                else:
                    for i in range(n):
                        f = batch_rows(forcing(t_out[j - 1] + i * h), rows)
                        block.advance(self._forcing_field(f, batch), h, 1)
                out[:, j] = block.state()
            return out

        return self.chunks.run(solve_rows, u.shape[0])


class _Block:
    """One block of samples advanced by the solver's backend; the numba kernel's
    grid-point-major copy of the state is kept between calls."""

    def __init__(self, solver: UpwindImplicitBurgers, u_rows: np.ndarray,
                 nu_rows: np.ndarray) -> None:
        self.solver = solver
        self.compiled = solver.backend == "numba"
        if self.compiled:
            self.u = np.array(u_rows.T, order="C")  # a copy: the kernel works in place
            self.nu = solver._sample_nu(nu_rows, u_rows.shape[0])
        else:
            self.u, self.nu = u_rows, nu_rows

    def advance(self, f_rows: np.ndarray, h: float, n_steps: int) -> None:
        """``n_steps`` steps of size h with the (B, 1) or (B, nx) forcing ``f_rows``."""
        s = self.solver
        if self.compiled:
            implicit_upwind_steps(self.u, self.nu, f_rows.T, h, s.dx, n_steps,
                                  s.picard_iterations)
            return
        for _ in range(n_steps):
            self.u = s._implicit_step(self.u, self.nu, f_rows, h)

    def state(self) -> np.ndarray:
        """The (B, nx) state."""
        return self.u.T if self.compiled else self.u
