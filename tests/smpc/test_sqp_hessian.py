"""The SQP's QP Hessian on the discretized map: the Galerkin linearisation about the state.

The Galerkin Hessian of :func:`pinnpce.smpc.control.gauss_newton.galerkin_linear_hessian`
must (a) reduce to the linear part's exact Hessian when the nonlinearity is off (to the
IF-RK4 forcing quadrature against exact integration, 1e-6 of the largest entry), (b) be
closer to the exact Gauss–Newton Hessian of Allen–Cahn than the linear part's, and (c)
give the same SQP solution (the same KKT point: exact ∇J and row Jacobians) in fewer
iterations than the linear part's on an Allen–Cahn constrained update.
"""

from __future__ import annotations

import numpy as np
import pytest
from paper_sections import paper_smpc

import pinnpce.smpc.control.gradient_controller as gradient_controller
from pinnpce.pdes import get_case
from pinnpce.smpc.control.gauss_newton import (
    LinearPartHessian,
    TrackingResiduals,
    galerkin_linear_hessian,
)
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.settings import ActuatorSettings


def _setup(fields: dict, name: str, horizon: int, constrained: bool = False,
           **smpc: object):  # noqa: ANN202
    chance = {"enabled": True, "upper": 0.3} if constrained else {"enabled": False}
    settings = paper_smpc(name, {"horizon": horizon, "chance": chance, "n_true": 2, **smpc})
    return build_setup(get_case(name), fields, settings, with_constraints=constrained,
                       actuators=ActuatorSettings("fourier", 5, None))


def _galerkin(setup, derivative: np.ndarray, n_steps: int, max_mode: int) -> np.ndarray:  # noqa: ANN001
    step = setup.predictor.map.linear_step()
    shapes = np.fft.irfft(step.shapes_hat, n=step.n_state, axis=-1)
    return galerkin_linear_hessian(step.symbol, step.flux, derivative, shapes,
                                   step.h * step.substeps, n_steps, max_mode,
                                   setup.controller.cost, setup.predictor.moments)


def _exact_gauss_newton(setup, v: np.ndarray) -> np.ndarray:  # noqa: ANN001
    step_map = setup.predictor.map
    residuals = TrackingResiduals(step_map, setup.predictor.moments, setup.controller.cost,
                                  setup.reference(1 + np.arange(v.shape[0])))
    point = residuals.point(v)
    eye = np.eye(v.size)
    return np.stack([residuals.gauss_newton_product(point, e.reshape(v.shape)).reshape(-1)
                     for e in eye], axis=1), point


def test_galerkin_hessian_without_reaction_is_the_linear_part(allen_cahn_fields: dict) -> None:
    """g'(u) = 0: the Galerkin Hessian on all modes is the linear part's exact Hessian."""
    setup = _setup(allen_cahn_fields, "allen_cahn", 6)
    step_map = setup.predictor.map
    h_lin = LinearPartHessian(step_map.linear_step()).hessian(6, setup.controller.cost,
                                                               setup.predictor.moments)
    zero = np.zeros((step_map.n_members, step_map.n_state))
    h_gal = _galerkin(setup, zero, 6, step_map.n_state // 2 - 1)
    np.testing.assert_allclose(h_gal, h_lin, rtol=0, atol=1e-6 * np.abs(h_lin).max())


def test_galerkin_hessian_is_closer_to_the_exact_gauss_newton(allen_cahn_fields: dict) -> None:
    """About a rollout of Allen–Cahn (the reaction active), the Galerkin Hessian of its mean
    g'(u) is nearer the exact Gauss–Newton Hessian than the linear part's (Frobenius; measured
    6.4e-4 against 0.11)."""
    setup = _setup(allen_cahn_fields, "allen_cahn", 8)
    step_map = setup.predictor.map
    v = 0.3 * np.random.default_rng(2).standard_normal((8, step_map.n_inputs))
    exact, point = _exact_gauss_newton(setup, v)
    h_lin = LinearPartHessian(step_map.linear_step()).hessian(8, setup.controller.cost,
                                                               setup.predictor.moments)
    h_gal = _galerkin(setup, point.lin.mean_nonlinearity_derivative(), 8, 8)
    err_lin, err_gal = np.linalg.norm(h_lin - exact), np.linalg.norm(h_gal - exact)
    assert err_gal < 0.05 * err_lin, (err_gal, err_lin)


@pytest.mark.parametrize("horizon", [6, 12])
def test_galerkin_sqp_same_plan_in_fewer_iterations(allen_cahn_fields: dict, horizon: int,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """The constrained Allen–Cahn update with either Hessian: the same plan (cost to 1e-9
    relative, plan to 1e-5 of its size at tol 1e-12) and fewer SQP iterations (measured
    4 against 7 at horizon 6, 6 against 11 at 12)."""
    out = {}
    for kind in ("linear_part", "galerkin"):
        monkeypatch.setattr(gradient_controller, "SQP_DISCRETIZED_HESSIAN", kind)
        setup = _setup(allen_cahn_fields, "allen_cahn", horizon, constrained=True,
                       tol=1e-12, max_iter=300)
        ctrl = setup.controller
        out[kind] = ctrl.solve(setup.reference(1 + np.arange(ctrl.horizon_now())), None)
        assert out[kind].status == "optimal", out[kind].status
    ref, new = out["linear_part"], out["galerkin"]
    assert abs(new.cost - ref.cost) <= 1e-9 * abs(ref.cost)
    np.testing.assert_allclose(new.v, ref.v, rtol=0, atol=1e-5 * np.abs(ref.v).max())
    assert new.iterations < ref.iterations, (new.iterations, ref.iterations)
