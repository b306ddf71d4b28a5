"""The fast SMPC update of the discretized map: exact tangents/adjoints, Gauss–Newton optimum."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
from paper_sections import paper_smpc
from update_loops import closed_loop_run_cost

from pinnpce.pdes import get_case
from pinnpce.smpc.control.gauss_newton import LinearPartHessian, TrackingResiduals
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.settings import ActuatorSettings
from pinnpce.smpc.loops.loop import run_loop


def _setup(fields: dict, name: str, actuators: dict | None = None,
           **smpc: object):  # noqa: ANN202
    base = {"horizon": 8, "chance": {"enabled": False}, "n_true": 2}
    act = {"kind": "fourier", "count": 5, **(actuators or {})}
    return build_setup(get_case(name), fields, paper_smpc(name, {**base, **smpc}),
                       actuators=ActuatorSettings(act["kind"], int(act["count"]), None))


def _autograd_jacobian(step_map, v: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """∂z/∂v (N, S, n, N, m) by torch autograd through the map's torch rollout."""
    def states(a: torch.Tensor) -> torch.Tensor:
        return torch.fft.irfft(step_map._rollout(a), n=step_map.n_state, dim=-1)

    return torch.autograd.functional.jacobian(states, torch.from_numpy(v), vectorize=True,
                                              strategy="forward-mode").numpy()


@pytest.mark.parametrize(("name", "scheme", "substeps"),
                         [("burgers", "ifrk4", 2), ("kdv", "ifrk4", 1), ("kdv", "euler", 3)])
def test_tangent_and_adjoint_equal_autograd(name: str, scheme: str, substeps: int,
                                            burgers_fields: dict, kdv_fields: dict) -> None:
    """JVP and VJP of the numpy rollout equal autograd's Jacobian (float64, 1e-10 relative)."""
    fields = burgers_fields if name == "burgers" else kdv_fields
    setup = _setup(fields, name, map_scheme=scheme, map_substeps=substeps)
    step_map = setup.predictor.map
    rng = np.random.default_rng(3)
    step_map.advance(0.3 * rng.standard_normal((2, step_map.n_inputs)))  # a nonzero state
    v = 0.3 * rng.standard_normal((8, step_map.n_inputs))
    lin = step_map.linearize(v)
    jac = _autograd_jacobian(step_map, v)
    scale = np.abs(jac).max()
    z = step_map.predict(v)
    np.testing.assert_allclose(lin.states, z, rtol=0, atol=1e-12 * np.abs(z).max())
    dv = rng.standard_normal((3, *v.shape))
    np.testing.assert_allclose(lin.jvp(dv), np.einsum("ijnkm,dkm->dijn", jac, dv),
                               rtol=0, atol=1e-10 * scale)
    g = rng.standard_normal(lin.states.shape)
    np.testing.assert_allclose(lin.vjp(g), np.einsum("ijnkm,ijn->km", jac, g),
                               rtol=0, atol=1e-10 * scale * np.abs(g).sum())


def test_rows_jacobian_is_the_autograd_jacobian_of_the_rows(kdv_fields: dict) -> None:
    """The discretized map's rows_jacobian (one batched tangent rollout) equals autograd's
    Jacobian of C z (1e-10 relative): the chance-constrained SLSQP's constraint Jacobian."""
    setup = _setup(kdv_fields, "kdv")
    step_map = setup.predictor.map
    rng = np.random.default_rng(5)
    step_map.advance(0.3 * rng.standard_normal((2, step_map.n_inputs)))
    v = 0.3 * rng.standard_normal((6, step_map.n_inputs))
    rows = np.zeros((2, step_map.n_state))
    rows[0, 3], rows[1, 40] = 1.0, -1.0
    jac = _autograd_jacobian(step_map, v)  # (N, S, n, N, m)
    expected = np.einsum("ijnkm,qn->ijqkm", jac, rows).reshape(*jac.shape[:2], 2, -1)
    np.testing.assert_allclose(step_map.rows_jacobian(v, rows), expected, rtol=0,
                               atol=1e-10 * np.abs(jac).max())


