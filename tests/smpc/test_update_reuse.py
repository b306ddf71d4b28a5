"""What the NS updates keep between updates: the rebuilt dense QP rebinds, the exact SQP stops
after its KKT step; both give the plans of a fresh build / of the confirming iteration."""

from __future__ import annotations

import numpy as np
import pytest
from paper_sections import paper_smpc
from update_loops import receding_updates

from pinnpce.pdes import get_case
from pinnpce.smpc.control import sqp
from pinnpce.smpc.control.sqp import AffineMomentsModel, SQPPoint
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.prediction.amplitude_map import TaylorGreenAmplitudeMap
from pinnpce.smpc.prediction.predictor import MomentPredictor


def _at_new_nodes(predictor: MomentPredictor, factor: float) -> MomentPredictor:
    """The predictor with its amplitude map rebuilt at ν·``factor`` (the learning loop's new
    map each update), the same moment map."""
    amap = predictor.map
    moved = TaylorGreenAmplitudeMap(amap.uncontrolled, amap.nu * factor, amap.dt)
    return MomentPredictor(moved, predictor.moments)


def test_a_rebuilt_update_rebinds_and_equals_a_fresh_build(ns_fields: dict) -> None:
    """A map at new nodes: the same DenseUpdate object takes the new gains (route
    ``dense_rebuilt``) and its plan is a fresh controller's bit for bit."""
    setup = build_setup(get_case("ns"), ns_fields, paper_smpc("ns"))
    ctrl = setup.controller
    ref = setup.reference(1 + np.arange(ctrl.horizon_now()))
    first = ctrl.solve(ref)
    dense = ctrl._compiled[ctrl.horizon_now()]["dense"]
    for factor in (1.1, 0.9):
        ctrl.predictor = _at_new_nodes(setup.predictor, factor)
        res = ctrl.solve(ref, first.v[1:])
        assert res.route == "dense_rebuilt"
        assert ctrl._compiled[ctrl.horizon_now()]["dense"] is dense
        fresh_setup = build_setup(get_case("ns"), ns_fields, paper_smpc("ns"))
        fresh = fresh_setup.controller
        fresh.predictor = _at_new_nodes(fresh_setup.predictor, factor)
        expected = fresh.solve(ref, first.v[1:])
        np.testing.assert_array_equal(res.v, expected.v)
        assert res.cost == expected.cost


def _constrained_loop(ns_fields: dict, updates: int) -> list:
    setup = build_setup(get_case("ns"), ns_fields, paper_smpc("ns", {"n_true": 2}),
                        epsilon_p=0.0, with_constraints=True)
    return receding_updates(setup.controller, setup.reference, updates)


def test_the_exact_sqp_skips_the_confirming_qp_with_the_same_plans(
        ns_fields: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    """NS with the ``pce`` rows: one SQP iteration per update, the plans those of the run
    that solves the confirming QP (two iterations), bit for bit."""
    fast = _constrained_loop(ns_fields, 12)
    monkeypatch.setattr(AffineMomentsModel, "exact_qp", False)
    confirmed = _constrained_loop(ns_fields, 12)
    assert [r.iterations for r in fast] == [1] * len(fast)
    assert all(r.iterations >= 2 for r in confirmed)
    for a, b in zip(fast, confirmed, strict=True):
        assert a.status == b.status == "optimal"
        np.testing.assert_array_equal(a.v, b.v)


def _point(theta: np.ndarray, rows: np.ndarray, gradient: np.ndarray,
           jacobian: np.ndarray) -> SQPPoint:
    return SQPPoint(theta, 0.0, rows, gradient=gradient, jacobian=jacobian)


def test_the_kkt_check_refuses_what_is_not_a_kkt_point() -> None:
    """min ½‖θ‖² − 2θ₁ s.t. θ₁ ≤ 1, |θ| ≤ 5: θ = (1, 0), λ = 1 passes; a moved row gradient,
    a violated row, a stationarity residual or a bound multiplier off its bound fail."""
    g_row = np.array([[1.0, 0.0]])
    lower, upper = -5 * np.ones(2), 5 * np.ones(2)
    before = _point(np.zeros(2), np.array([-1.0]), np.array([-2.0, 0.0]), g_row)
    at = np.array([1.0, 0.0])
    lam, nu = np.array([1.0]), np.zeros(2)
    good = _point(at, np.array([0.0]), at - [2.0, 0.0], g_row)
    assert sqp._kkt_holds(before, good, lam, nu, lower, upper)
    moved = _point(at, np.array([0.0]), at - [2.0, 0.0], np.array([[1.0, 1e-9]]))
    assert not sqp._kkt_holds(before, moved, lam, nu, lower, upper)
    violated = _point(at, np.array([1e-6]), at - [2.0, 0.0], g_row)
    assert not sqp._kkt_holds(before, violated, lam, nu, lower, upper)
    off = _point(at, np.array([0.0]), at - [2.0, 1e-6], g_row)
    assert not sqp._kkt_holds(before, off, lam, nu, lower, upper)
    slack = _point(at, np.array([-0.5]), at - [2.0, 0.0], g_row)  # λ > 0 on an inactive row
    assert not sqp._kkt_holds(before, slack, lam, nu, lower, upper)
    assert not sqp._kkt_holds(before, good, lam, np.array([0.0, 1e-3]), lower, upper)
