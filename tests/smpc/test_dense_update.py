"""The dense QP update of the amplitude map: precomputed, warm-started, cvxpy-free, lean."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from paper_sections import paper_smpc
from update_loops import receding_updates

from pinnpce.pdes import get_case
from pinnpce.smpc.control.controller import evaluate_plan
from pinnpce.smpc.control.qp_controller import DenseUpdate
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.experiment import run_batch
from pinnpce.smpc.experiments.feedback import measurement_model


def test_affine_offset_is_the_affine_offset_bit_for_bit(ns_fields: dict) -> None:
    """Inside the fields' window and past T (the continued uncontrolled amplitude)."""
    amap = build_setup(get_case("ns"), ns_fields, paper_smpc("ns")).predictor.map
    rng = np.random.default_rng(0)
    out = np.empty((15, amap.n_members, 1))
    for k in (0, 7, 40, 49):
        amap.reset()
        amap.advance(0.05 * rng.standard_normal((k, 1)))
        offset, _ = amap.affine(15)
        np.testing.assert_array_equal(amap.affine_offset(15, out), offset)
    with pytest.raises(ValueError, match="affine_offset: out"):
        amap.affine_offset(15, np.empty((15, amap.n_members, 2)))


def test_dense_loop_equals_the_moment_path_and_the_cost_its_plan(ns_fields: dict) -> None:
    """The fast path (E z from the offset written in place) and the moment-map path give the
    same plans; the reported cost is evaluate_plan's J of the plan (R charged at every step,
    whichever penalty the QP uses); bounds active or not."""
    case = get_case("ns")
    for bounds, penalty in (([-0.1, 0.1], "per_step"), ([-0.01, 0.01], "per_step"),
                            ([-0.1, 0.1], "per_move")):
        smpc = {"input_bounds": bounds, "input_penalty": penalty}
        setup = build_setup(case, ns_fields, paper_smpc("ns", smpc))
        fast = receding_updates(setup.controller, setup.reference, 30)
        dense = setup.controller._compiled[15]["dense"]
        assert isinstance(dense, DenseUpdate) and dense.e is not None
        assert all(r.status == "optimal" for r in fast)
        slow_setup = build_setup(case, ns_fields, paper_smpc("ns", smpc))
        slow_ctrl = slow_setup.controller
        slow_ctrl.solve(slow_setup.reference(1 + np.arange(15)))
        slow_ctrl._compiled[15]["dense"].e = None  # r₀ through the moment maps
        slow = receding_updates(slow_ctrl, slow_setup.reference, 30)
        for a, b in zip(fast, slow, strict=True):
            np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-12)
        amap = setup.predictor.map
        amap.reset()
        for res in fast[:5]:
            ref = setup.reference(amap.time_index + 1 + np.arange(15))
            value = evaluate_plan(setup.predictor, setup.controller.cost, None, res.v, ref)[0]
            assert res.cost == pytest.approx(value, rel=1e-12)
            amap.advance(res.v[:1])
        if bounds[1] == 0.01:
            assert max(np.abs(r.v).max() for r in fast) == pytest.approx(0.01)


def test_warm_started_update_reuses_its_working_set(ns_fields: dict) -> None:
    """With the bound active in the closed loop, the warm start holds the right working set:
    after the first updates, one active-set iteration per update and no new factorisation."""
    setup = build_setup(get_case("ns"), ns_fields,
                        paper_smpc("ns", {"input_bounds": [-0.01, 0.01]}))
    results = receding_updates(setup.controller, setup.reference, 40)
    box = setup.controller._compiled[15]["dense"].box
    factorised = box.n_factorisations
    assert 1 < factorised < 2**5  # the bound held on some moves, not every pattern met
    # the same loop again: nothing new to factorise
    more = receding_updates(setup.controller, setup.reference, 40)
    assert box.n_factorisations == factorised
    assert [r.iterations for r in more] == [r.iterations for r in results]
    assert np.median([r.iterations for r in more[5:]]) == 1


def _update_peak_bytes(ns_fields: dict, horizon: int, explicit: bool) -> int:
    """tracemalloc peak (bytes) of one warm-started dense update of the given horizon."""
    setup = build_setup(get_case("ns"), ns_fields, paper_smpc("ns", {"horizon": horizon}))
    ctrl = setup.controller
    ref = setup.reference(1 + np.arange(horizon))
    plan = ctrl.solve(ref).v[1:]
    if not explicit:
        dense = ctrl._compiled[horizon]["dense"]
        dense.e, dense._explicit = None, False  # r₀ through the moment maps
    ctrl.solve(ref, plan)
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        res = ctrl.solve(ref, plan)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert res.status == "optimal"
    return peak - before


