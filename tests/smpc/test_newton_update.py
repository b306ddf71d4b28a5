"""The projected Newton update of the shift map: exact separable cost, L-BFGS-B's optimum."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from paper_sections import paper_smpc

from pinnpce.pdes import get_case
from pinnpce.smpc.control.problem import TrackingCost
from pinnpce.smpc.control.projected_newton import projected_newton
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.settings import UNIFORM_INPUT, ActuatorSettings
from pinnpce.smpc.loops.loop import run_loop
from pinnpce.smpc.loops.open_loop import closed_loop_cost


def _setup(fields: dict, name: str, actuators: ActuatorSettings = UNIFORM_INPUT,
           **smpc: object):  # noqa: ANN202
    base = {"horizon": 12, "chance": {"enabled": False}, "n_true": 2}
    return build_setup(get_case(name), fields, paper_smpc(name, {**base, **smpc}),
                       actuators=actuators)


@pytest.mark.parametrize("name", ["burgers", "kdv"])
def test_separable_cost_is_the_fused_objective_with_its_exact_hessian(
        name: str, burgers_fields: dict, kdv_fields: dict) -> None:
    """J and ∇J equal tracking_objective (1e-13), from a shifted, offset state, with a terminal
    weight and ρ' ≠ 1; the Hessian equals central differences of the exact gradient."""
    fields = burgers_fields if name == "burgers" else kdv_fields
    setup = _setup(fields, name, rho=0.3)
    step_map, moments = setup.predictor.map, setup.predictor.moments
    cost = TrackingCost(setup.controller.cost.state_weight, setup.controller.cost.input_weight,
                        variance_weight=1.3, terminal_factor=2.5)
    rng = np.random.default_rng(1)
    step_map.advance(0.4 * rng.standard_normal((5, 1)))
    reference = setup.reference(step_map.time_index + 1 + np.arange(12))
    objective = step_map.newton_objective(reference, cost, moments)
    for _ in range(3):
        v = 0.6 * rng.standard_normal(12)
        value, grad, curvature = objective.evaluate(v)
        ref_value, ref_grad = step_map.tracking_objective(v[:, None], reference, cost, moments)
        assert value == pytest.approx(ref_value, rel=1e-13)
        np.testing.assert_allclose(grad, ref_grad[:, 0], rtol=0,
                                   atol=1e-13 * np.abs(ref_grad).max())
        h = 1e-6
        numeric = np.stack([(objective.evaluate(v + h * e)[1] - objective.evaluate(v - h * e)[1])
                            / (2 * h) for e in np.eye(12)])
        exact = objective.hessian(curvature)
        np.testing.assert_allclose(exact, numeric, rtol=0, atol=1e-7 * np.abs(exact).max())
        convex = objective.convex_hessian(curvature)
        assert np.all(np.linalg.eigvalsh(convex) > 0)
        np.testing.assert_allclose(convex, objective.hessian(np.maximum(curvature, 0.0)))


@pytest.mark.parametrize(("name", "bounds", "moves"),
                         [("burgers", None, None), ("kdv", [-0.5, 0.5], None), ("kdv", None, 4),
                          ("kdv", [-0.3, 0.3], 5)])
def test_newton_reaches_the_lbfgsb_optimum(name: str, bounds: list | None, moves: int | None,
                                           burgers_fields: dict, kdv_fields: dict) -> None:
    """Cold start: Newton's J is at most L-BFGS-B's (tight tolerances) and the plans agree,
    with bounds active or not and with move blocking."""
    fields = burgers_fields if name == "burgers" else kdv_fields
    out = {}
    for optimizer in ("lbfgsb", "newton"):
        setup = _setup(fields, name, input_bounds=bounds, control_moves=moves,
                       optimizer=optimizer, tol=1e-14, max_iter=5000)
        setup.predictor.map.advance(np.full((3, 1), 0.2))
        out[optimizer] = setup.controller.solve(setup.reference(4 + np.arange(12)), None)
    lb, nt = out["lbfgsb"], out["newton"]
    assert lb.status == "optimal" and nt.status == "optimal"
    assert nt.cost <= lb.cost * (1 + 1e-9)
    np.testing.assert_allclose(nt.v, lb.v, rtol=0, atol=1e-4 * np.abs(lb.v).max())
    assert nt.evaluations >= 1  # J, ∇J, T'' evaluations are counted (the MC extrapolation)
    if bounds is not None:
        assert np.isclose(np.abs(nt.v).max(), bounds[1])


