"""The Taylor–Green amplitude of a velocity field (the scalar fig:NS_pce_validation plots).

For the Taylor–Green vortex (u, v) = A(t) (−sin y cos x, sin x cos y)
(eqs. ns_u, ns_v). The amplitude of any periodic field is its L² projection
onto that mode,

    A(t) = ⟨(u, v), φ⟩ / ⟨φ, φ⟩,   φ = (−sin y cos x, sin x cos y),

with ⟨·,·⟩ the periodic trapezoid sum over the grid (exact for the mode).
It is linear, so E[A] = A(E[(u, v)]) and the PCE coefficients of A are the
amplitudes of the coefficient fields.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pinnpce.analysis.spacetime_norms import AnalysisError
from pinnpce.pdes.navier_stokes import taylor_green_fields

__all__ = ["taylor_green_amplitude_of"]


def taylor_green_amplitude_of(velocity: np.ndarray, grid: Mapping[str, np.ndarray]) -> np.ndarray:
    """A(t) of ``velocity (..., 2, nt, nx, ny)`` (components u, v) on ``grid``; ``(..., nt)``."""
    v = np.asarray(velocity, dtype=np.float64)
    x, y = np.asarray(grid["x"]), np.asarray(grid["y"])
    if v.ndim < 4 or v.shape[-4] != 2 or v.shape[-2:] != (x.size, y.size):
        raise AnalysisError(
            f"velocity: expected (..., 2, nt, {x.size}, {y.size}) with components (u, v); "
            f"got {v.shape}"
        )
    phi_u, phi_v, _ = taylor_green_fields(x[:, None], y[None, :], 1.0)
    phi = np.stack([phi_u, phi_v])  # (2, nx, ny)
    num = np.einsum("...ctxy,cxy->...t", v, phi)
    return num / float(np.sum(phi * phi))
