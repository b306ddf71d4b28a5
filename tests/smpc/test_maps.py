"""One-step maps and moment maps: closed forms, the shift identity, exact gradients."""

from __future__ import annotations

import numpy as np
import pytest
from paper_sections import paper_smpc

from pinnpce import pce
from pinnpce.pdes import get_case
from pinnpce.smpc.control.problem import TrackingCost
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.prediction.amplitude_map import AmplitudeODEMap, TaylorGreenAmplitudeMap
from pinnpce.smpc.prediction.moments import PCEMoments, SampleMoments
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap
from pinnpce.solvers.closed_forms import amplitude_trajectory
from pinnpce.solvers.spectral1d import SpectralSolver1D


def test_pce_moments_match_projection_and_adjoint_is_transpose() -> None:
    rule = pce.gauss_rule(["legendre"], n=5)
    basis = pce.total_degree(["legendre"], order=3)
    rng = np.random.default_rng(0)
    z = rng.standard_normal((5, 7))
    mom = PCEMoments(rule.nodes, rule.weights, basis.multi_indices, ["legendre"])
    pc = pce.project(z, rule, basis)
    np.testing.assert_allclose(mom.mean(z), pc.mean(), atol=1e-13)
    dev = mom.deviations(z)
    np.testing.assert_allclose(dev.T @ dev, pc.cov(), atol=1e-12)  # eq. smpc_cov_dyn
    g = rng.standard_normal(dev.shape)
    assert np.isclose(np.sum(g * dev), np.sum(mom.deviations_adjoint(g) * z))
    gm = rng.standard_normal(7)
    assert np.isclose(gm @ mom.mean(z), np.sum(mom.mean_adjoint(gm) * z))
    sm = SampleMoments(5)
    np.testing.assert_allclose(sm.deviations(z).T @ sm.deviations(z), np.cov(z.T, bias=True),
                               atol=1e-12)


def test_amplitude_map_matches_closed_form_and_gradient() -> None:
    nu = np.array([0.008, 0.01, 0.012])
    dt = 0.1
    t = np.arange(31) * dt
    unc = np.exp(-2 * nu[:, None] * t[None])
    amap = TaylorGreenAmplitudeMap(unc, nu, dt)
    rng = np.random.default_rng(1)
    v1 = rng.uniform(-0.1, 0.1, (4, 1))
    amap.advance(v1)
    v2 = rng.uniform(-0.1, 0.1, (40, 1))  # runs past the end of the stored grid
    pred = amap.predict(v2)[:, :, 0]
    exact = amplitude_trajectory(np.ones(3), nu, np.concatenate([v1[:, 0], v2[:, 0]]), dt)
    np.testing.assert_allclose(pred, exact[:, 5:].T, rtol=1e-12)
    g = rng.standard_normal(pred.shape)[:, :, None]
    grad = amap.vjp(v2, g)
    e = np.zeros_like(v2)
    e[7] = 1e-6
    fd = (np.sum(g * amap.predict(v2 + e)) - np.sum(g * amap.predict(v2 - e))) / 2e-6
    assert np.isclose(grad[7, 0], fd, rtol=1e-7)


def test_amplitude_ode_map_reanchors_and_resets() -> None:
    """The discretized amplitude map: from node states A0 the exact controlled trajectory; after
    set_current(a) the prediction restarts from a (forced response 0); reset() undoes it."""
    nu = np.array([0.008, 0.01, 0.012])
    dt = 0.1
    a0 = np.array([1.0, 0.9, 1.1])
    amap = AmplitudeODEMap(a0, nu, dt, n_times=11)
    rng = np.random.default_rng(2)
    v1, v2 = rng.uniform(-0.1, 0.1, (3, 1)), rng.uniform(-0.1, 0.1, (15, 1))  # past n_times
    amap.advance(v1)
    exact = amplitude_trajectory(a0, nu, np.concatenate([v1[:, 0], v2[:, 0]]), dt)
    np.testing.assert_allclose(amap.predict(v2)[:, :, 0], exact[:, 4:].T, rtol=1e-12)
    now = np.array([0.8, 0.7, 0.75])
    amap.set_current(now[:, None])
    np.testing.assert_allclose(amap.current()[:, 0], now, rtol=1e-15)
    restart = amplitude_trajectory(now, nu, v2[:, 0], dt)
    np.testing.assert_allclose(amap.predict(v2)[:, :, 0], restart[:, 1:].T, rtol=1e-12)
    with pytest.raises(ValueError, match="states must be"):
        amap.set_current(np.ones((2, 1)))
    amap.reset()
    np.testing.assert_allclose(amap.predict(v1)[:, :, 0],
                               amplitude_trajectory(a0, nu, v1[:, 0], dt)[:, 1:].T, rtol=1e-12)


