"""The dense box-QP solver against enumeration of every active set (closed form per set)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pinnpce.smpc.control.box_qp import BoxQP, solve_box_qp


def brute_force(h: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The minimiser over all 3^K assignments (free / at lower / at upper) that are feasible."""
    k = g.size
    best, best_value = None, np.inf
    for pattern in itertools.product((0, 1, 2), repeat=k):
        x = np.where(np.array(pattern) == 1, lo, np.where(np.array(pattern) == 2, hi, 0.0))
        free = np.array(pattern) == 0
        if free.any():
            rhs = -(g[free] + h[np.ix_(free, ~free)] @ x[~free])
            x[free] = np.linalg.solve(h[np.ix_(free, free)], rhs)
        if np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12):
            value = 0.5 * x @ h @ x + g @ x
            if value < best_value:
                best, best_value = x, value
    return best


@pytest.mark.parametrize("seed", range(12))
def test_matches_enumeration_of_active_sets(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 6))
    a = rng.normal(size=(k + 3, k))
    h = a.T @ a + 0.1 * np.eye(k)
    g = rng.normal(scale=3.0, size=k)
    lo = -rng.uniform(0.1, 1.0, k)
    hi = rng.uniform(0.1, 1.0, k)
    start = rng.uniform(-2, 2, k) if seed % 2 else None
    res = solve_box_qp(h, g, lo, hi, start)
    assert res.converged
    np.testing.assert_allclose(res.x, brute_force(h, g, lo, hi), atol=1e-10)


def test_interior_minimiser_is_the_newton_point() -> None:
    h = np.array([[2.0, 0.5], [0.5, 1.0]])
    g = np.array([-0.1, 0.2])
    res = solve_box_qp(h, g, -np.ones(2), np.ones(2))
    np.testing.assert_allclose(res.x, np.linalg.solve(h, -g), atol=1e-14)


def test_infinite_bounds_and_kkt_signs() -> None:
    h = np.diag([1.0, 2.0, 3.0])
    g = np.array([-5.0, 5.0, 0.3])
    res = solve_box_qp(h, g, np.array([-np.inf, -np.inf, -1.0]), np.array([1.0, np.inf, 1.0]))
    np.testing.assert_allclose(res.x, [1.0, -2.5, -0.1], atol=1e-14)
    grad = h @ res.x + g
    assert grad[0] < 0  # at its upper bound: the multiplier sign of a true optimum


def test_bad_shapes_and_bounds_are_refused() -> None:
    with pytest.raises(ValueError, match=r"\(K, K\)"):
        solve_box_qp(np.eye(2), np.zeros(3), np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="lower bound"):
        solve_box_qp(np.eye(1), np.zeros(1), np.ones(1), np.zeros(1))


def test_one_boxqp_re_solved_matches_enumeration_and_keeps_its_factorisations() -> None:
    """One BoxQP, many gradients, bounds and warm starts (the closed loop's use): every
    solution is the enumerated minimiser; a second pass factorises nothing new."""
    rng = np.random.default_rng(7)
    k = 4
    a = rng.normal(size=(k + 2, k))
    h = a.T @ a + 0.05 * np.eye(k)
    qp = BoxQP(h)
    cases = [(rng.normal(scale=3.0, size=k), -rng.uniform(0.1, 1.0, k),
              rng.uniform(0.1, 1.0, k), rng.uniform(-2, 2, k)) for _ in range(30)]
    for g, lo, hi, start in cases:
        res = qp.solve(g, lo, hi, start)
        assert res.converged
        np.testing.assert_allclose(res.x, brute_force(h, g, lo, hi), atol=1e-10)
    factorised = qp.n_factorisations
    for g, lo, hi, start in cases:
        qp.solve(g, lo, hi, start)
    assert qp.n_factorisations == factorised


def test_warm_start_at_the_optimum_takes_one_iteration() -> None:
    """Started from the minimiser (its bounds held), the method only checks the multipliers."""
    h = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.2], [0.0, 0.2, 1.5]])
    g = np.array([-4.0, 0.1, 3.0])
    lo, hi = -np.ones(3), np.ones(3)
    cold = solve_box_qp(h, g, lo, hi)
    assert cold.iterations > 1
    warm = solve_box_qp(h, g, lo, hi, start=cold.x)
    assert warm.iterations == 1
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-14)


def test_kept_factorisations_are_bounded() -> None:
    qp = BoxQP(np.eye(3), max_sets=2)
    for g in ([5.0, 0, 0], [0, 5.0, 0], [0, 0, 5.0], [5.0, 5.0, 0]):
        qp.solve(np.array(g), -np.ones(3), np.ones(3))
    assert qp.n_factorisations == 2


def test_indefinite_hessian_is_refused() -> None:
    with pytest.raises(np.linalg.LinAlgError):
        solve_box_qp(np.diag([1.0, -1.0]), np.zeros(2), -np.ones(2), np.ones(2))