def test_gauss_newton_gradient_and_product_equal_autograd(kdv_fields: dict) -> None:
    """∇J equals the torch-autograd gradient, and H d = (2 Jᵀ W J + 2R) d with autograd's J."""
    setup = _setup(kdv_fields, "kdv")
    step_map, moments = setup.predictor.map, setup.predictor.moments
    cost = setup.controller.cost
    rng = np.random.default_rng(4)
    v = 0.2 * rng.standard_normal((8, step_map.n_inputs))
    reference = setup.reference(1 + np.arange(8))
    residuals = TrackingResiduals(step_map, moments, cost, reference)
    point = residuals.point(v)
    value_t, grad_t = step_map.tracking_objective(v, reference, cost, moments)
    assert np.isclose(point.value, value_t, rtol=1e-12)
    np.testing.assert_allclose(residuals.gradient(point), grad_t, rtol=0,
                               atol=1e-10 * np.abs(grad_t).max())
    jac = _autograd_jacobian(step_map, v).reshape(8, step_map.n_members, -1, v.size)
    proj = np.asarray(moments.projection)
    zero = int(moments.basis.zero_index)
    d = np.full(proj.shape[0], cost.variance_weight)
    d[zero] = 1.0
    jc = np.einsum("aj,ijnl->ianl", np.sqrt(d)[:, None] * proj, jac).reshape(-1, v.size)
    q = np.broadcast_to(cost.state_weight, (step_map.n_state,))
    w = np.repeat(np.tile(q, proj.shape[0])[None], 8, axis=0).reshape(-1)
    hess = 2.0 * jc.T @ (w[:, None] * jc) + 2.0 * np.diag(np.tile(cost.input_weight, 8))
    dv = rng.standard_normal(v.shape)
    np.testing.assert_allclose(residuals.gauss_newton_product(point, dv).reshape(-1),
                               hess @ dv.reshape(-1), rtol=0, atol=1e-10 * np.abs(hess).max())


