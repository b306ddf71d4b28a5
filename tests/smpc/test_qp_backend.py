"""``smpc.qp_backend``: the SMPC updates with DAQP and with the own active-set QP solver.

Both backends solve the same condensed QPs (the SQP subproblems on the shift map, the
discretized map and the NS dense route, and the soft form where a QP is infeasible), so
the plans are the same up to the QPs' round-off: stated tolerance 1e-8 of the plan's size
(the differences seen are below 1e-11), the cost 1e-10 relative, and the statuses and the
soft-form counts equal.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from paper_sections import paper_smpc

from pinnpce.pdes import get_case
from pinnpce.smpc.control.daqp_qp import DaqpQP
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.loops.loop import run_loop

BACKENDS = ("active_set", "daqp")


def _setup(fields: dict, name: str, **smpc: object):  # noqa: ANN202
    settings = paper_smpc(name, {"n_true": 2, **smpc})
    return build_setup(get_case(name), fields, settings, epsilon_p=0.0, with_constraints=True)


def _one_update(fields: dict, name: str, **smpc: object) -> dict:
    out = {}
    for backend in BACKENDS:
        setup = _setup(fields, name, qp_backend=backend, **smpc)
        ctrl = setup.controller
        assert ctrl.qp_backend == backend
        out[backend] = ctrl.solve(setup.reference(1 + np.arange(ctrl.horizon_now())), None)
    ref, new = out["active_set"], out["daqp"]
    assert new.status == ref.status and new.route == ref.route
    assert new.qp_softened == ref.qp_softened
    np.testing.assert_allclose(new.v, ref.v, rtol=0, atol=1e-8 * np.abs(ref.v).max())
    assert abs(new.cost - ref.cost) <= 1e-10 * abs(ref.cost)
    return out


def test_shift_map_burgers_update(burgers_fields: dict) -> None:
    out = _one_update(burgers_fields, "burgers", horizon=40, tol=1e-12, max_iter=500)
    assert out["daqp"].route == "sqp" and out["daqp"].status == "optimal"


def test_discretized_map_allen_cahn_update(allen_cahn_fields: dict) -> None:
    out = _one_update(allen_cahn_fields, "allen_cahn", horizon=4, tol=1e-12, max_iter=300,
                      chance={"enabled": True, "upper": 0.3})
    assert out["daqp"].route == "sqp"


def test_ns_dense_route_update(ns_fields: dict) -> None:
    out = _one_update(ns_fields, "ns", qp_solver="dense")
    assert out["daqp"].route == "dense_sqp" and out["daqp"].status == "optimal"
    setup = _setup(ns_fields, "ns", qp_solver="dense", qp_backend="daqp")
    setup.controller.solve(setup.reference(1 + np.arange(setup.controller.horizon_now())))
    assert all(isinstance(entry[2], DaqpQP) for entry in setup.controller._dense_sqp.values())


def test_softened_updates_are_counted_alike(kdv_fields: dict) -> None:
    """Rows no bounded input meets: both backends take the soft form, counted the same."""
    loops = {}
    for backend in BACKENDS:
        setup = _setup(kdv_fields, "kdv", qp_backend=backend, chance={"lower": 5.0},
                       input_bounds=[-0.5, 0.5], n_steps=10, update_every=5)
        loops[backend] = run_loop(replace(setup.loop_problem(), n_steps=10, update_every=5),
                                  setup.make_plant(np.array([0.2])))
    assert loops["daqp"].n_softened() == loops["active_set"].n_softened() == 2
    np.testing.assert_allclose(loops["daqp"].inputs, loops["active_set"].inputs, rtol=0,
                               atol=1e-8 * np.abs(loops["active_set"].inputs).max())


def test_warm_started_closed_loop_kdv(kdv_fields: dict) -> None:
    """A closed loop (shifted plans and working sets as warm starts): the same inputs."""
    loops = {}
    for backend in BACKENDS:
        setup = _setup(kdv_fields, "kdv", qp_backend=backend, n_steps=20, update_every=5,
                       tol=1e-12, max_iter=500)
        loops[backend] = run_loop(replace(setup.loop_problem(), n_steps=20, update_every=5),
                                  setup.make_plant(np.array([0.3])))
    assert loops["daqp"].statuses == loops["active_set"].statuses
    assert "fallback" not in loops["daqp"].statuses
    np.testing.assert_allclose(loops["daqp"].inputs, loops["active_set"].inputs, rtol=0,
                               atol=1e-8 * np.abs(loops["active_set"].inputs).max())


def test_qp_backend_key_is_checked(kdv_fields: dict) -> None:
    with pytest.raises(ValueError, match="qp_backend"):
        _setup(kdv_fields, "kdv", qp_backend="quadprog")

