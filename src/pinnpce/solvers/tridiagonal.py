"""Batched periodic (cyclic) tridiagonal solves, vectorised over a leading batch axis.

Solves, for every batch member independently,

    a_i x_{i−1} + b_i x_i + c_i x_{i+1} = r_i,   i = 0..n−1, indices mod n,

with the Sherman–Morrison correction for the two corner entries (Numerical
Recipes §2.7): the B·n unknowns of the whole batch form one block-decoupled
tridiagonal system, solved by a single LAPACK ``dgtsv`` call (no Python loop
over samples or rows). The Sherman–Morrison reduction divides by b_0, so the
matrices should be diagonally dominant, as the implicit upwind/diffusion
matrices are (M-matrices).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgtsv as _dgtsv

__all__ = ["solve_cyclic_tridiagonal"]


def _checked_systems(
    lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray, overwrite: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """float64 (B, n) copies of the bands (views when ``overwrite`` allows) and the rhs.

    Raises ValueError unless all four share one (B, n) shape with n >= 3.
    """
    def prepared(v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        return v if overwrite and v.flags.c_contiguous and v.flags.writeable else v.copy()

    a, b, c = prepared(lower), prepared(diag), prepared(upper)
    r = np.asarray(rhs, dtype=np.float64)
    if not (a.shape == b.shape == c.shape == r.shape) or b.ndim != 2:
        raise ValueError(
            f"lower, diag, upper, rhs must share one (B, n) shape, got "
            f"{a.shape}, {b.shape}, {c.shape}, {r.shape}"
        )
    if b.shape[1] < 3:
        raise ValueError(f"cyclic tridiagonal solve needs n >= 3 unknowns, got {b.shape[1]}")
    return a, b, c, r


def solve_cyclic_tridiagonal(
    lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray,
    overwrite: bool = False,
) -> np.ndarray:
    """Solve the periodic tridiagonal systems above.

    Args:
        lower: a (B, n), a_0 is the corner coefficient of x_{n−1} in row 0.
        diag: b (B, n).
        upper: c (B, n), c_{n−1} is the corner coefficient of x_0 in row n−1.
        rhs: r (B, n).
        overwrite: allow ``lower``, ``diag`` and ``upper`` (C-contiguous float64)
            to be overwritten, saving three copies (the solvers pass fresh arrays).

    Returns:
        x (B, n), float64.

    The B systems are laid end to end as one tridiagonal system of B·n unknowns
    with zero couplings between blocks; the Sherman–Morrison vector is a second
    right-hand side of the same LAPACK ``dgtsv`` call (one factorisation).
    """
    a, b, c, r = _checked_systems(lower, diag, upper, rhs, overwrite)
    batch, n = b.shape
    beta = a[:, 0].copy()  # row 0, column n−1
    alpha = c[:, n - 1].copy()  # row n−1, column 0
    gamma = -b[:, 0]
    b[:, 0] -= gamma
    b[:, n - 1] -= alpha * beta / gamma
    a[:, 0] = 0.0  # no coupling between consecutive blocks
    c[:, n - 1] = 0.0
    both = np.empty((2, batch * n))  # Fortran-ordered (B·n, 2) right-hand sides
    both[0] = r.reshape(-1)
    both[1] = 0.0
    sm = both[1].reshape(batch, n)
    sm[:, 0] = gamma
    sm[:, n - 1] = alpha
    _, _, _, sol, info = _dgtsv(a.reshape(-1)[1:], b.reshape(-1), c.reshape(-1)[:-1], both.T,
                                overwrite_dl=1, overwrite_d=1, overwrite_du=1, overwrite_b=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"tridiagonal solve failed (LAPACK dgtsv info={info})")
    x = sol[:, 0].reshape(batch, n)
    z = sol[:, 1].reshape(batch, n)
    fact = (x[:, 0] + beta * x[:, n - 1] / gamma) / (1.0 + z[:, 0] + beta * z[:, n - 1] / gamma)
    x -= fact[:, None] * z
    return x
