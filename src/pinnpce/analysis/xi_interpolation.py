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

M > 1 (:func:`tensor_chebyshev_interpolant`): with ξ = (ξ_1, ..., ξ_M), each bounded, the
tensor interpolant p(ξ) = Σ_j c_j Π_k T_{j_k}(z_k) at the tensor Lobatto points of degrees
(N_1, ..., N_M), the coefficients the DCT-I above along each axis in turn. Every N_k starts
at 8 and doubles (8, 16, 32, 64, ...; the points nest along each axis, so a doubling
evaluates the model only at the new points) while the last coefficients *along axis k*
(max |c_j| over j_k ∈ {N_k − 2, N_k − 1, N_k} and every other index) exceed ``tolerance`` ×
max |c|; when every axis passes, the same independent check as M = 1 decides (at failure
every axis doubles). A model that needs more than ``max_points`` tensor nodes Π_k (N_k + 1)
or a degree above ``max_degree`` gives None (the caller evaluates it directly). Evaluating
p costs one ``(b, Π_k (N_k+1)) @ (Π_k (N_k+1), F)`` product per chunk of b draws.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pinnpce.analysis.spacetime_norms import AnalysisError

__all__ = ["CHECK_DRAWS", "ChebyshevInterpolant", "TensorChebyshevInterpolant",
           "chebyshev_interpolant", "lobatto_points", "tensor_chebyshev_interpolant"]

#: Independent draws of ξ at which a validate stage checks an interpolant against its model
#: (M = 1, :mod:`pinnpce.analysis.validation_study`, and M > 1,
#: :mod:`pinnpce.analysis.multi_validation`).
CHECK_DRAWS = 64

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


# --- M > 1: the tensor Chebyshev interpolant in (ξ_1, ..., ξ_M) ---------------------------


def _row_kronecker(vanders: list[np.ndarray]) -> np.ndarray:
    """Row-wise Kronecker product of ``(b, n_k)`` tables -> ``(b, Π n_k)``, C order."""
    rows = vanders[0]
    for table in vanders[1:]:
        rows = (rows[:, :, None] * table[:, None, :]).reshape(len(rows), -1)
    return rows


@dataclass(frozen=True)
class TensorChebyshevInterpolant:
    """ξ ``(b, M)`` -> ``(b, *field)``: Σ_j c_j Π_k T_{j_k}(z_k(ξ_k)) (section M > 1).

    Attributes:
        coefficients: ``(N_1+1, ..., N_M+1, *field)`` c_j.
        low, high: ``(M,)`` the support [a_k, b_k] of each ξ_k.
        max_deviation: max |p − w| / max |w| at the check points.
        evaluations: model evaluations used to build it (the tensor nodes + the check points).
    """

    coefficients: np.ndarray
    low: np.ndarray
    high: np.ndarray
    max_deviation: float
    evaluations: int

    @property
    def degrees(self) -> tuple[int, ...]:
        """(N_1, ..., N_M): the degree in each ξ_k."""
        return tuple(n - 1 for n in self.coefficients.shape[:len(self.low)])

    def __call__(self, xi: np.ndarray) -> np.ndarray:
        m = len(self.low)
        xi = np.asarray(xi, dtype=np.float64).reshape(-1, m)
        z = (2.0 * xi - (self.low + self.high)) / (self.high - self.low)
        if np.any(np.abs(z) > 1.0 + 1e-12):
            raise AnalysisError(f"xi outside the interpolation box [{self.low.tolist()}, "
                                f"{self.high.tolist()}]: [{xi.min(axis=0)}, {xi.max(axis=0)}]")
        z = np.clip(z, -1.0, 1.0)
        rows = _row_kronecker([np.polynomial.chebyshev.chebvander(z[:, k], n)
                               for k, n in enumerate(self.degrees)])
        field = self.coefficients.shape[m:]
        return (rows @ self.coefficients.reshape(rows.shape[1], -1)).reshape(len(xi), *field)


def _tensor_coefficients(values: np.ndarray, m: int) -> np.ndarray:
    """DCT-I along each of the first ``m`` axes: ``values (N_1+1, ..., N_M+1, *field)`` at
    the tensor Lobatto points -> tensor Chebyshev coefficients, the same shape."""
    out = values
    for axis in range(m):
        moved = np.moveaxis(out, axis, 0)
        flat = _coefficients(moved.reshape(moved.shape[0], -1)).reshape(moved.shape)
        out = np.moveaxis(flat, 0, axis)
    return out


