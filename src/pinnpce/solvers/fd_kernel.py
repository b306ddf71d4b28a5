"""Compiled kernel of the paper's upwind/implicit-Euler Burgers step, vectorised over samples.

One step n → n+1 of :class:`pinnpce.solvers.fd_burgers.UpwindImplicitBurgers`
(its module docstring gives the scheme) solves, for every sample b and every
Picard iterate w (the first is w = u^n),

    a_i u_{i−1} + d_i u_i + c_i u_{i+1} = u_i^n + h f_i,   indices mod nx,
    a_i = −(w_i⁺ + D),  d_i = 1 + 2D + w_i⁺ − w_i⁻,  c_i = w_i⁻ − D,
    w_i^± = max/min(w_i h/Δx, 0),  D = h ν_b / Δx²,

by the Thomas algorithm with the Sherman–Morrison correction for the two
corner entries (Numerical Recipes §2.7, the same reduction as
:func:`pinnpce.solvers.tridiagonal.solve_cyclic_tridiagonal`: γ = −d_0,
d_0 ← d_0 − γ, d_{nx−1} ← d_{nx−1} − c_{nx−1} a_0 / γ, a second right-hand side
(γ, 0, …, 0, c_{nx−1})). No pivoting: the matrices are diagonally dominant
M-matrices, so the elimination is stable without it.

The state is held grid-point-major, ``u (nx, B)``: every elimination step
updates B independent samples with contiguous loads, which the compiler turns
into SIMD instructions, while one sample alone is a serial chain of dependent
divisions. The coefficients are formed on the fly (no (B, nx) coefficient
arrays), and all ``n_steps`` steps run inside the kernel without returning to
Python. The kernels release the GIL (``nogil``), so blocks of samples can run
on threads (:mod:`pinnpce.solvers.batching`).

Needs numba (a declared dependency); :data:`HAVE_NUMBA` says whether it
imported. Without it the solver uses its numpy/LAPACK path (``backend="numpy"``).
"""

from __future__ import annotations

import numpy as np

try:  # numba is a dependency; the numpy path keeps the solver usable without it
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is absent
    numba = None

__all__ = ["HAVE_NUMBA", "implicit_upwind_steps"]

HAVE_NUMBA = numba is not None


def _jit(fn):  # type: ignore[no-untyped-def]
    if numba is None:  # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True, error_model="numpy", boundscheck=False)(fn)


@_jit
def _forward_row(w_i, u_i, f_i, h, cp_prev, x_prev, z_prev, cp_i, x_i, z_i,
                 diffusion, centre, scale, batch):  # pragma: no cover - compiled
    """Elimination of row i (0 < i < nx−1) for all samples; every argument is a (B,) row."""
    for b in range(batch):
        wr = w_i[b] * scale
        w_plus = max(wr, 0.0)
        w_minus = wr - w_plus
        a = -(w_plus + diffusion[b])
        inv = 1.0 / (centre[b] + w_plus - w_minus - a * cp_prev[b])
        cp_i[b] = (w_minus - diffusion[b]) * inv
        x_i[b] = (u_i[b] + h * f_i[b] - a * x_prev[b]) * inv
        z_i[b] = -a * z_prev[b] * inv


@_jit
def _backward_row(cp_i, x_i, z_i, x_next, z_next, batch):  # pragma: no cover - compiled
    """Back substitution of row i for both right-hand sides."""
    for b in range(batch):
        c = cp_i[b]
        x_i[b] -= c * x_next[b]
        z_i[b] -= c * z_next[b]


@_jit
def _combine_row(out_i, x_i, z_i, fact, batch):  # pragma: no cover - compiled
    """Sherman–Morrison combination u_i = x_i − fact·z_i."""
    for b in range(batch):
        out_i[b] = x_i[b] - fact[b] * z_i[b]