def test_shift_map_is_the_controlled_solution() -> None:
    """u = s + ũ(x − X) (docs/ARCHITECTURE.md, "Controls") against the spectral solver run
    with the input.

    At nx = 128 the resolved solver obeys the identity to round-off (at nx = 64 the
    2/3 dealiasing of unresolved modes leaves ~1e-5).
    """
    case = get_case("burgers")
    nx, dt = 128, 0.02
    x = np.arange(nx) * case.lengths[0] / nx
    nu = np.array([0.008, 0.012])
    u0 = np.array([case.initial_condition(x, nu=n)["u"] for n in nu])
    solver = SpectralSolver1D(case, nx, dt / 8)
    t = np.arange(41) * dt
    unc = solver.solve(u0, nu, t)
    rng = np.random.default_rng(2)
    inputs = rng.uniform(-1, 1, 40)
    forced = [u0]
    u = u0
    for a in inputs:
        u = solver.step(u, nu, forcing=a, n_steps=8)
        forced.append(u)
    smap = GalileanShiftMap(unc, case.lengths[0], case.galilean_speed, dt)
    smap.advance(inputs[:10, None])
    pred = smap.predict(inputs[10:, None])
    np.testing.assert_allclose(pred, np.asarray(forced)[11:], atol=1e-9)


def test_shift_map_gradients_and_fast_objective_are_exact(burgers_fields: dict) -> None:
    setup = build_setup(get_case("burgers"), burgers_fields, paper_smpc("burgers", {"horizon": 30}))
    ctrl = setup.controller
    assert ctrl.fast_path
    smap = setup.predictor.map
    smap.advance(np.full((7, 1), 0.3))
    rng = np.random.default_rng(3)
    theta = rng.uniform(-1, 1, 30)
    ref = setup.reference(8 + np.arange(30))
    fast = ctrl.objective(theta, ref, 30)
    ctrl.fast_path = False
    slow = ctrl.objective(theta, ref, 30)
    assert np.isclose(fast[0], slow[0], rtol=1e-11)
    np.testing.assert_allclose(fast[1], slow[1], rtol=1e-8, atol=1e-9)
    e = np.zeros(30)
    e[11] = 1e-6
    fd = (ctrl.objective(theta + e, ref, 30)[0] - ctrl.objective(theta - e, ref, 30)[0]) / 2e-6
    assert np.isclose(slow[1][11], fd, rtol=1e-6)
    rows = np.zeros((2, smap.n_state))
    rows[0, 3] = rows[1, 20] = 1.0
    jac = smap.rows_jacobian(theta[:, None], rows)
    plus = smap.predict((theta + e)[:, None]) @ rows.T
    minus = smap.predict((theta - e)[:, None]) @ rows.T
    np.testing.assert_allclose(jac[..., 11], (plus - minus) / 2e-6, rtol=1e-5, atol=1e-8)


def test_tracking_cost_gradient() -> None:
    rng = np.random.default_rng(4)
    cost = TrackingCost(np.array([1.0, 2.0]), np.array([0.5]), variance_weight=1.2,
                        terminal_factor=3.0)
    mean, dev, ref, v = (rng.standard_normal(s) for s in ((4, 2), (4, 3, 2), (4, 2), (4, 1)))
    value, g_mean, _, _ = cost.evaluate(mean, dev, ref, v)
    e = np.zeros_like(mean)
    e[3, 1] = 1e-6
    fd = (cost.evaluate(mean + e, dev, ref, v)[0] - cost.evaluate(mean - e, dev, ref, v)[0]) / 2e-6
    assert np.isclose(g_mean[3, 1], fd, rtol=1e-7)
    parts = cost.parts(mean, dev, ref, v)
    assert np.isclose(sum(parts.values()), value)


