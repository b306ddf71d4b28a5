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


def _block_tridiagonal_solve(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray
) -> np.ndarray:
    """Non-periodic solves of all batch members as one decoupled banded system.

    a, b, c: (B, n) (a[:, 0] and c[:, -1] ignored), d: (B, n, m) -> (B, n, m).
    The B systems are laid end to end with zero couplings between blocks and
    solved by one LAPACK ``dgtsv`` call (Gaussian elimination with partial pivoting).
    """
    batch, n = b.shape
    sub = a.copy()
    sub[:, 0] = 0.0
    sup = c.copy()
    sup[:, -1] = 0.0
    rhs = np.ascontiguousarray(d.reshape(batch * n, -1))
    _, _, _, x, info = _dgtsv(sub.reshape(-1)[1:], b.reshape(-1).copy(), sup.reshape(-1)[:-1], rhs)
    if info != 0:
        raise np.linalg.LinAlgError(f"tridiagonal solve failed (LAPACK dgtsv info={info})")
    return x.reshape(batch, n, -1)


def solve_cyclic_tridiagonal(
    lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray
) -> np.ndarray:
    """Solve the periodic tridiagonal systems above.

    Args:
        lower: a (B, n), a_0 is the corner coefficient of x_{n−1} in row 0.
        diag: b (B, n).
        upper: c (B, n), c_{n−1} is the corner coefficient of x_0 in row n−1.
        rhs: r (B, n).

    Returns:
        x (B, n), float64.
    """
    a, b, c, r = (np.asarray(v, dtype=np.float64) for v in (lower, diag, upper, rhs))
    n = b.shape[1]
    if n < 3:
        raise ValueError(f"cyclic tridiagonal solve needs n >= 3 unknowns, got {n}")
    beta = a[:, 0]  # row 0, column n−1
    alpha = c[:, n - 1]  # row n−1, column 0
    gamma = -b[:, 0]
    bb = b.copy()
    bb[:, 0] = b[:, 0] - gamma
    bb[:, n - 1] = b[:, n - 1] - alpha * beta / gamma
    sm = np.zeros_like(b)
    sm[:, 0] = gamma
    sm[:, n - 1] = alpha
    both = _block_tridiagonal_solve(a, bb, c, np.stack([r, sm], axis=-1))
    x, z = both[..., 0], both[..., 1]
    fact = (x[:, 0] + beta * x[:, n - 1] / gamma) / (1.0 + z[:, 0] + beta * z[:, n - 1] / gamma)
    return x - fact[:, None] * z