def test_a_dense_update_allocates_nothing_that_grows_with_the_problem(ns_fields: dict) -> None:
    """From N = 15 to 60 steps the peak memory of an update grows by little more than the
    returned plan (45 × 8 bytes): no offset, moment, residual or matrix array is allocated
    (numpy's own per-call bookkeeping, a few kB, is the same for both). The moment-map path
    of large ensembles, which allocates μ₀ and d₀, grows by more: the check can fail."""
    plan_growth = 45 * 8
    fast = {n: _update_peak_bytes(ns_fields, n, True) for n in (15, 60)}
    assert fast[60] - fast[15] < 2 * plan_growth, fast
    moments = {n: _update_peak_bytes(ns_fields, n, False) for n in (15, 60)}
    assert moments[60] - moments[15] > 2 * plan_growth, moments


def test_the_dense_update_leaves_cvxpy_out() -> None:
    """A fresh interpreter: a closed loop of dense updates never imports cvxpy."""
    tests = Path(__file__).resolve().parent
    code = (
        "import json, sys\n"
        f"sys.path.insert(0, {str(tests)!r})\n"
        "import numpy as np\n"
        "from conftest import exact_fields\n"
        "from paper_sections import paper_smpc\n"
        "from pinnpce.pdes import get_case\n"
        "from pinnpce.smpc.experiments.builders import build_setup\n"
        "setup = build_setup(get_case('ns'), exact_fields('ns', 8), paper_smpc('ns'))\n"
        "ctrl, plan = setup.controller, None\n"
        "for k in range(5):\n"
        "    res = ctrl.solve(setup.reference(k + 1 + np.arange(15)), plan)\n"
        "    ctrl.predictor.map.advance(res.v[:1]); plan = res.v[1:]\n"
        "print(json.dumps({'status': res.status, 'cvxpy': 'cvxpy' in sys.modules}))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {"status": "optimal",
                                                               "cvxpy": False}


def test_affine_offset_follows_a_re_anchored_map(ns_fields: dict) -> None:
    """The measured loop re-anchors the NS map to the state estimate at every update
    (AmplitudeODEMap.set_current binds a new uncontrolled trajectory): the in-place offset of
    the dense route must follow it, bit for bit with affine()'s."""
    settings = paper_smpc("ns", {"feedback": "measured", "chance": {"enabled": False}})
    amap = build_setup(get_case("ns"), ns_fields, settings).predictor.map
    assert hasattr(amap, "set_current")
    rng = np.random.default_rng(1)
    out = np.empty((15, amap.n_members, 1))
    amap.reset()
    amap.affine_offset(15, out)  # the table of the un-anchored trajectory exists
    for _ in range(5):
        amap.advance(0.05 * rng.standard_normal((1, 1)))
        amap.set_current(amap.current() * (1.0 + 0.1 * rng.standard_normal((amap.n_members, 1))))
        np.testing.assert_array_equal(amap.affine_offset(15, out), amap.affine(15)[0])


def test_the_measured_loop_takes_the_dense_route_and_matches_cvxpy(ns_fields: dict) -> None:
    """In the pipeline's measured loop without learning (map re-anchored every update, the
    applied inputs predicted between updates), every update after the first takes the
    precomputed dense route, and its inputs equal those of the cvxpy QP (CLARABEL) of the same
    loop to 5e-5 (inputs in [-0.1, 0.1]; CLARABEL's interior-point tolerance, fed back through
    50 updates, measured 8.5e-6; a stale offset in the dense route gave errors of 0.1)."""
    case = get_case("ns")
    plans = {}
    for solver in ("dense", "CLARABEL"):
        settings = paper_smpc("ns", {"chance": {"enabled": False}, "n_true": 1,
                                     "qp_solver": solver})
        setup = build_setup(case, ns_fields, settings)
        model = measurement_model(case, ns_fields, settings, setup, model_error_std=0.0,
                                  learning=False)
        nu = case.parameter.from_standard(np.array([0.3]))
        loop = run_batch(case, setup, model, nu, np.array([0]), 2, ns_fields).loops[0]
        plans[solver] = loop.inputs
        if solver == "dense":
            assert loop.routes[0] in ("dense_rebuilt", "dense")
            assert set(loop.routes[1:]) == {"dense"}, set(loop.routes)
        else:
            assert set(loop.routes) == {"cvxpy"}
    np.testing.assert_allclose(plans["dense"], plans["CLARABEL"], atol=5e-5, rtol=0)
