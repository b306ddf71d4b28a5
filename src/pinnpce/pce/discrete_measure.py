"""Orthonormal polynomials of a weighted grid measure (discretized Stieltjes), for one ξ.

A probability measure on the line given by a fine weighted grid,

    μ_G = Σ_g w_g δ(ξ − ξ_g),   w_g ≥ 0,  Σ_g w_g = 1,

(e.g. the posterior p(ξ | y_0:k) of the SMPC's online learning on a high-order rule,
:mod:`pinnpce.smpc.estimation.xi_posterior`)
has monic recurrence coefficients (the convention of :mod:`pinnpce.pce.families`)

    π_{k+1}(ξ) = (ξ − a_k) π_k(ξ) − b_k π_{k−1}(ξ),   b_0 = 1,

computed here by the discretized Stieltjes procedure in orthonormal form
(Gautschi, *Orthogonal Polynomials*, §2.2.3):

    a_k = Σ_g w_g ξ_g q_k(ξ_g)²,   r = (ξ − a_k) q_k − √b_k q_{k−1},
    b_{k+1} = Σ_g w_g r(ξ_g)²,     q_{k+1} = r / √b_{k+1},   q_0 = 1, q_{−1} = 0.

The grid is first centred and scaled to [−1, 1] (ξ = c + h t) and the coefficients
mapped back (a_k = c + h a_k^t, b_k = h² b_k^t for k ≥ 1), so the procedure keeps its
accuracy when the measure is narrow (a concentrated posterior). Stieltjes is stable for
n far below the number of grid points carrying weight; here n ≤ 2 N_s + a few ≪ a few
hundred grid points.

:func:`family_from_recurrence` wraps the coefficients in a
:class:`~pinnpce.pce.OrthonormalFamily`, so Golub–Welsch (``pce.gauss_rule``), bases
(``pce.total_degree``) and projection (``pce.project``) work for the measure unchanged.

Every input error is a :class:`~pinnpce.pce.PCEError` (a ``ValueError``) naming the argument.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .errors import PCEError
from .families import OrthonormalFamily
from .validation import as_float64

__all__ = [
    "effective_sample_size",
    "family_from_recurrence",
    "normalised_weights",
    "stieltjes_recurrence",
]


def normalised_weights(weights: np.ndarray) -> np.ndarray:
    """``weights (G,)`` divided by their sum; PCEError if negative, non-finite or all 0
    (or summing to more than the largest float)."""
    w = as_float64(weights, "weights", "(G,)")
    with np.errstate(over="ignore"):
        total = float(np.sum(w)) if w.size else 0.0
    if (w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w < 0) or not total > 0
            or not np.isfinite(total)):
        raise PCEError(
            "weights: a grid measure needs finite, non-negative weights (G,) with a positive "
            f"sum; got shape {w.shape}, sum {total!r}"
        )
    return w / total


def effective_sample_size(weights: np.ndarray) -> float:
    """Kish's effective sample size (Σ w_g)² / Σ w_g² of grid weights ``(G,)`` (1 ≤ ESS ≤ G).

    It counts how many grid points carry the measure: G for equal weights, 1 when one
    point holds all the mass. Non-finite, negative or all-zero weights give 0.

    Raises:
        PCEError: ``weights`` not a real (G,) array.
    """
    w = as_float64(weights, "weights", "(G,)")
    if w.ndim != 1:
        raise PCEError(f"weights: expected grid weights of shape (G,); got {w.shape}")
    if w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0):
        return 0.0
    with np.errstate(over="ignore"):
        total, squares = float(np.sum(w)), float(np.sum(w * w))
        ess = total * total / squares if squares > 0 else 0.0
    if not np.isfinite(ess) or (squares == 0 and total > 0):  # over/underflow: rescale
        w = w / np.max(w)
        total, squares = float(np.sum(w)), float(np.sum(w * w))
        ess = total * total / squares
    return ess


def _scaled_stieltjes(t: np.ndarray, w: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Stieltjes procedure on points ``t`` (G,) scaled to [-1, 1] with normalised weights ``w``
    (G,): the first ``n`` monic recurrence coefficients ``a (n,)``, ``b (n,)`` in t."""
    a = np.empty(n)
    b = np.ones(n)
    q_prev = np.zeros_like(t)
    q = np.ones_like(t)
    for k in range(n):
        a[k] = float(np.dot(w, t * q * q))
        if k + 1 == n:
            break
        r = (t - a[k]) * q - np.sqrt(b[k]) * q_prev
        b[k + 1] = float(np.dot(w, r * r))
        if not b[k + 1] > 0:
            raise PCEError(
                f"n: the grid measure supports only {k + 1} orthogonal polynomials (b_{k + 1} "
                f"= {b[k + 1]!r}); ask for fewer recurrence coefficients"
            )
        q_prev, q = q, r / np.sqrt(b[k + 1])
    return a, b


