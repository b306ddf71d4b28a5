"""Projected Newton for a smooth cost over a box, with an exact Hessian (the shift-map update).

Minimises J(θ) subject to l ≤ θ ≤ u given, at any θ, J, ∇J and a symmetric Hessian
model H (the exact Hessian where it is positive definite). Each iteration solves the
quadratic model

    min_d  gᵀd + ½ dᵀ H d   subject to   l − θ ≤ d ≤ u − θ

(a Cholesky solve without bounds; the dense active-set method of
:mod:`pinnpce.smpc.control.box_qp` with bounds, warm-started from the working set of the
variables θ holds at a bound), then takes θ ← θ + αd with Armijo backtracking on the
true J (α = 1, ½, ¼, …; the step stays in the box for every α ≤ 1 since the box is
convex). It stops when the model's predicted decrease −(gᵀd + ½dᵀHd) is at most
``tol``·max(|J|, 1): the scale L-BFGS-B's ``ftol`` measures its stopping decrease on, so
``smpc.tol`` means the same for both. Near the minimiser with the exact Hessian the
convergence is quadratic, so a warm start from the shifted previous plan takes two or
three iterations. A Hessian that is not positive definite is replaced by the caller's
convex model (``convex``), a Gauss–Newton or curvature-clipped Hessian.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from pinnpce.smpc.control.box_qp import BoxQP

__all__ = ["NewtonResult", "projected_newton"]


@dataclass(frozen=True)
class NewtonResult:
    """The minimiser ``x (K,)``, J there (``fun``), iterations, cost evaluations, outcome.

    ``convexified``: iterations whose exact Hessian was not positive definite and took the
    convex model instead.
    """

    x: np.ndarray
    fun: float
    nit: int
    nfev: int
    success: bool
    message: str
    convexified: int = 0


class _Model:
    """The quadratic model of one Newton iteration: H (positive definite), its Cholesky factor
    and, with bounds, the box QP of H (:class:`~pinnpce.smpc.control.box_qp.BoxQP`)."""

    def __init__(self, h: np.ndarray, factor: np.ndarray, bounded: bool) -> None:
        self.h, self.factor, self.bounded = h, factor, bounded
        self._box: BoxQP | None = None

    def step(self, theta: np.ndarray, grad: np.ndarray, lo: np.ndarray, hi: np.ndarray
             ) -> tuple[np.ndarray, float, float]:
        """(d, gᵀd, predicted decrease −(gᵀd + ½dᵀHd)) of the model's step at θ.

        With bounds, the Newton step itself where θ holds no variable at a bound and θ + d
        stays in the box (then it is the box QP's minimiser), else the box QP's."""
        step = scipy.linalg.lapack.dpotrs(self.factor, -grad, lower=1)[0]
        if self.bounded:
            trial = theta + step
            inside = bool(np.all(theta > lo) and np.all(theta < hi) and np.all(trial >= lo)
                          and np.all(trial <= hi))
            if not inside:
                if self._box is None:
                    self._box = BoxQP(self.h)
                step = self._box.solve(grad, lo - theta, hi - theta).x
        slope = float(grad @ step)
        return step, slope, -(slope + 0.5 * float(step @ self.h @ step))


def _cholesky(matrix: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor, or None where the matrix is not (numerically) positive definite."""
    factor, info = scipy.linalg.lapack.dpotrf(matrix, lower=1, clean=0)
    return factor if info == 0 else None


def projected_newton(
    evaluate: Callable[[np.ndarray], tuple[float, np.ndarray, Any]],
    hessian: Callable[[Any], np.ndarray],
    convex: Callable[[Any], np.ndarray],
    theta0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    tol: float,
    max_iter: int,
    armijo: float = 1e-4,
) -> NewtonResult:
    """Projected Newton with a box-QP step and Armijo backtracking (module docstring).

    The stopping test at a new iterate uses the previous iteration's model (its factor is
    at hand; a model that close to the minimiser predicts the remaining decrease to within a
    small factor); only an iterate that goes on builds and factorises its own Hessian.

    Args:
        evaluate: θ (K,) -> (J, ∇J (K,), aux): the cost, its gradient, and what the Hessian
            callbacks need.
        hessian: aux -> H (K, K), the exact Hessian at that point.
        convex: aux -> a positive definite model (K, K), used where ``hessian`` is not.
        theta0: start (K,), clipped into the box.
        lower, upper: bounds (K,) (±inf allowed).
        tol: stop when the predicted decrease ≤ tol·max(|J|, 1).
        max_iter: Newton iterations allowed.
        armijo: sufficient-decrease constant of the line search.

    Returns:
        :class:`NewtonResult` (``nfev``: calls of ``evaluate``; ``nit``: steps taken).
    """
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    theta = np.clip(np.asarray(theta0, dtype=np.float64), lo, hi)
    bounded = bool(np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)))
    value, grad, aux = evaluate(theta)
    nfev, nit, convexified = 1, 0, 0
    model: _Model | None = None
    while True:
        if model is not None:  # the stopping test with the latest model
            step, slope, decrease = model.step(theta, grad, lo, hi)
            if decrease <= tol * max(abs(value), 1.0):
                return NewtonResult(theta, value, nit, nfev, True,
                                    "predicted decrease below tol", convexified)
        if nit >= max_iter:
            return NewtonResult(theta, value, nit, nfev, False, "max_iter reached",
                                convexified)
        h = hessian(aux)
        factor = _cholesky(h)
        if factor is None:  # the exact Hessian is not positive definite here
            convexified += 1
            h = convex(aux)
            factor = _cholesky(h)
            if factor is None:
                return NewtonResult(theta, value, nit, nfev, False,
                                    "the convex Hessian model is not positive definite",
                                    convexified)
        model = _Model(h, factor, bounded)
        step, slope, decrease = model.step(theta, grad, lo, hi)
        if decrease <= tol * max(abs(value), 1.0):
            return NewtonResult(theta, value, nit, nfev, True, "predicted decrease below tol",
                                convexified)
        alpha = 1.0
        while True:
            trial = np.clip(theta + alpha * step, lo, hi)
            t_value, t_grad, t_aux = evaluate(trial)
            nfev += 1
            if t_value <= value + armijo * alpha * slope:
                break
            alpha *= 0.5
            if alpha < 1e-12:
                return NewtonResult(theta, value, nit, nfev, False,
                                    "line search found no decrease", convexified)
        theta, value, grad, aux = trial, t_value, t_grad, t_aux
        nit += 1
