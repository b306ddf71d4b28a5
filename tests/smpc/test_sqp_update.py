"""The SQP chance-constrained update against its independent references, on every map.

References: scipy SLSQP (``smpc.constrained_optimizer: slsqp``) for the shift map
(Burgers, KdV) and the discretized map (Allen–Cahn, 5 Fourier actuators); cvxpy +
CLARABEL (``smpc.qp_solver: CLARABEL``) for the affine NS amplitude map. Tolerances,
stated per map: the optimal cost J agrees to 1e-7 relative (shift map, discretized
map; both methods stop at ftol/tol 1e-10 resp. 1e-9 of J) and to 1e-6 relative for NS
(CLARABEL's default accuracy on a nearly flat problem), the plans agree to 1e-3 of
their size, and the returned plan violates no tightened row by more than 1e-8.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from paper_sections import paper_smpc

from pinnpce.pdes import get_case
from pinnpce.smpc.control.controller import evaluate_plan, moves_to_inputs
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.settings import ActuatorSettings
from pinnpce.smpc.loops.loop import run_loop


def _setup(fields: dict, name: str, epsilon_p: float = 0.0, actuators: tuple | None = None,
           **smpc: object):  # noqa: ANN202
    kw = {} if actuators is None else {"actuators": ActuatorSettings(actuators[0],
                                                                     actuators[1], None)}
    settings = paper_smpc(name, {"n_true": 2, **smpc})
    return build_setup(get_case(name), fields, settings, epsilon_p=epsilon_p,
                       with_constraints=True, **kw)


def _row_violation(setup, v: np.ndarray) -> float:  # noqa: ANN001
    ctrl = setup.controller
    pm = ctrl.predictor.predict(v)
    rows = np.atleast_2d(ctrl.constraints.rows)
    return float(np.max(ctrl.constraints.evaluate(pm.mean @ rows.T, pm.deviations @ rows.T)[0]))


def _compare(fields: dict, name: str, smpc: dict, rtol_cost: float,
             actuators: tuple | None = None, key: str = "constrained_optimizer",
             choices: tuple[str, str] = ("slsqp", "sqp")) -> dict:
    out = {}
    for choice in choices:
        setup = _setup(fields, name, actuators=actuators, **{key: choice, **smpc})
        ctrl = setup.controller
        res = ctrl.solve(setup.reference(1 + np.arange(ctrl.horizon_now())), None)
        assert res.status in ("optimal", "softened") or res.status.startswith("stopped"), \
            res.status
        out[choice] = (res, setup)
    ref, new = out[choices[0]][0], out[choices[1]][0]
    assert new.status == "optimal"
    assert abs(new.cost - ref.cost) <= rtol_cost * abs(ref.cost)
    np.testing.assert_allclose(new.v, ref.v, rtol=0, atol=1e-3 * np.abs(ref.v).max())
    assert _row_violation(out[choices[1]][1], new.v) <= 1e-8
    return out


def _binding(setup, v: np.ndarray) -> bool:  # noqa: ANN001
    return _row_violation(setup, v) > -1e-6


def test_shift_map_burgers_matches_slsqp(burgers_fields: dict) -> None:
    """Burgers (shift map, uniform input, no input bounds), u <= 0.2 at the sensors binds."""
    out = _compare(burgers_fields, "burgers", {"horizon": 40, "tol": 1e-12, "max_iter": 500},
                   1e-7)
    assert _binding(out["sqp"][1], out["sqp"][0].v)


def test_shift_map_kdv_with_bounds_matches_slsqp(kdv_fields: dict) -> None:
    """KdV (shift map) with the input bounds [-5, 5] and u >= -0.15 at two sensors."""
    _compare(kdv_fields, "kdv", {"tol": 1e-12, "max_iter": 500}, 1e-7)


def test_shift_map_tight_bound_binds_and_matches(kdv_fields: dict) -> None:
    """A lower bound raised until it binds (KdV): still the SLSQP optimum."""
    out = _compare(kdv_fields, "kdv", {"tol": 1e-12, "max_iter": 500,
                                       "chance": {"lower": 0.05}}, 1e-7)
    assert _binding(out["sqp"][1], out["sqp"][0].v)


def test_discretized_map_allen_cahn_matches_slsqp(allen_cahn_fields: dict) -> None:
    """Allen–Cahn on the discretized map, 5 Fourier actuators, horizon 4, u <= 0.65 at x = 1."""
    out = _compare(allen_cahn_fields, "allen_cahn",
                   {"horizon": 4, "tol": 1e-12, "max_iter": 300,
                    "chance": {"enabled": True, "upper": 0.3}},
                   1e-7)
    assert _binding(out["sqp"][1], out["sqp"][0].v)


def test_discretized_map_burgers_fourier_matches_slsqp(burgers_fields: dict) -> None:
    """Burgers with 4 Fourier actuators (the discretized map) and its chance rows."""
    _compare(burgers_fields, "burgers", {"horizon": 6, "tol": 1e-12, "max_iter": 300},
             1e-7, actuators=("fourier", 4))


def test_affine_ns_dense_matches_clarabel(ns_fields: dict) -> None:
    """NS amplitude map, pce back-off: the dense active-set route against cvxpy + CLARABEL."""
    out = _compare(ns_fields, "ns", {}, 1e-6, key="qp_solver", choices=("CLARABEL", "dense"))
    assert out["dense"][0].iterations <= 3  # exact in one pass, the next confirms


def test_affine_ns_dense_reports_the_plan_cost_and_excess(ns_fields: dict) -> None:
    """The dense constrained update reports the SQP's J and max(g, 0) at its plan: the cost
    and the row excess of that plan as predicted (evaluate_plan), up to rounding."""
    setup = _setup(ns_fields, "ns", qp_solver="dense")
    ctrl = setup.controller
    reference = setup.reference(1 + np.arange(ctrl.horizon_now()))
    res = ctrl.solve(reference, None)
    assert res.status == "optimal" and res.route == "dense_sqp"
    cost, slack = evaluate_plan(ctrl.predictor, ctrl.cost, ctrl.constraints, res.v,
                                reference[:ctrl.horizon_now()])
    assert abs(res.cost - cost) <= 1e-12 * abs(cost)
    assert abs(res.slack_max - slack) <= 1e-12


def test_infeasible_rows_are_softened_and_counted(kdv_fields: dict) -> None:
    """A lower bound no bounded input can reach: the soft QP's plan, counted, never a crash
    or a silently dropped row (the plan is the exact-penalty minimiser: it reduces the
    violation against the uncontrolled plan)."""
    setup = _setup(kdv_fields, "kdv", chance={"lower": 5.0}, input_bounds=[-0.5, 0.5],
                   n_steps=10, update_every=5)
    ctrl = setup.controller
    res = ctrl.solve(setup.reference(1 + np.arange(ctrl.horizon_now())), None)
    assert res.status == "softened" and res.qp_softened >= 1 and res.slack_max > 0
    zero = moves_to_inputs(np.zeros(ctrl.horizon_now()), ctrl.blocking, ctrl.horizon_now(), 1)
    assert res.slack_max <= _row_violation(setup, zero)
    setup = _setup(kdv_fields, "kdv", chance={"lower": 5.0}, input_bounds=[-0.5, 0.5],
                   n_steps=10, update_every=5)
    loop = run_loop(replace(setup.loop_problem(), n_steps=10, update_every=5),
                    setup.make_plant(np.array([0.2])))
    assert loop.n_softened() == len(loop.statuses) == 2


def test_warm_started_closed_loop_matches_slsqp(kdv_fields: dict) -> None:
    """A closed loop (shifted plans and working sets): the SQP loop's inputs follow SLSQP's."""
    inputs = {}
    for choice in ("slsqp", "sqp"):
        setup = _setup(kdv_fields, "kdv", constrained_optimizer=choice, n_steps=20,
                       update_every=5, tol=1e-12, max_iter=500)
        loop = run_loop(replace(setup.loop_problem(), n_steps=20, update_every=5),
                        setup.make_plant(np.array([0.3])))
        assert "fallback" not in loop.statuses
        inputs[choice] = loop.inputs
    np.testing.assert_allclose(inputs["sqp"], inputs["slsqp"], rtol=0,
                               atol=1e-3 * np.abs(inputs["slsqp"]).max())


def test_constrained_optimizer_key_is_checked(kdv_fields: dict) -> None:
    with pytest.raises(ValueError, match="constrained_optimizer"):
        _setup(kdv_fields, "kdv", constrained_optimizer="ipopt")