@pytest.mark.parametrize("name", ["burgers", "kdv"])
def test_newton_closed_loop_matches_lbfgsb(name: str, burgers_fields: dict,
                                           kdv_fields: dict) -> None:
    """The paper's receding-horizon loop (horizon, update period, bounds): whole-run cost within
    1e-5 of the L-BFGS-B loop's, with a few evaluations per update instead of tens."""
    fields = burgers_fields if name == "burgers" else kdv_fields
    costs, evaluations = {}, {}
    for optimizer in ("lbfgsb", "newton"):
        case = get_case(name)
        setup = build_setup(case, fields,
                            paper_smpc(name, {"chance": {"enabled": False}, "n_true": 2,
                                              "horizon": 20, "n_steps": 40,
                                              "optimizer": optimizer}))
        before = setup.controller.n_evaluations
        plant = setup.make_plant(case.parameter.from_standard(np.zeros(1)))
        result = run_loop(replace(setup.loop_problem(), n_steps=40), plant)
        assert "fallback" not in result.statuses
        costs[optimizer] = closed_loop_cost(setup.predictor, setup.controller.cost,
                                            result.inputs, setup.reference)
        evaluations[optimizer] = (setup.controller.n_evaluations - before) / len(result.costs)
    assert costs["newton"] == pytest.approx(costs["lbfgsb"], rel=1e-5)
    assert evaluations["newton"] < evaluations["lbfgsb"]


def test_projected_newton_on_a_nonconvex_cost_takes_the_convex_model() -> None:
    """J = Σ (θ² − 1)² + 0.1 Σ θ from θ = 0.1 (exact Hessian indefinite there): the convex model
    carries it into a basin, exact Newton finishes; with a bound the bound holds."""
    def evaluate(theta: np.ndarray):  # noqa: ANN202
        value = float(np.sum((theta**2 - 1) ** 2) + 0.1 * np.sum(theta))
        return value, 4 * theta * (theta**2 - 1) + 0.1, theta

    def hessian(theta: np.ndarray) -> np.ndarray:
        return np.diag(12 * theta**2 - 4)

    def convex(theta: np.ndarray) -> np.ndarray:
        return np.diag(np.maximum(12 * theta**2 - 4, 0.0) + 1.0)

    res = projected_newton(evaluate, hessian, convex, np.full(3, 0.1), np.full(3, -np.inf),
                           np.full(3, np.inf), tol=1e-14, max_iter=100)
    assert res.success and res.convexified >= 1
    np.testing.assert_allclose(np.abs(evaluate(res.x)[1]), 0.0, atol=1e-7)
    assert np.all(np.abs(np.abs(res.x) - 1) < 0.05)
    bounded = projected_newton(evaluate, hessian, convex, np.full(3, 0.1), np.full(3, 0.2),
                               np.full(3, 2.0), tol=1e-14, max_iter=100)
    assert bounded.success
    assert np.all(bounded.x >= 0.2) and np.all(np.abs(bounded.x - 0.97) < 0.05)


def test_optimizer_choices_are_checked(kdv_fields: dict) -> None:
    """auto: newton for the shift map, gauss_newton for the discretized map; newton on the
    discretized map is refused with one line naming the key."""
    assert _setup(kdv_fields, "kdv").controller.optimizer == "newton"
    discretized = {"actuators": ActuatorSettings("fourier", 3, None)}
    assert _setup(kdv_fields, "kdv", **discretized).controller.optimizer == "gauss_newton"
    with pytest.raises(ValueError, match="smpc.optimizer: 'newton' needs the shift map"):
        _setup(kdv_fields, "kdv", optimizer="newton", **discretized)
    assert _setup(kdv_fields, "kdv", optimizer="lbfgsb").controller.optimizer == "lbfgsb"
