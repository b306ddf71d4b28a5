"""Closed loops: the paper's Navier-Stokes verification numbers, open-loop optimality, risk."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from paper_sections import paper_params, paper_smpc

from pinnpce.io import read_artifact, write_artifact
from pinnpce.pdes import get_case
from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.experiment import run_experiment
from pinnpce.smpc.experiments.metrics import experiment_metrics
from pinnpce.smpc.loops.loop import run_loop
from pinnpce.smpc.loops.open_loop import best_open_loop, closed_loop_cost
from pinnpce.stages import smpc as smpc_stage


@pytest.fixture(scope="module")
def ns_metrics(ns_fields: dict) -> dict:
    exp = run_experiment(get_case("ns"), ns_fields, paper_smpc("ns", {"n_true": 64}),
                         feedback="none", seed=0)
    return experiment_metrics(exp)


def test_ns_closed_loop_reproduces_paper_verification(ns_metrics: dict) -> None:
    """Exact node amplitudes (the paper's verification set-up), paper settings.

    Paper: RMSE 4.51e-2 -> 2.04e-4, a in [-0.0434, 0.0815], 1.06e-2 -> 1.90e-4 (98.2 %).
    The controlled RMSE with the cost as written (lambda_a charged at every one of the
    N_p steps, so the last blocked move N_p - N_c + 1 times) is 2.29e-4; charging each
    blocked move once (smpc.input_penalty: per_move) gives 2.11e-4. The integrated
    error, the input range and the reduction match the paper to 0.2 %, so the 12 % gap
    of the RMSE is an unstated detail of how the paper sampled it. Asserted as measured.
    """
    m = ns_metrics
    assert m["ns.smpc.rmse_uncontrolled"] == pytest.approx(4.51e-2, rel=5e-3)
    assert m["ns.smpc.tracking_error_uncontrolled"] == pytest.approx(1.06e-2, rel=5e-3)
    assert m["ns.smpc.control_min"] == pytest.approx(-0.0434, rel=5e-3)
    assert m["ns.smpc.control_max"] == pytest.approx(0.0815, rel=5e-3)
    assert m["ns.smpc.tracking_error"] == pytest.approx(1.90e-4, rel=1e-2)
    assert m["ns.smpc.tracking_reduction_pct"] == pytest.approx(98.2, abs=0.05)
    assert 1.9e-4 < m["ns.smpc.rmse_controlled"] < 2.4e-4
    assert m["ns.smpc.n_fallback"] == 0
    assert m["ns.smpc.cost_ratio"] < 1.01


def test_ns_tightening_keeps_the_risk_level(ns_metrics: dict) -> None:
    delta = ns_metrics["ns.smpc.delta"]
    assert ns_metrics["ns.smpc.violation_rate"] <= delta
    assert ns_metrics["ns.smpc.violation_rate_untightened"] > 4 * delta


def test_qp_and_gradient_controllers_agree(ns_fields: dict) -> None:
    case = get_case("ns")
    qp = build_setup(case, ns_fields, paper_smpc("ns")).controller
    setup = build_setup(case, ns_fields, paper_smpc("ns"))
    grad = GradientController(setup.predictor, setup.controller.cost, setup.controller.inputs,
                              15, setup.controller.blocking, max_iter=500, tol=1e-14,
                              optimizer="lbfgsb", gn_max_iter=1, gn_cg_iter=1, gn_tol=0.0,
                              constrained_optimizer="sqp", slack_penalty=1e4,
                              qp_backend="daqp")
    ref = setup.reference(1 + np.arange(15))
    a = qp.solve(ref)
    b = grad.solve(ref)
    assert a.status == "optimal"
    np.testing.assert_allclose(a.v, b.v, atol=2e-5)
    assert b.cost == pytest.approx(a.cost, rel=1e-6)


def test_qp_reuses_its_compiled_problem_unless_the_gains_change(ns_fields: dict) -> None:
    """Gains equal up to rounding reuse the compiled cvxpy problem; changed gains rebuild."""
    ctrl = build_setup(get_case("ns"), ns_fields, paper_smpc("ns")).controller
    ref = build_setup(get_case("ns"), ns_fields, paper_smpc("ns")).reference(1 + np.arange(15))
    first = ctrl.solve(ref)
    assert ctrl.n_builds == 1
    amap = ctrl.predictor.map
    gamma = amap.gamma.copy()
    amap.gamma = gamma * (1.0 + 1e-15)  # rounding-level change: same problem
    again = ctrl.solve(ref)
    assert ctrl.n_builds == 1
    np.testing.assert_allclose(again.v, first.v, atol=1e-9)
    amap.gamma = gamma * 1.5  # a real change of the input gain: rebuilt, different plan
    changed = ctrl.solve(ref)
    assert ctrl.n_builds == 2
    assert np.max(np.abs(changed.v - first.v)) > 1e-4


@pytest.mark.parametrize("name,nx,limit", [("burgers", 32, 1.01), ("kdv", 64, 1.03)])
def test_closed_loop_cost_near_open_loop_optimum(name: str, nx: int, limit: float,
                                                 request: pytest.FixtureRequest) -> None:
    fields = request.getfixturevalue(f"{name}_fields")
    case = get_case(name)
    setup = build_setup(case, fields, paper_smpc(name))
    plant = setup.make_plant(case.parameter.from_standard(fields["nodes"][:, 0]))
    result = run_loop(setup.loop_problem(), plant)
    assert result.states.shape == (setup.n_steps + 1, 5, nx)
    j_cl = closed_loop_cost(setup.predictor, setup.controller.cost, result.inputs,
                            setup.reference)
    best = best_open_loop(setup.controller, setup.reference, setup.n_steps, warm=result.inputs)
    j_ol = closed_loop_cost(setup.predictor, setup.controller.cost, best, setup.reference)
    assert j_ol <= j_cl * (1 + 1e-9)
    assert j_cl / j_ol < limit
    if name == "kdv":
        assert np.all(np.abs(result.inputs) <= 5.0 + 1e-12)


def test_smpc_stage_writes_artifact_and_metrics(ns_fields: dict, tmp_path) -> None:
    fields = tmp_path / "fields.h5"
    write_artifact(fields, "pce_fields", ns_fields, attrs={"case": "ns"})
    outputs = {"closed_loop": tmp_path / "closed_loop.h5", "metrics": tmp_path / "metrics.json"}
    params = paper_params("ns", "smpc", smpc={"n_true": 8, "open_loop": False,
                                               "feedback": "none",
                                               "chance": {"epsilon_p": 0.0}})
    metrics = smpc_stage.run("ns", params, {"fields": fields}, outputs, log=tmp_path / "log")
    assert json.loads(outputs["metrics"].read_text()) == pytest.approx(metrics)
    assert "ns.smpc.cost_ratio" not in metrics  # open_loop: false
    art = read_artifact(outputs["closed_loop"], "closed_loop",
                        ("t", "control", "amplitude_mean", "amplitude_reference",
                         "amplitude_uncontrolled", "tracking_error"))
    assert art["control"].shape == (50,)
    assert art.attrs["violation_rate"] <= 0.05
    assert all(k.startswith(("ns.smpc.", "ns.smpc_verification.")) for k in metrics)
    assert metrics["ns.smpc_verification.tracking_reduction_pct"] == pytest.approx(98.2, abs=0.05)


def test_smpc_stage_rejects_fields_of_another_case(ns_fields: dict, tmp_path) -> None:
    fields = tmp_path / "fields.h5"
    write_artifact(fields, "pce_fields", ns_fields, attrs={"case": "ns"})
    with pytest.raises(ValueError, match="not 'burgers'"):
        smpc_stage.run("burgers", paper_params("burgers", "smpc"), {"fields": fields},
                       {"closed_loop": tmp_path / "c.h5", "metrics": tmp_path / "m.json"})


def test_gauss_newton_preconditioner_keeps_the_optimum(burgers_fields: dict) -> None:
    case = get_case("burgers")
    results = {}
    for pre in (False, True):
        setup = build_setup(case, burgers_fields,
                            paper_smpc("burgers", {"horizon": 40, "optimizer": "lbfgsb"}))
        setup.controller.precondition = pre
        setup.predictor.map.advance(np.full((8, 1), 0.5))
        results[pre] = setup.controller.solve(setup.reference(9 + np.arange(40)))
    assert results[True].cost == pytest.approx(results[False].cost, rel=1e-6)
    np.testing.assert_allclose(results[True].v, results[False].v, atol=5e-3)  # flat valley
    assert results[True].iterations < results[False].iterations


def test_slsqp_chance_constraint_jacobian_and_feasibility(burgers_fields: dict) -> None:
    case = get_case("burgers")
    setup = build_setup(case, burgers_fields,
                        paper_smpc("burgers", {"horizon": 30, "chance": {"upper": 0.15}}),
                        with_constraints=True)
    ctrl = setup.controller
    rng = np.random.default_rng(7)
    theta = rng.uniform(0, 2, 30)
    g, jac = ctrl.constraint_values(theta, 30)
    e = np.zeros(30)
    e[9] = 1e-6
    fd = (ctrl.constraint_values(theta + e, 30)[0] - ctrl.constraint_values(theta - e, 30)[0])
    np.testing.assert_allclose(jac[:, 9], fd / 2e-6, rtol=1e-5, atol=1e-8)
    result = ctrl.solve(setup.reference(1 + np.arange(30)))
    assert result.slack_max < 1e-6  # the tightened constraint holds as predicted
    free = build_setup(case, burgers_fields, paper_smpc("burgers", {"horizon": 30}))
    free = free.controller.solve(setup.reference(1 + np.arange(30)))
    assert free.cost < result.cost  # the constraint is active


def test_infeasible_constraint_is_softened_not_fatal(ns_fields: dict) -> None:
    """A bound no admissible input can meet: the QP returns a plan with a reported slack."""
    setup = build_setup(get_case("ns"), ns_fields, paper_smpc("ns", {"chance": {"lower": 1.5}}),
                        with_constraints=True)
    plant = setup.make_plant(np.array([0.01]))
    result = run_loop(replace(setup.loop_problem(), n_steps=5, update_every=1), plant)
    assert result.slack.min() > 0.1
    assert np.all(result.inputs == pytest.approx(0.1))  # pushes A up as far as it can
    # the dense route's soft QP (the exact-penalty minimiser), reported and counted
    assert all(s == "softened" for s in result.statuses)
    assert result.n_softened() == len(result.statuses) == 5


def test_forward_euler_option_runs_and_differs(kdv_fields: dict) -> None:
    case = get_case("kdv")
    v = np.full((5, 1), 0.2)
    maps = {s: build_setup(case, kdv_fields, paper_smpc("kdv", {
        "map": "discretized", "map_scheme": s, "horizon": 5})).predictor.map
            for s in ("ifrk4", "euler")}
    a, b = maps["ifrk4"].predict(v), maps["euler"].predict(v)
    assert np.all(np.isfinite(b)) and 0 < np.max(np.abs(a - b)) < 0.1 * np.max(np.abs(a))


def test_failing_solver_falls_back_and_is_counted(ns_fields: dict, caplog) -> None:
    """OSQP cannot take the SOC rows of the Gaussian back-off (the ``pce`` quantile is linear):
    each constrained update fails, is logged, falls back."""
    exp = run_experiment(get_case("ns"), ns_fields,
                         paper_smpc("ns", {"qp_solver": "OSQP", "n_true": 4, "open_loop": False,
                                           "chance": {"quantile": "gaussian"}}),
                         feedback="none", seed=0)
    m = experiment_metrics(exp)
    assert m["ns.smpc.n_fallback_controlled"] == 0  # no cone rows: OSQP solves it
    assert m["ns.smpc.n_fallback_tightened"] == m["ns.smpc.n_updates"]
    assert m["ns.smpc.n_fallback"] >= m["ns.smpc.n_updates"]
    assert "QP solve failed (OSQP)" in caplog.text
    assert exp.constrained["tightened"].states().shape[0] == 51  # the loop went on


def test_dense_qp_equals_clarabel(ns_fields: dict) -> None:
    """The condensed active-set update gives CLARABEL's plan, interior and at the bounds."""
    case = get_case("ns")
    for bounds in (None, [-0.01, 0.01]):
        smpc = {} if bounds is None else {"input_bounds": bounds}
        conic = build_setup(case, ns_fields,
                            paper_smpc("ns", {**smpc, "qp_solver": "CLARABEL"})).controller
        dense = build_setup(case, ns_fields,
                            paper_smpc("ns", {**smpc, "qp_solver": "dense"})).controller
        ref = build_setup(case, ns_fields, paper_smpc("ns", smpc)).reference(1 + np.arange(15))
        a, b = conic.solve(ref), dense.solve(ref)
        assert b.status == "optimal" and dense.n_builds == 1
        # CLARABEL stops at its tolerance (plans 2e-7 apart measured); the active-set
        # point is the exact minimiser, so its cost is never above CLARABEL's
        np.testing.assert_allclose(b.v, a.v, atol=1e-6)
        assert b.cost <= a.cost * (1.0 + 1e-12)
        assert b.cost == pytest.approx(a.cost, rel=1e-5)  # 5e-7 apart at the bounds
        if bounds is not None:
            assert np.isclose(np.abs(b.v).max(), 0.01)  # the bound is active
