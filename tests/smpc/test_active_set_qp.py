"""The dense dual active-set QP solver against independent references (CLARABEL, scipy).

Tolerances: the minimiser agrees with CLARABEL's to 1e-5 relative (CLARABEL's own
accuracy at its default settings; the infinite bounds are passed to it as ±1e6) and
the KKT conditions of the returned point hold to 1e-8 (stationarity, relative to ‖g‖;
complementarity, relative to |b| and max λ) and 1e-9 (feasibility); infeasibility is
confirmed by scipy's HiGHS LP.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from pinnpce.smpc.control.active_set_qp import SLACK_CURVATURE, ActiveSetQP, soften, solve_qp

cp = pytest.importorskip("cvxpy")


def _random_qp(rng: np.random.Generator, k: int, p: int, feasible: bool = True):
    m = rng.standard_normal((k, k))
    h = m @ m.T + 0.1 * np.eye(k)
    g = 3.0 * rng.standard_normal(k)
    lo, hi = -rng.uniform(0.1, 2.0, k), rng.uniform(0.1, 2.0, k)
    lo[rng.random(k) < 0.3] = -np.inf
    hi[rng.random(k) < 0.3] = np.inf
    a = rng.standard_normal((p, k))
    if feasible:  # rows satisfied with margin at a point inside the box
        x0 = np.clip(0.3 * rng.standard_normal(k), np.maximum(lo, -0.05), np.minimum(hi, 0.05))
        b = a @ x0 + rng.uniform(0.0, 1.0, p)
    else:
        b = rng.standard_normal(p) + 0.5
    return h, g, lo, hi, a, b


def _clarabel(h, g, lo, hi, a, b):
    x = cp.Variable(h.shape[0])
    cons = [x >= np.where(np.isfinite(lo), lo, -1e6), x <= np.where(np.isfinite(hi), hi, 1e6)]
    if a.shape[0]:
        cons.append(a @ x <= b)
    problem = cp.Problem(cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(h)) + g @ x), cons)
    problem.solve(solver="CLARABEL")
    return problem.status, x.value


def _lp_feasible(lo, hi, a, b) -> bool:
    bounds = [(None if not np.isfinite(lo_i) else lo_i, None if not np.isfinite(hi_i) else hi_i)
              for lo_i, hi_i in zip(lo, hi, strict=True)]
    lp = scipy.optimize.linprog(np.zeros(lo.size), A_ub=a, b_ub=b, bounds=bounds,
                                method="highs")
    return lp.status == 0


def _check_kkt(res, h, g, lo, hi, a, b) -> None:
    x = res.x
    stationarity = h @ x + g + a.T @ res.multipliers + res.bound_multipliers
    assert np.max(np.abs(stationarity)) <= 1e-8 * (1.0 + np.max(np.abs(g)))
    assert np.all(a @ x - b <= 1e-9 * (1.0 + np.abs(b)))
    assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)
    assert np.all(res.multipliers >= 0.0)
    slack = b - a @ x
    lam_scale = 1.0 + float(np.max(res.multipliers, initial=0.0))
    assert np.all(res.multipliers * slack <= 1e-8 * (1.0 + np.abs(b)) * lam_scale)
    upper, lower = res.bound_multipliers > 0, res.bound_multipliers < 0
    assert np.allclose(x[upper], hi[upper], atol=1e-10)
    assert np.allclose(x[lower], lo[lower], atol=1e-10)


@pytest.mark.parametrize("seed", range(6))
def test_random_feasible_qps_match_clarabel_and_satisfy_kkt(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(15):
        k, p = int(rng.integers(1, 25)), int(rng.integers(0, 30))
        h, g, lo, hi, a, b = _random_qp(rng, k, p)
        res = solve_qp(h, g, lo, hi, a, b)
        assert res.status == "optimal"
        _check_kkt(res, h, g, lo, hi, a, b)
        status, x_ref = _clarabel(h, g, lo, hi, a, b)
        assert status == "optimal"
        assert np.max(np.abs(res.x - x_ref)) <= 1e-5 * (1.0 + np.max(np.abs(x_ref)))


def test_random_qps_infeasibility_is_detected_as_the_lp_says() -> None:
    rng = np.random.default_rng(7)
    n_infeasible = 0
    for _ in range(80):
        k, p = int(rng.integers(1, 12)), int(rng.integers(1, 30))
        h, g, lo, hi, a, b = _random_qp(rng, k, p, feasible=False)
        res = solve_qp(h, g, lo, hi, a, b)
        feasible = _lp_feasible(lo, hi, a, b)
        assert res.status == ("optimal" if feasible else "infeasible")
        if feasible:
            _check_kkt(res, h, g, lo, hi, a, b)
        n_infeasible += not feasible
    assert n_infeasible >= 10  # the draw exercises both outcomes


def test_degenerate_rows_duplicates_bound_copies_and_fixed_variables() -> None:
    rng = np.random.default_rng(3)
    k = 8
    h, g, lo, hi, a, b = _random_qp(rng, k, 6)
    # each row twice, a row equal to an upper bound, a variable fixed (lo = hi)
    a = np.vstack([a, a, np.eye(k)[:1]])
    b = np.concatenate([b, b, [hi[0] if np.isfinite(hi[0]) else 0.3]])
    lo[2] = hi[2] = 0.1
    g = g - 50.0 * a[:6].sum(axis=0)  # push into the rows so that several bind
    res = solve_qp(h, g, lo, hi, a, b)
    assert res.status == "optimal"
    _check_kkt(res, h, g, lo, hi, a, b)
    status, x_ref = _clarabel(h, g, lo, hi, a, b)
    assert status == "optimal"
    assert np.max(np.abs(res.x - x_ref)) <= 1e-5 * (1.0 + np.max(np.abs(x_ref)))
    assert res.x[2] == pytest.approx(0.1, abs=1e-9)


def test_warm_start_from_the_previous_working_set_takes_no_step() -> None:
    rng = np.random.default_rng(11)
    h, g, lo, hi, a, b = _random_qp(rng, 20, 25)
    g = g - 20.0 * a.sum(axis=0)
    qp = ActiveSetQP(h)
    cold = qp.solve(g, lo, hi, a, b)
    assert cold.status == "optimal" and cold.iterations > 0 and cold.working_set.size > 0
    warm = qp.solve(g, lo, hi, a, b, working_set=cold.working_set)
    assert warm.iterations == 0
    np.testing.assert_allclose(warm.x, cold.x, rtol=0, atol=1e-10)
    # a perturbed problem (the next SMPC update) from the old set: fewer steps, same optimum
    g2 = g + 0.01 * rng.standard_normal(g.size)
    fresh = qp.solve(g2, lo, hi, a, b)
    again = qp.solve(g2, lo, hi, a, b, working_set=cold.working_set)
    assert again.iterations < fresh.iterations
    np.testing.assert_allclose(again.x, fresh.x, rtol=0, atol=1e-9)
    # a wrong warm set (every row, every bound, invalid indices): dropped, same optimum
    junk = np.concatenate([np.arange(2 * 20 + 25), [-1, 10_000]])
    robust = qp.solve(g2, lo, hi, a, b, working_set=junk)
    assert robust.status == "optimal"
    np.testing.assert_allclose(robust.x, fresh.x, rtol=0, atol=1e-9)


def test_iteration_cap_is_reported_not_hidden() -> None:
    rng = np.random.default_rng(5)
    h, g, lo, hi, a, b = _random_qp(rng, 15, 20)
    g = g - 30.0 * a.sum(axis=0)
    assert solve_qp(h, g, lo, hi, a, b).iterations > 1
    assert solve_qp(h, g, lo, hi, a, b, max_iter=1).status == "iteration_limit"


def test_soft_form_is_feasible_and_is_the_exact_penalty_solution() -> None:
    """The elastic QP of an infeasible problem against CLARABEL on the same l1 penalty."""
    rng = np.random.default_rng(2)
    k, p, penalty = 6, 12, 100.0
    h, g, lo, hi, a, b = _random_qp(rng, k, p)
    lo, hi = np.full(k, -1.0), np.full(k, 1.0)
    a[1], b[1] = -a[0], -b[0] - 0.5  # a x <= b_0 and a x >= b_0 + 0.5: no x satisfies both
    assert not _lp_feasible(lo, hi, a, b)
    assert solve_qp(h, g, lo, hi, a, b).status == "infeasible"
    h_y, g_y, l_y, u_y, a_y = soften(h, g, lo, hi, a, penalty)
    res = solve_qp(h_y, g_y, l_y, u_y, a_y, b)
    assert res.status == "optimal"
    x, s = res.x[:k], res.x[k:]
    np.testing.assert_allclose(s, np.maximum(a @ x - b, 0.0), atol=1e-7)
    assert np.all(res.multipliers <= penalty * (1.0 + SLACK_CURVATURE * s.max()) + 1e-9)
    xv, sv = cp.Variable(k), cp.Variable(p, nonneg=True)
    problem = cp.Problem(cp.Minimize(0.5 * cp.quad_form(xv, cp.psd_wrap(h)) + g @ xv
                                     + penalty * cp.sum(sv)),
                         [xv >= lo, xv <= hi, a @ xv - sv <= b])
    problem.solve(solver="CLARABEL")
    np.testing.assert_allclose(x, xv.value, atol=1e-5)


def test_bad_input_is_one_line_error() -> None:
    with pytest.raises(ValueError, match="positive definite"):
        ActiveSetQP(-np.eye(3))
    qp = ActiveSetQP(np.eye(3))
    with pytest.raises(ValueError, match=r"\(K,\)"):
        qp.solve(np.zeros(2), np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="lower bound"):
        qp.solve(np.zeros(3), np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match="slack_penalty"):
        soften(np.eye(2), np.zeros(2), -np.ones(2), np.ones(2), np.ones((1, 2)), 0.0)
