"""A field function of one bounded standard variable by its Chebyshev interpolant in ξ.

The Monte Carlo checks evaluate a model ξ ↦ w(·, ξ) on a fixed grid at 10⁵–10⁶ draws of
one standard variable ξ with a bounded support [a, b] (Legendre, Jacobi). Every model
here is analytic in ξ (the PINN composes tanh/SiLU/sin of affine maps of ξ; the
reference solvers and closed forms are analytic in ν(ξ)), so its Chebyshev interpolant

    p_N(ξ) = Σ_{j=0}^{N} c_j T_j(z),   z = (2ξ − a − b)/(b − a),

at the N + 1 Chebyshev–Lobatto points z_k = cos(πk/N) converges geometrically, and at
the degree where the coefficients reach round-off it reproduces the model to
float64 rounding: the same Monte Carlo statistics at a cost of N + 1 model evaluations
plus one (b, N+1) @ (N+1, F) product per chunk of draws.

:func:`chebyshev_interpolant` doubles N (16, 32, 64, ...; the Lobatto points nest, so
each doubling evaluates the model only at the new points) until (i) the last
coefficients are below ``tolerance`` × max |c| and (ii) the interpolant agrees with the
model at ``check_xi`` (independent points, e.g. seeded uniform draws) to ``tolerance``
× max |w|. Its :attr:`~ChebyshevInterpolant.max_deviation` is the measured relative
deviation at those points (reported by the validate stage); a model that does not
converge by ``max_degree`` gives None (the caller evaluates the model directly).

Coefficients (DCT-I of the values f_k = w(ξ_k)): c_j = (2/N) Σ''_k f_k cos(πjk/N), the
double prime halving the k = 0 and k = N terms, and c_0, c_N halved.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pinnpce.analysis.spacetime_norms import AnalysisError

__all__ = ["ChebyshevInterpolant", "chebyshev_interpolant", "lobatto_points"]

FieldFunction = Callable[[np.ndarray], np.ndarray]


def lobatto_points(degree: int) -> np.ndarray:
    """z_k = cos(πk/N), k = 0..N (N = ``degree``): ``(N+1,)`` on [-1, 1], descending."""
    return np.cos(np.pi * np.arange(degree + 1) / degree)


@dataclass(frozen=True)
class ChebyshevInterpolant:
    """ξ ``(b, 1)`` -> ``(b, *field)``: Σ_j c_j T_j(z(ξ)) (module docstring).

    Attributes:
        coefficients: ``(N+1, *field)`` c_j.
        low, high: the support [a, b] of ξ.
        max_deviation: max |p_N − w| / max |w| at the check points.
        evaluations: model evaluations used to build it (N + 1 nodes + the check points).
    """

    coefficients: np.ndarray
    low: float
    high: float
    max_deviation: float
    evaluations: int

    @property
    def degree(self) -> int:
        return self.coefficients.shape[0] - 1

    def __call__(self, xi: np.ndarray) -> np.ndarray:
        xi = np.asarray(xi, dtype=np.float64).reshape(-1)
        z = (2.0 * xi - (self.low + self.high)) / (self.high - self.low)
        if np.any(np.abs(z) > 1.0 + 1e-12):
            raise AnalysisError(f"xi outside the interpolation interval [{self.low}, "
                                f"{self.high}]: [{xi.min()}, {xi.max()}]")
        basis = np.polynomial.chebyshev.chebvander(np.clip(z, -1.0, 1.0), self.degree)
        flat = self.coefficients.reshape(self.degree + 1, -1)
        return (basis @ flat).reshape(len(xi), *self.coefficients.shape[1:])


def _coefficients(values: np.ndarray) -> np.ndarray:
    """DCT-I: ``values (N+1, F)`` at the Lobatto points -> Chebyshev coefficients ``(N+1, F)``."""
    n = values.shape[0] - 1
    k = np.arange(n + 1)
    weights = np.ones(n + 1)
    weights[[0, -1]] = 0.5
    table = np.cos(np.pi * np.outer(k, k) / n) * weights[None, :]  # (j, k)
    coefficients = (2.0 / n) * (table @ values)
    coefficients[[0, -1]] *= 0.5
    return coefficients


def chebyshev_interpolant(fn: FieldFunction, low: float, high: float, check_xi: np.ndarray,
                          *, tolerance: float = 1e-12,
                          start_degree: int = 16, max_degree: int = 256
                          ) -> ChebyshevInterpolant | None:
    """The interpolant of ``fn`` on [``low``, ``high``] at the first degree that passes both
    checks (module docstring), or None when none up to ``max_degree`` does.

    Args:
        fn: ξ ``(b, 1)`` -> ``(b, *field)`` float64, evaluated at the interpolation points.
        low, high: the (finite) support of ξ.
        check_xi: ``(n, 1)`` points of the independent check, inside [low, high].
        tolerance: relative size of the last coefficients and of the check deviation.
    """
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise AnalysisError(f"chebyshev_interpolant: needs a finite interval, got [{low}, {high}]")
    check_xi = np.asarray(check_xi, dtype=np.float64).reshape(-1, 1)
    truth_values = np.asarray(fn(check_xi), dtype=np.float64)
    scale = float(np.max(np.abs(truth_values))) or 1.0
    degree, values = start_degree, None
    evaluations = len(check_xi)
    while degree <= max_degree:
        xi = (0.5 * (high - low) * lobatto_points(degree) + 0.5 * (high + low))[:, None]
        if values is None:
            values = np.asarray(fn(xi), dtype=np.float64)
            evaluations += len(xi)
        else:  # the previous points are the even ones of the doubled set
            new = np.asarray(fn(xi[1::2]), dtype=np.float64)
            evaluations += len(new)
            merged = np.empty((degree + 1, *values.shape[1:]))
            merged[0::2], merged[1::2] = values, new
            values = merged
        coefficients = _coefficients(values.reshape(degree + 1, -1)).reshape(values.shape)
        tail = float(np.max(np.abs(coefficients[-3:]))) / (
            float(np.max(np.abs(coefficients))) or 1.0)
        if tail <= tolerance:
            interpolant = ChebyshevInterpolant(coefficients, float(low), float(high), 0.0,
                                               evaluations)
            deviation = float(np.max(np.abs(interpolant(check_xi) - truth_values))) / scale
            if deviation <= tolerance:
                return ChebyshevInterpolant(coefficients, float(low), float(high), deviation,
                                            evaluations)
        degree *= 2
    return None
