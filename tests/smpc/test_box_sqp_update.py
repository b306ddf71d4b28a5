"""The bound-only SQP update of the discretized map (``smpc.optimizer: box_sqp``): box QPs of a
fixed Hessian (the Galerkin or linear-part Gauss–Newton Hessian) with the exact gradient.

It must reach the L-BFGS-B optimum from a cold start (bounds active or not, move
blocking) and keep the whole-run closed-loop cost of the Gauss–Newton update; its recovery
from a warm plan that blows the prediction up is tested with Gauss–Newton's
(tests/smpc/test_fast_update.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from paper_sections import paper_smpc
from update_loops import closed_loop_run_cost

import pinnpce.smpc.control.gradient_controller as gradient_controller
from pinnpce.pdes import get_case
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.settings import ActuatorSettings


def _setup(fields: dict, name: str, **smpc: object):  # noqa: ANN202
    base = {"horizon": 8, "chance": {"enabled": False}, "n_true": 2}
    return build_setup(get_case(name), fields, paper_smpc(name, {**base, **smpc}),
                       actuators=ActuatorSettings("fourier", 5, None))


@pytest.mark.parametrize(("bounds", "moves"), [(None, None), ([-0.4, 0.4], None), (None, 3)])
def test_box_sqp_reaches_the_lbfgsb_optimum(bounds: list | None, moves: int | None,
                                            kdv_fields: dict) -> None:
    """From a cold start, the SQP iterated to convergence matches L-BFGS-B's cost to 1e-6
    (relative) and its plan to 1e-3 of its size (the Galerkin Hessian); with bounds, some
    bound is active."""
    out = {}
    for optimizer in ("lbfgsb", "box_sqp"):
        setup = _setup(kdv_fields, "kdv", input_bounds=bounds, optimizer=optimizer,
                       control_moves=moves, tol=1e-15, max_iter=5000)
        out[optimizer] = setup.controller.solve(setup.reference(1 + np.arange(8)), None)
    lb, sqp = out["lbfgsb"], out["box_sqp"]
    assert sqp.status == "optimal" and lb.status != "fallback" and sqp.route == "box_sqp"
    assert sqp.cost <= lb.cost * (1 + 1e-6)
    assert abs(sqp.cost - lb.cost) <= 1e-6 * lb.cost
    np.testing.assert_allclose(sqp.v, lb.v, rtol=0, atol=1e-3 * np.abs(lb.v).max())
    if bounds is not None:
        assert np.isclose(np.abs(sqp.v).max(), 0.4)


def test_box_sqp_closed_loop_matches_gauss_newton(kdv_fields: dict) -> None:
    """In the closed loop (warm starts, the shifted active bounds) the whole-run cost is
    within 0.5 % of the Gauss–Newton closed loop's and no update falls back."""
    costs = {}
    for optimizer in ("gauss_newton", "box_sqp"):
        setup = _setup(kdv_fields, "kdv", optimizer=optimizer, input_bounds=[-0.5, 0.5])
        costs[optimizer], statuses = closed_loop_run_cost(setup, 20, 4)
        assert "fallback" not in statuses
    assert abs(costs["box_sqp"] / costs["gauss_newton"] - 1.0) < 5e-3


def test_auto_takes_box_sqp_for_a_reaction_where_the_galerkin_hessian_is_built(
        kdv_fields: dict, allen_cahn_fields: dict, monkeypatch: pytest.MonkeyPatch) -> None:
    """auto on the discretized map: box_sqp for Allen–Cahn's reaction (real flux factor) at
    N·m <= GALERKIN_MAX_INPUTS, gauss_newton above it and for KdV's transport term."""
    assert _setup(allen_cahn_fields, "allen_cahn").controller.optimizer == "box_sqp"
    assert _setup(kdv_fields, "kdv").controller.optimizer == "gauss_newton"  # 𝓜 = −∂ₓ
    monkeypatch.setattr(gradient_controller, "GALERKIN_MAX_INPUTS", 39)  # N·m = 8·5
    assert _setup(allen_cahn_fields, "allen_cahn").controller.optimizer == "gauss_newton"


def test_auto_is_resolved_again_for_the_whole_run_open_loop(allen_cahn_fields: dict) -> None:
    """best_open_loop solves the whole run with the same controller: auto then takes
    gauss_newton above GALERKIN_MAX_INPUTS inputs (41·5 > 200), an explicit box_sqp stays."""
    auto = _setup(allen_cahn_fields, "allen_cahn").controller
    assert auto.optimizer_for(8) == "box_sqp" and auto.optimizer_for(41) == "gauss_newton"
    fixed = _setup(allen_cahn_fields, "allen_cahn", optimizer="box_sqp").controller
    assert fixed.optimizer_for(41) == "box_sqp"


def test_box_sqp_needs_the_discretized_map(kdv_fields: dict) -> None:
    with pytest.raises(ValueError, match="smpc.optimizer: 'box_sqp' needs the discretized"):
        build_setup(get_case("kdv"), kdv_fields,
                    paper_smpc("kdv", {"horizon": 8, "chance": {"enabled": False},
                                       "n_true": 2, "optimizer": "box_sqp"}),
                    actuators=ActuatorSettings("uniform", 1, None))