@pytest.mark.parametrize("kind", ["fourier", "bumps"])
def test_linear_part_hessian_is_the_gauss_newton_hessian_without_flux(kind: str,
                                                                    kdv_fields: dict) -> None:
    """With the flux term switched off the map is linear: H_lin is then its exact Gauss–Newton
    Hessian, and every shorter horizon's H_lin is the leading block in steps-to-go order."""
    setup = _setup(kdv_fields, "kdv", actuators={"kind": kind, "count": 4}, horizon=7)
    step_map, moments, cost = setup.predictor.map, setup.predictor.moments, setup.controller.cost
    linear = LinearPartHessian(step_map.linear_step())
    h_lin = linear.hessian(7, cost, moments)
    step_map._np["flux"] = 0.0 * step_map._np["flux"]
    step_map._np.update(__import__("pinnpce.smpc.prediction.discretized_map", fromlist=["x"])
                        ._stage_transforms(step_map._np, step_map.n_state))
    residuals = TrackingResiduals(step_map, moments, cost, setup.reference(1 + np.arange(7)))
    point = residuals.point(np.zeros((7, step_map.n_inputs)))
    eye = np.eye(7 * step_map.n_inputs)
    exact = np.stack([residuals.gauss_newton_product(point, e.reshape(7, -1)).reshape(-1)
                      for e in eye], axis=1)
    np.testing.assert_allclose(h_lin, exact, rtol=0, atol=1e-10 * np.abs(exact).max())
    short = linear.hessian(4, cost, moments)
    fresh = _setup(kdv_fields, "kdv", actuators={"kind": kind, "count": 4}, horizon=4)
    direct = LinearPartHessian(fresh.predictor.map.linear_step()).hessian(4, cost, moments)
    np.testing.assert_allclose(short, direct, rtol=0, atol=1e-12 * np.abs(direct).max())
    x = np.random.default_rng(5).standard_normal(4 * step_map.n_inputs)
    np.testing.assert_allclose(linear.preconditioner(4, cost, moments)(direct @ x), x,
                               rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize(("bounds", "moves"), [(None, None), ([-0.4, 0.4], None), (None, 3)])
def test_gauss_newton_reaches_the_lbfgsb_optimum(bounds: list | None, moves: int | None,
                                                 kdv_fields: dict) -> None:
    """From a cold start, Gauss–Newton iterated to convergence matches L-BFGS-B's cost to 1e-6
    (relative), with bounds active or not and with move blocking; the plans agree to 1e-3 of
    their size."""
    out = {}
    for optimizer in ("lbfgsb", "gauss_newton"):
        setup = _setup(kdv_fields, "kdv", input_bounds=bounds, optimizer=optimizer,
                       control_moves=moves, tol=1e-15, max_iter=5000, gn_max_iter=30,
                       gn_cg_iter=60, gn_tol=1e-14)
        out[optimizer] = setup.controller.solve(setup.reference(1 + np.arange(8)), None)
    lb, gn = out["lbfgsb"], out["gauss_newton"]
    assert gn.status != "fallback" and lb.status != "fallback"
    assert gn.cost <= lb.cost * (1 + 1e-6)
    assert abs(gn.cost - lb.cost) <= 1e-6 * lb.cost
    np.testing.assert_allclose(gn.v, lb.v, rtol=0, atol=1e-3 * np.abs(lb.v).max())
    if bounds is not None:
        assert np.isclose(np.abs(gn.v).max(), 0.4)  # some bound is active


def test_gauss_newton_closed_loop_matches_lbfgsb(kdv_fields: dict) -> None:
    """Real-time-iteration settings (a few CG products per update) in the closed loop: the
    whole-run cost is within 0.5 % of the L-BFGS-B closed loop's."""
    costs = {}
    for optimizer in ("lbfgsb", "gauss_newton"):
        setup = _setup(kdv_fields, "kdv", optimizer=optimizer, n_steps=20, update_every=4)
        costs[optimizer], statuses = closed_loop_run_cost(setup, 20, 4)
        assert "fallback" not in statuses
    assert abs(costs["gauss_newton"] / costs["lbfgsb"] - 1.0) < 5e-3


def test_optimizer_key_is_checked(kdv_fields: dict) -> None:
    with pytest.raises(ValueError, match="smpc.optimizer"):
        _setup(kdv_fields, "kdv", optimizer="newtonian")
    assert _setup(kdv_fields, "kdv").controller.optimizer == "gauss_newton"  # auto
    uniform = _setup(kdv_fields, "kdv", actuators={"kind": "uniform"})
    assert uniform.controller.optimizer == "newton"  # auto: the shift map
    with pytest.raises(ValueError, match="smpc.optimizer: 'gauss_newton' needs the discretized"):
        _setup(kdv_fields, "kdv", optimizer="gauss_newton", actuators={"kind": "uniform"})


@pytest.mark.parametrize("optimizer", ["gauss_newton", "box_sqp"])
def test_discretized_update_recovers_from_a_blown_up_warm_plan(kdv_fields: dict,
                                                               optimizer: str) -> None:
    """A warm plan whose prediction is not finite: the update (Gauss–Newton, or the box SQP)
    restarts from v = 0 and returns a finite plan at a finite cost (no NaN reaches the
    loop)."""
    setup = _setup(kdv_fields, "kdv", optimizer=optimizer)
    warm = np.full((8, setup.controller.m), 1e4)
    with np.errstate(all="ignore"):
        assert not np.isfinite(setup.predictor.predict(warm).mean).all()
    result = setup.controller.solve(setup.reference(1 + np.arange(8)), warm)
    assert result.status != "fallback" and np.isfinite(result.cost)
    assert np.all(np.isfinite(result.v)) and np.abs(result.v).max() < 10


def test_receding_horizon_reuse_is_exact(kdv_fields: dict, monkeypatch: pytest.MonkeyPatch
                                         ) -> None:
    """The shifted warm plan's rollout reuses the previous update's steps (counted), and the
    closed loop is bitwise the same as with every rollout stepped afresh."""
    from pinnpce.smpc.prediction.discretized_map import LinearizedRollout

    def closed_loop() -> tuple[np.ndarray, list[int]]:
        setup = _setup(kdv_fields, "kdv", optimizer="gauss_newton", n_steps=16, update_every=4)
        reused: list[int] = []
        original = setup.predictor.map.linearize

        def counting(v: np.ndarray) -> LinearizedRollout:
            lin = original(v)
            reused.append(lin.reused_steps)
            return lin

        setup.predictor.map.linearize = counting
        result = run_loop(replace(setup.loop_problem(), n_steps=16, update_every=4),
                          setup.make_plant(np.array([1.0])))
        return result.inputs, reused

    inputs, reused = closed_loop()
    assert max(reused) == 4  # horizon 8, shifted by 4: the first 4 steps come from before
    monkeypatch.setattr(LinearizedRollout, "_reuse", lambda self, previous, state: 0)
    fresh, none = closed_loop()
    assert max(none) == 0
    np.testing.assert_array_equal(inputs, fresh)


class _Reaction:
    """u_t = ν u_xx + u − u³ + Σ v_k b_k on [0, 1): a SpectralModel with a reaction term
    (𝓜 = 1, g(u) = u − u³, a name no real case would take)."""

    name = "reaction_case_for_tests"
    lengths = (1.0,)

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        return -nu * k**2 + 0j

    def nonlinear_multiplier(self, k: np.ndarray, k_odd: np.ndarray) -> np.ndarray:
        return np.ones_like(k) + 0j

    def nonlinearity(self, u):  # noqa: ANN001, ANN201 - numpy or torch
        return u - u**3

    def nonlinearity_derivative(self, u):  # noqa: ANN001, ANN201
        return 1.0 - 3.0 * u**2


def test_tangent_and_adjoint_of_a_reaction_nonlinearity_equal_autograd() -> None:
    """The rollout's exact derivatives use the case's g'(u), not the Burgers flux's 2u."""
    from pinnpce.pdes.base import periodic_actuator_shapes
    from pinnpce.smpc.prediction.discretized_map import SpectralStepMap

    x = np.arange(16) / 16
    rng = np.random.default_rng(6)
    initial = 0.5 * np.sin(2 * np.pi * x)[None] + 0.1 * rng.standard_normal((3, 16))
    step_map = SpectralStepMap(_Reaction(), initial, np.array([1e-3, 2e-3, 3e-3]),
                               periodic_actuator_shapes("fourier", 3, x, 1.0), 0.05, 2)
    v = 0.3 * rng.standard_normal((6, 3))
    lin = step_map.linearize(v)
    jac = _autograd_jacobian(step_map, v)
    scale = np.abs(jac).max()
    np.testing.assert_allclose(lin.states, step_map.predict(v), rtol=0, atol=1e-12)
    dv = rng.standard_normal((2, *v.shape))
    np.testing.assert_allclose(lin.jvp(dv), np.einsum("ijnkm,dkm->dijn", jac, dv),
                               rtol=0, atol=1e-10 * scale)
    g = rng.standard_normal(lin.states.shape)
    np.testing.assert_allclose(lin.vjp(g), np.einsum("ijnkm,ijn->km", jac, g),
                               rtol=0, atol=1e-10 * scale * np.abs(g).sum())


@pytest.mark.parametrize(("name", "nx", "substeps"),
                         [("allen_cahn", 256, 1), ("burgers", 256, 2), ("kdv", 64, 1)])
def test_split_spectrum_rollouts_are_bitwise_the_full_spectrum_ones(
        name: str, nx: int, substeps: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The tangent and adjoint rollouts of a large batch (the dealiased modes through the
    flux stages, those above the 2/3 cut by the linear part alone, only the non-zero
    cotangents injected) give bitwise the full-spectrum rollouts of the same batch: FFT
    transforms (nx 256) and matrix transforms (nx 64), unit (Allen–Cahn) and complex
    (Burgers, KdV) flux factors; narrow bump actuators, so the modes above the cut carry
    forcing."""
    from pinnpce.pdes.base import periodic_actuator_shapes
    from pinnpce.smpc.prediction import discretized_map

    case = get_case(name)
    length = float(case.lengths[0])
    x = np.arange(nx) * length / nx
    init = np.array([0.5 * np.sin(2 * np.pi * x / length + j) for j in range(5)])
    nu = case.parameter.from_standard(np.linspace(-0.9, 0.9, 5))
    step_map = discretized_map.SpectralStepMap(
        case, init, nu, periodic_actuator_shapes("bumps", 5, x, length, width=1.5 * x[1]),
        dt=0.005 if name == "kdv" else 0.02, substeps=substeps)
    rng = np.random.default_rng(7)
    n_steps = 6
    lin = step_map.linearize(0.3 * rng.standard_normal((n_steps, 5)))
    directions = np.eye(n_steps * 5).reshape(-1, n_steps, 5)  # step-major: causal batches
    cot = np.zeros((n_steps, 1 + n_steps, 5, nx))  # the SQP's: the cost, then one row a step
    cot[:, 0] = rng.standard_normal((n_steps, 5, nx))
    for i in range(n_steps):
        cot[i, n_steps - i] = rng.standard_normal((5, nx))
    out = {}
    for label, min_rows in (("split", 0), ("full", 10**9)):
        monkeypatch.setattr(discretized_map, "SPLIT_MIN_ROWS", min_rows)
        out[label] = (lin.jvp(directions), lin.vjp(cot), lin.vjp(cot[:, 0]))
    for split, full in zip(out["split"], out["full"], strict=True):
        assert np.array_equal(split, full)
    assert lin._npd["n_low"] == int(np.ceil(nx / 3))