def _tensor_points(low: np.ndarray, high: np.ndarray, axes: list[np.ndarray]) -> np.ndarray:
    """The tensor grid of the standard points ``axes[k]`` (``(n_k,)`` in [-1, 1]) mapped to
    [low_k, high_k]: ``(Π n_k, M)``, C order (the last axis fastest)."""
    mapped = [0.5 * (h - lo) * a + 0.5 * (h + lo) for lo, h, a in zip(low, high, axes,
                                                                      strict=True)]
    return np.stack([g.reshape(-1) for g in np.meshgrid(*mapped, indexing="ij")], axis=1)


def _refine_axis(fn: FieldFunction, values: np.ndarray, degrees: list[int], axis: int,
                 low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``values`` at the tensor Lobatto points of ``degrees`` with ``degrees[axis]`` doubled:
    the old points are the even ones along ``axis``; only the odd ones are evaluated."""
    m = len(degrees)
    doubled = 2 * degrees[axis]
    axes = [lobatto_points(n) for n in degrees]
    axes[axis] = lobatto_points(doubled)[1::2]
    new = np.asarray(fn(_tensor_points(low, high, axes)), dtype=np.float64)
    shape = [len(a) for a in axes]
    new = new.reshape(*shape, *values.shape[m:])
    merged_shape = list(values.shape)
    merged_shape[axis] = doubled + 1
    merged = np.empty(merged_shape)
    even = [slice(None)] * m
    odd = [slice(None)] * m
    even[axis], odd[axis] = slice(0, None, 2), slice(1, None, 2)
    merged[tuple(even)], merged[tuple(odd)] = values, new
    return merged


def _axis_tails(coefficients: np.ndarray, m: int) -> np.ndarray:
    """``(M,)``: max |c| over the last 3 indices along each ξ axis, over max |c|."""
    peak = float(np.max(np.abs(coefficients))) or 1.0
    return np.array([float(np.max(np.abs(np.take(coefficients, [-3, -2, -1], axis=k))))
                     for k in range(m)]) / peak


def tensor_chebyshev_interpolant(fn: FieldFunction, low: np.ndarray, high: np.ndarray,
                                 check_xi: np.ndarray, *, tolerance: float = 1e-12,
                                 start_degree: int = 8, max_degree: int = 256,
                                 max_points: int = 4225) -> TensorChebyshevInterpolant | None:
    """The tensor interpolant of ``fn`` on the box Π_k [low_k, high_k] (section M > 1), or
    None when no degrees within ``max_degree`` per axis and ``max_points`` nodes pass.

    Args:
        fn: ξ ``(b, M)`` -> ``(b, *field)`` float64, evaluated at the interpolation points.
        low, high: ``(M,)`` the finite support of each ξ_k.
        check_xi: ``(n, M)`` points of the independent check, inside the box.
        tolerance: relative size of the last coefficients along every axis and of the
            check deviation (the same test as :func:`chebyshev_interpolant` per axis).
        start_degree, max_degree: the first degree of every axis and the largest allowed.
        max_points: the most tensor nodes Π_k (N_k + 1) (the model evaluations).
    """
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
        raise AnalysisError(f"tensor_chebyshev_interpolant: needs a finite box, got "
                            f"[{low.tolist()}, {high.tolist()}]")
    m = len(low)
    check_xi = np.asarray(check_xi, dtype=np.float64).reshape(-1, m)
    truth_values = np.asarray(fn(check_xi), dtype=np.float64)
    scale = float(np.max(np.abs(truth_values))) or 1.0
    degrees = [int(start_degree)] * m
    if int(np.prod([n + 1 for n in degrees])) > max_points:
        return None
    nodes = _tensor_points(low, high, [lobatto_points(n) for n in degrees])
    values = np.asarray(fn(nodes), dtype=np.float64)
    values = values.reshape(*[n + 1 for n in degrees], *values.shape[1:])
    while True:
        coefficients = _tensor_coefficients(values, m)
        refine = [int(k) for k in np.flatnonzero(_axis_tails(coefficients, m) > tolerance)]
        if not refine:
            interpolant = TensorChebyshevInterpolant(coefficients, low, high, 0.0, 0)
            deviation = float(np.max(np.abs(interpolant(check_xi) - truth_values))) / scale
            if deviation <= tolerance:
                evaluations = int(np.prod(values.shape[:m])) + len(check_xi)
                return TensorChebyshevInterpolant(coefficients, low, high, deviation,
                                                  evaluations)
            refine = list(range(m))  # the tails pass, the check does not: refine every axis
        grown = [2 * n if k in refine else n for k, n in enumerate(degrees)]
        if max(grown) > max_degree or int(np.prod([n + 1 for n in grown])) > max_points:
            return None
        for k in refine:
            values = _refine_axis(fn, values, degrees, k, low, high)
            degrees[k] *= 2
