"""The DAQP backend of the condensed QPs against the own active-set solver, CLARABEL and scipy.

Tolerances: DAQP's minimiser and multipliers agree with :class:`ActiveSetQP`'s to 1e-8
relative (both are the equality-constrained minimiser on the same active set; the
differences seen are ~1e-11, the own solver's round-off) and with CLARABEL's to 1e-5
(CLARABEL's accuracy at its defaults); the KKT conditions of the returned point hold to
the bounds of ``test_active_set_qp._check_kkt`` (1e-8 stationarity, 1e-9 feasibility);
infeasibility is confirmed by scipy's HiGHS LP.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from test_active_set_qp import _check_kkt, _clarabel, _lp_feasible, _random_qp

from pinnpce.smpc.control.active_set_qp import ActiveSetQP, soften
from pinnpce.smpc.control.daqp_qp import DaqpQP, condensed_qp

pytest.importorskip("cvxpy")


def _agree(res, ref) -> None:
    """DAQP's result ``res`` equals ActiveSetQP's ``ref``: x, λ, ν, the active set."""
    scale = 1.0 + float(np.max(np.abs(ref.x)))
    assert np.max(np.abs(res.x - ref.x)) <= 1e-8 * scale
    lam_scale = 1.0 + float(np.max(np.abs(ref.multipliers), initial=0.0)) + float(
        np.max(np.abs(ref.bound_multipliers), initial=0.0))
    np.testing.assert_allclose(res.multipliers, ref.multipliers, rtol=0, atol=1e-8 * lam_scale)
    np.testing.assert_allclose(res.bound_multipliers, ref.bound_multipliers, rtol=0,
                               atol=1e-8 * lam_scale)


@pytest.mark.parametrize("seed", range(4))
def test_random_feasible_qps_match_active_set_clarabel_and_kkt(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    for _ in range(15):
        k, p = int(rng.integers(1, 25)), int(rng.integers(0, 30))
        h, g, lo, hi, a, b = _random_qp(rng, k, p)  # ~30 % infinite bounds
        res = DaqpQP(h).solve(g, lo, hi, a, b)
        ref = ActiveSetQP(h).solve(g, lo, hi, a, b)
        assert res.status == ref.status == "optimal"
        _check_kkt(res, h, g, lo, hi, a, b)
        _agree(res, ref)
        assert set(res.working_set.tolist()) == set(ref.working_set.tolist())
        status, x_ref = _clarabel(h, g, lo, hi, a, b)
        assert status == "optimal"
        assert np.max(np.abs(res.x - x_ref)) <= 1e-5 * (1.0 + np.max(np.abs(x_ref)))


def test_bounds_only_and_infinite_bounds() -> None:
    rng = np.random.default_rng(21)
    for rows in (None, np.zeros((0, 9))):
        h, g, lo, hi, _, _ = _random_qp(rng, 9, 0)
        g = 5.0 * g  # several bounds bind
        res = DaqpQP(h).solve(g, lo, hi, rows, None if rows is None else np.zeros(0))
        ref = ActiveSetQP(h).solve(g, lo, hi)
        assert res.status == "optimal" and res.multipliers.shape == (0,)
        _agree(res, ref)
        assert np.any(res.bound_multipliers != 0.0)
    # no finite bound at all: the unconstrained minimiser −H⁻¹g
    h, g, _, _, a, b = _random_qp(rng, 6, 0)
    free = DaqpQP(h).solve(g, np.full(6, -np.inf), np.full(6, np.inf))
    np.testing.assert_allclose(free.x, -np.linalg.solve(h, g), rtol=1e-12, atol=1e-12)
    assert free.working_set.size == 0


def test_infeasible_status_as_the_lp_says() -> None:
    rng = np.random.default_rng(27)
    n_infeasible = 0
    for _ in range(60):
        k, p = int(rng.integers(1, 12)), int(rng.integers(1, 30))
        h, g, lo, hi, a, b = _random_qp(rng, k, p, feasible=False)
        res = DaqpQP(h).solve(g, lo, hi, a, b)
        feasible = _lp_feasible(lo, hi, a, b)
        assert res.status == ("optimal" if feasible else "infeasible")
        assert ActiveSetQP(h).solve(g, lo, hi, a, b).status == res.status
        if feasible:
            _check_kkt(res, h, g, lo, hi, a, b)
        n_infeasible += not feasible
    assert n_infeasible >= 10


def test_degenerate_rows_duplicates_and_a_fixed_variable() -> None:
    rng = np.random.default_rng(3)
    k = 8
    h, g, lo, hi, a, b = _random_qp(rng, k, 6)
    a = np.vstack([a, a, np.eye(k)[:1]])  # each row twice, a row equal to a bound
    b = np.concatenate([b, b, [hi[0] if np.isfinite(hi[0]) else 0.3]])
    lo[2] = hi[2] = 0.1
    g = g - 50.0 * a[:6].sum(axis=0)
    res = DaqpQP(h).solve(g, lo, hi, a, b)
    assert res.status == "optimal"
    _check_kkt(res, h, g, lo, hi, a, b)
    ref = ActiveSetQP(h).solve(g, lo, hi, a, b)
    # duplicated rows: the multipliers are not unique, the minimiser is
    assert np.max(np.abs(res.x - ref.x)) <= 1e-8 * (1.0 + np.max(np.abs(ref.x)))
    assert res.x[2] == pytest.approx(0.1, abs=1e-9)
    warm = DaqpQP(h).solve(g, lo, hi, a, b, working_set=res.working_set)
    np.testing.assert_allclose(warm.x, res.x, rtol=0, atol=1e-10)


def test_warm_start_gives_the_same_optimum_in_fewer_iterations() -> None:
    rng = np.random.default_rng(11)
    h, g, lo, hi, a, b = _random_qp(rng, 20, 25)
    g = g - 20.0 * a.sum(axis=0)
    qp = DaqpQP(h)
    cold = qp.solve(g, lo, hi, a, b)
    assert cold.status == "optimal" and cold.iterations > 1 and cold.working_set.size > 1
    warm = qp.solve(g, lo, hi, a, b, working_set=cold.working_set)
    assert warm.iterations <= 1 < cold.iterations
    np.testing.assert_allclose(warm.x, cold.x, rtol=0, atol=1e-10)
    g2 = g + 0.01 * rng.standard_normal(g.size)  # the next update: the old set as warm start
    fresh = qp.solve(g2, lo, hi, a, b)
    again = qp.solve(g2, lo, hi, a, b, working_set=cold.working_set)
    assert again.iterations < fresh.iterations
    np.testing.assert_allclose(again.x, fresh.x, rtol=0, atol=1e-9)
    junk = np.concatenate([np.arange(2 * 20 + 25), [-1, 10_000]])  # every index, invalid ones
    robust = qp.solve(g2, lo, hi, a, b, working_set=junk)
    assert robust.status == "optimal"
    np.testing.assert_allclose(robust.x, fresh.x, rtol=0, atol=1e-9)
    # upper and lower bounds in the warm set (DAQP's LOWER flag on the lower ones)
    k = 12
    lo, hi = np.full(k, -0.2), np.full(k, 0.2)
    g = 10.0 * np.where(np.arange(k) % 2 == 0, 1.0, -1.0) * (1.0 + rng.random(k))
    box = DaqpQP(h[:k, :k])
    cold = box.solve(g, lo, hi, a[:3, :k], np.full(3, 10.0))
    assert np.any(cold.bound_multipliers > 0) and np.any(cold.bound_multipliers < 0)
    warm = box.solve(g, lo, hi, a[:3, :k], np.full(3, 10.0), working_set=cold.working_set)
    assert warm.iterations <= 1 < cold.iterations
    np.testing.assert_array_equal(np.sort(warm.working_set), np.sort(cold.working_set))
    np.testing.assert_allclose(warm.x, cold.x, rtol=0, atol=1e-12)


def test_iteration_limit_and_soft_form() -> None:
    rng = np.random.default_rng(5)
    h, g, lo, hi, a, b = _random_qp(rng, 15, 20)
    g = g - 30.0 * a.sum(axis=0)
    assert DaqpQP(h).solve(g, lo, hi, a, b).iterations > 1
    assert DaqpQP(h).solve(g, lo, hi, a, b, max_iter=1).status == "iteration_limit"
    k, p, penalty = 6, 12, 100.0
    h, g, lo, hi, a, b = _random_qp(rng, k, p)
    lo, hi = np.full(k, -1.0), np.full(k, 1.0)
    a[1], b[1] = -a[0], -b[0] - 0.5  # no x satisfies rows 0 and 1
    assert DaqpQP(h).solve(g, lo, hi, a, b).status == "infeasible"
    h_y, g_y, l_y, u_y, a_y = soften(h, g, lo, hi, a, penalty)
    res = DaqpQP(h_y).solve(g_y, l_y, u_y, a_y, b)
    ref = ActiveSetQP(h_y).solve(g_y, l_y, u_y, a_y, b)
    assert res.status == ref.status == "optimal"
    _check_kkt(res, h_y, g_y, l_y, u_y, a_y, b)
    # the own solver is the less accurate one here (a slack 6e-7 above 0, another 1e-10
    # below it): DAQP's objective is not above its, and the moves x agree to 1e-6
    def objective(y: np.ndarray) -> float:
        return 0.5 * y @ h_y @ y + g_y @ y

    assert objective(res.x) <= objective(ref.x) + 1e-12 * abs(objective(ref.x))
    np.testing.assert_allclose(res.x[:k], ref.x[:k], rtol=0, atol=1e-6)


def test_one_object_re_solves_changing_problems_without_stale_state() -> None:
    """One DaqpQP (its DAQP workspaces kept per row count) over a sequence of problems with
    new g, bounds, rows and row counts (none, some, infeasible ones, a free optimum, warm
    starts from the previous result): every result that of a fresh ActiveSetQP."""
    rng = np.random.default_rng(31)
    h, *_ = _random_qp(rng, 10, 0)
    qp, previous, seen = DaqpQP(h), None, set()
    for step in range(40):
        p = (0, 5, 12, 5)[step % 4]
        _, g, lo, hi, a, b = _random_qp(rng, 10, p)
        if step % 3 == 1 and p:
            a[1], b[1] = -a[0], -b[0] - 0.5  # rows 0 and 1 contradict: infeasible
        g = (0.01 if step % 5 == 0 else 3.0) * g  # now and then the free minimiser is inside
        res = qp.solve(g, lo, hi, a, b, working_set=previous)
        ref = ActiveSetQP(h).solve(g, lo, hi, a, b)
        assert res.status == ref.status
        seen.add(res.status if res.iterations else "free")
        if ref.optimal:
            _check_kkt(res, h, g, lo, hi, a, b)
            _agree(res, ref)
        previous = res.working_set if p == 5 else None
    assert {"optimal", "infeasible", "free"} <= seen
    # a fresh() copy and a pickled one (without the workspaces) solve bitwise as a new
    # object; the used object (DAQP's update path) to round-off
    _, g, lo, hi, a, b = _random_qp(rng, 10, 5)
    new = DaqpQP(h).solve(g, lo, hi, a, b).x
    for copy in (qp.fresh(), pickle.loads(pickle.dumps(qp))):
        np.testing.assert_array_equal(copy.solve(g, lo, hi, a, b).x, new)
    np.testing.assert_allclose(qp.solve(g, lo, hi, a, b).x, new, rtol=0, atol=1e-13)


def test_bad_input_is_one_line_error() -> None:
    with pytest.raises(ValueError, match="positive definite"):
        DaqpQP(-np.eye(3))
    with pytest.raises(ValueError, match="NaN or inf"):
        DaqpQP(np.full((2, 2), np.nan))
    qp = DaqpQP(np.eye(3))
    with pytest.raises(ValueError, match=r"\(K,\)"):
        qp.solve(np.zeros(2), np.zeros(3), np.ones(3))
    with pytest.raises(ValueError, match="lower bound"):
        qp.solve(np.zeros(3), np.ones(3), np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        qp.solve(np.zeros(3), -np.ones(3), np.ones(3), np.full((1, 3), np.nan), np.ones(1))
    with pytest.raises(ValueError, match="smpc.qp_backend"):
        condensed_qp(np.eye(2), "quadprog")