@pytest.mark.parametrize("bad", [np.zeros((3, 2)), np.zeros(3)])
def test_amplitude_map_rejects_bad_input_shape(bad: np.ndarray) -> None:
    amap = TaylorGreenAmplitudeMap(np.ones((2, 5)), np.array([0.01, 0.01]), 0.1)
    with pytest.raises(ValueError, match="v must be"):
        amap.predict(bad)



def test_discretized_map_matches_shift_map_and_has_exact_gradient(kdv_fields: dict) -> None:
    """The PDE stepped at the nodes with a uniform actuator equals the shift identity."""
    case = get_case("kdv")
    shift = build_setup(case, kdv_fields, paper_smpc("kdv", {"horizon": 10}))
    stepped = build_setup(case, kdv_fields, paper_smpc("kdv", {"horizon": 10, "map": "discretized",
                                             "map_substeps": 4}))
    rng = np.random.default_rng(5)
    v = rng.uniform(-1, 1, (10, 1))
    a = shift.predictor.map.predict(v)
    b = stepped.predictor.map.predict(v)
    assert np.max(np.abs(a - b)) < 1e-6 * np.max(np.abs(a))
    ctrl = stepped.controller
    assert ctrl.fast_path
    ref = stepped.reference(1 + np.arange(10))
    fused = ctrl.objective(v[:, 0], ref, 10)
    ctrl.fast_path = False
    generic = ctrl.objective(v[:, 0], ref, 10)
    assert np.isclose(fused[0], generic[0], rtol=1e-12)
    np.testing.assert_allclose(fused[1], generic[1], rtol=1e-9, atol=1e-10)
    e = np.zeros(10)
    e[4] = 1e-6
    fd = (ctrl.objective(v[:, 0] + e, ref, 10)[0] - ctrl.objective(v[:, 0] - e, ref, 10)[0]) / 2e-6
    assert np.isclose(generic[1][4], fd, rtol=1e-6)


def test_actuator_shapes() -> None:
    from pinnpce.pdes.base import periodic_actuator_shapes as actuator_shapes

    x = np.arange(32) * 4.0 / 32
    fourier = actuator_shapes("fourier", 4, x, 4.0)
    np.testing.assert_allclose(fourier[2], np.sin(2 * np.pi * x / 4.0))
    bumps = actuator_shapes("bumps", 4, x, 4.0)
    assert bumps.shape == (4, 32) and np.allclose(bumps.max(axis=1), 1.0, atol=0.05)
    with pytest.raises(ValueError, match="actuators.kind"):
        actuator_shapes("spline", 4, x, 4.0)
    burgers = get_case("burgers")  # the case's ActuatorShapes on its own period L = 4
    np.testing.assert_array_equal(burgers.actuator_shapes("fourier", 4, x), fourier)


def test_violation_rate_definitions() -> None:
    from pinnpce.smpc.experiments.metrics import (
        amplitude_rmse,
        integrated_expected_error,
        violation_rates,
    )

    rows, bounds = np.array([[1.0, 0.0]]), np.array([1.0])
    samples = np.zeros((3, 4, 2))  # (K, B, n)
    samples[1, :2, 0] = 2.0  # step 2: half the draws violate
    samples[2, 0, 0] = 2.0  # step 3: one draw
    rates = violation_rates(rows, bounds, samples)
    assert rates == {"max_step": 0.5, "pooled": 3 / 12, "any": 0.5}
    assert amplitude_rmse(np.array([1.0, 2.0]), np.array([1.0, 0.0])) == pytest.approx(np.sqrt(2))
    total, per_time = integrated_expected_error(np.array([[1.0, 3.0], [0.0, 0.0]]),
                                                np.array([0.5, 0.5]), np.array([1.0, 0.0]), 0.1)
    np.testing.assert_allclose(per_time, [2.0, 0.0])
    assert total == pytest.approx(0.2)