@_jit
def _steps(u, nu, f, h, dx, n_steps, picard):  # pragma: no cover - compiled
    nx, batch = u.shape
    field = f.shape[0] != 1
    cp = np.empty((nx, batch))
    x = np.empty((nx, batch))
    z = np.empty((nx, batch))
    iterate = np.empty((nx, batch))
    beta = np.empty(batch)
    alpha = np.empty(batch)
    gamma = np.empty(batch)
    fact = np.empty(batch)
    diffusion = np.empty(batch)
    centre = np.empty(batch)
    scale = h / dx
    for b in range(batch):
        diffusion[b] = h * nu[b] / dx**2
        centre[b] = 1.0 + 2.0 * diffusion[b]
    f_first = f[0]
    last = nx - 1
    f_last = f[last] if field else f_first
    for _ in range(n_steps):
        for it in range(picard):
            w = u if it == 0 else iterate
            for b in range(batch):  # row 0 with the Sherman–Morrison corner terms
                wr = w[0, b] * scale
                w_plus = max(wr, 0.0)
                w_minus = wr - w_plus
                a0 = -(w_plus + diffusion[b])
                d0 = centre[b] + w_plus - w_minus
                c0 = w_minus - diffusion[b]
                wr = w[last, b] * scale
                w_plus = max(wr, 0.0)
                beta[b] = a0
                alpha[b] = wr - w_plus - diffusion[b]
                gamma[b] = -d0
                inv = 1.0 / (d0 - gamma[b])
                cp[0, b] = c0 * inv
                x[0, b] = (u[0, b] + h * f_first[b]) * inv
                z[0, b] = gamma[b] * inv
            for i in range(1, last):
                _forward_row(w[i], u[i], f[i] if field else f_first, h, cp[i - 1], x[i - 1],
                             z[i - 1], cp[i], x[i], z[i], diffusion, centre, scale, batch)
            for b in range(batch):  # row nx−1 with the corrected diagonal
                wr = w[last, b] * scale
                w_plus = max(wr, 0.0)
                w_minus = wr - w_plus
                a = -(w_plus + diffusion[b])
                d = centre[b] + w_plus - w_minus - alpha[b] * beta[b] / gamma[b]
                inv = 1.0 / (d - a * cp[last - 1, b])
                x[last, b] = (u[last, b] + h * f_last[b] - a * x[last - 1, b]) * inv
                z[last, b] = (alpha[b] - a * z[last - 1, b]) * inv
            for i in range(last - 1, -1, -1):
                _backward_row(cp[i], x[i], z[i], x[i + 1], z[i + 1], batch)
            for b in range(batch):
                g = gamma[b]
                fact[b] = (x[0, b] + beta[b] * x[last, b] / g) / (
                    1.0 + z[0, b] + beta[b] * z[last, b] / g)
            out = u if it == picard - 1 else iterate
            for i in range(nx):
                _combine_row(out[i], x[i], z[i], fact, batch)


def implicit_upwind_steps(u: np.ndarray, nu: np.ndarray, f: np.ndarray, h: float, dx: float,
                          n_steps: int, picard: int) -> np.ndarray:
    """Advance ``n_steps`` implicit upwind Euler steps of size h in place (module docstring).

    Args:
        u: (nx, B) C-contiguous float64 state, grid-point-major; overwritten.
        nu: (B,) viscosities.
        f: (1, B) uniform or (nx, B) field forcing, held over the steps.
        h, dx: time step and grid spacing; n_steps ≥ 0; picard ≥ 1 Picard iterations.

    Returns:
        u ``(nx, B)``, the same array, advanced.
    """
    if not HAVE_NUMBA:  # pragma: no cover
        raise RuntimeError("implicit_upwind_steps needs numba (pip install numba)")
    if not (u.flags.c_contiguous and u.dtype == np.float64 and u.ndim == 2):
        raise ValueError("u must be a C-contiguous float64 (nx, B) array")
    nu = np.ascontiguousarray(nu, dtype=np.float64)
    f = np.ascontiguousarray(f, dtype=np.float64)
    if nu.shape != (u.shape[1],) or f.shape not in ((1, u.shape[1]), u.shape):
        raise ValueError(f"nu {nu.shape} must be (B,) and f {f.shape} (1, B) or (nx, B) "
                         f"for u of shape {u.shape}")
    if n_steps > 0:
        _steps(u, nu, f, float(h), float(dx), int(n_steps), int(picard))
    return u