def stieltjes_recurrence(
    nodes: np.ndarray, weights: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """The first ``n`` monic recurrence coefficients of the grid measure Σ_g w_g δ_{ξ_g}.

    Args:
        nodes: ``(G,)`` grid points ξ_g.
        weights: ``(G,)`` non-negative weights (normalised here to sum to 1).
        n: number of coefficients, 1 <= n <= number of points with positive weight.

    Returns:
        ``a (n,)`` and ``b (n,)`` with b_0 = 1 (families.py convention): a_0 = E[ξ],
        b_1 = Var[ξ] under the measure.

    Raises:
        PCEError: bad shapes or weights, or ``n`` larger than the measure supports
            (a discrete measure on m points has only m orthogonal polynomials).
    """
    x = as_float64(nodes, "nodes", "(G,)")
    w = normalised_weights(weights)
    if x.shape != w.shape or not np.all(np.isfinite(x)):
        raise PCEError(
            f"nodes: expected finite grid points of the weights' shape {w.shape}; got {x.shape}"
        )
    support = int(np.count_nonzero(w))
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= support:
        raise PCEError(
            f"n: the grid measure has {support} point(s) with positive weight, so 1 <= n <= "
            f"{support} recurrence coefficients exist; got {n!r}"
        )
    lo, hi = float(np.min(x[w > 0])), float(np.max(x[w > 0]))
    centre, half_width = 0.5 * (lo + hi), 0.5 * (hi - lo)
    scale = half_width if half_width > 0 else 1.0
    t = (x - centre) / scale
    a, b = _scaled_stieltjes(t, w, n)
    a = centre + scale * a
    b[1:] *= scale * scale
    return a, b


def family_from_recurrence(
    a: np.ndarray,
    b: np.ndarray,
    name: str,
    distribution: str,
    support: tuple[float, float],
    sampler: Callable[[np.random.Generator, tuple[int, ...]], np.ndarray],
) -> OrthonormalFamily:
    """An :class:`~pinnpce.pce.OrthonormalFamily` with the given recurrence ``a (n,)``, ``b (n,)``.

    The family answers ``recurrence(m)`` for m <= n (degrees up to n − 1 and Gauss rules up
    to n points); a larger m raises :class:`~pinnpce.pce.PCEError` naming n. The family is
    not registered (pass the object, not its name, to ``pce.gauss_rule`` and
    ``pce.total_degree``).

    ``sampler``: ``(rng, shape)`` -> draws of ξ of that ``shape``, e.g. ``(b, 1)``.
    """
    a = np.array(as_float64(a, "a", "(n,)"))
    b = np.array(as_float64(b, "b", "(n,)"))
    if a.ndim != 1 or a.shape != b.shape or a.size < 1 or abs(b[0] - 1.0) > 1e-14:
        raise PCEError(
            f"a, b: expected two (n,) recurrence arrays with b_0 = 1; got {a.shape}, {b.shape}"
        )
    if np.any(b[1:] <= 0) or not np.all(np.isfinite(a)) or not np.all(np.isfinite(b)):
        raise PCEError("b: recurrence coefficients must be finite with b_k > 0 for k >= 1")
    available = a.size

    def recurrence(m: int) -> tuple[np.ndarray, np.ndarray]:
        if m > available:
            raise PCEError(
                f"family {name!r}: only {available} recurrence coefficients were computed "
                f"(degrees <= {available - 1}, Gauss rules <= {available} points); asked for "
                f"{m}: compute more recurrence coefficients (the posterior's n_recurrence)"
            )
        return a[:m].copy(), b[:m].copy()

    return OrthonormalFamily(
        name=name, distribution=distribution, recurrence=recurrence, support=support,
        sampler=sampler,
    )
