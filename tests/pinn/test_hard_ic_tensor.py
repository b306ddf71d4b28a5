"""Hard initial condition with M > 1 uncertain parameters: the tensor Chebyshev series in xi."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pinnpce.config import xi_space
from pinnpce.pdes import get_case
from pinnpce.pdes.base import parameter_values, uncertain_parameters
from pinnpce.pdes.navier_stokes import taylor_green_fields
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.initial import (
    MAX_IC_XI_NODES,
    ICFitError,
    evaluate_series,
    fit_initial_condition,
    series_tensors,
)
from pinnpce.pinn.network import NetworkConfig, ParametricMLP
from pinnpce.pinn.training import make_network

AMPLITUDE_RANGE = (0.9, 1.1)


@pytest.fixture(scope="module")
def ns_m2():  # noqa: ANN201
    return get_case("ns", amplitude_range=list(AMPLITUDE_RANGE))


def _ns_points(n: int, seed: int, t: float | None = None) -> torch.Tensor:
    """(n, 5) points [x, y, t, xi_1, xi_2] of the Navier-Stokes box, xi in [-1, 1]^2."""
    gen = torch.Generator().manual_seed(seed)
    pts = torch.rand(n, 5, generator=gen, dtype=torch.float64)
    pts = pts * torch.tensor([2 * np.pi, 2 * np.pi, 1.0, 2.0, 2.0], dtype=torch.float64)
    pts[:, 3:] -= 1.0
    if t is not None:
        pts[:, 2] = t
    return pts


def test_ns_m2_series_is_the_taylor_green_mode_at_every_amplitude(ns_m2) -> None:  # noqa: ANN001
    series = fit_initial_condition(ns_m2)
    assert series.fit_error <= 1e-13
    # w_0 does not depend on nu: one point on that axis; A_0 keeps the 24 Chebyshev points
    assert series.xi_points == (1, 24) and series.coef_re.shape[1:] == (2, 24)
    pts = _ns_points(300, seed=1)
    value, derivs = evaluate_series(series_tensors(series), pts, {0: 2, 1: 1})
    x, y, xi_a = (pts[:, k].numpy() for k in (0, 1, 4))
    amplitude = uncertain_parameters(ns_m2)[1].from_standard(xi_a)
    u, v, _ = taylor_green_fields(x, y, amplitude)
    np.testing.assert_allclose(value.numpy(), np.stack([u, v], axis=1), rtol=0, atol=1e-13)
    # u = -A cos x sin y, v = A sin x cos y: u_xx = -u, v_y = -A sin x sin y
    np.testing.assert_allclose(derivs[(0, 2)].numpy()[:, 0], -u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(derivs[(1, 1)].numpy()[:, 1], -amplitude * np.sin(x) * np.sin(y),
                               rtol=0, atol=1e-12)
    # the viscosity column does not enter
    moved = pts.clone()
    moved[:, 3] = -moved[:, 3]
    assert torch.equal(evaluate_series(series_tensors(series), moved, {})[0], value)


def test_burgers_m2_tensor_series_in_both_parameters() -> None:
    case = get_case("burgers", a_range=[1.9, 2.5])
    with pytest.raises(ICFitError, match=r"raise pinn.ic_xi_points \(now 24\)"):
        fit_initial_condition(case)  # 6e-9: the Cole-Hopf profile needs more points in nu
    series = fit_initial_condition(case, xi_points=40)
    assert series.xi_points == (40, 40) and series.fit_error <= 1e-13
    gen = np.random.default_rng(5)
    xi = gen.uniform(-1, 1, (6, 2))
    x = np.linspace(0.0, 4.0, 33)[:-1]
    for row in xi:
        pts = torch.from_numpy(np.column_stack([x, np.zeros_like(x), np.tile(row, (len(x), 1))]))
        got = evaluate_series(series_tensors(series), pts, {})[0].numpy()[:, 0]
        nu, further = parameter_values(uncertain_parameters(case), row)
        want = case.initial_condition(x, nu=nu, **further)["u"]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.max(np.abs(want)))


def test_tensor_series_refuses_a_node_count_over_the_budget(ns_m2) -> None:  # noqa: ANN001
    with pytest.raises(ICFitError, match=r"ic_xi_points = 65 gives 4225 Chebyshev nodes in M = "
                                         r"2 dimensions, above the budget of 4096"):
        fit_initial_condition(ns_m2, xi_points=65)
    assert xi_space.MAX_IC_XI_NODES == MAX_IC_XI_NODES  # the config-time check's copy


def test_hard_ic_network_with_two_xi_is_exact_at_t0_and_reloads(  # noqa: ANN201
        ns_m2, assert_taylor_matches_autograd):  # noqa: ANN001
    torch.manual_seed(2)
    cfg = pinn_config_from_params(dict(hidden=(16, 12), fourier_modes=2, ic="hard",
                                       pce_output=0))
    model = make_network(ns_m2, cfg).double()
    assert model.config.n_xi == 2 and model.config.ic_table_shape[1:] == (2, 24)
    pts = _ns_points(64, seed=3, t=0.0)
    out = model(pts).detach().numpy()
    amplitude = uncertain_parameters(ns_m2)[1].from_standard(pts[:, 4].numpy())
    u, v, _ = taylor_green_fields(pts[:, 0].numpy(), pts[:, 1].numpy(), amplitude)
    np.testing.assert_allclose(out[:, :2], np.stack([u, v], axis=1), rtol=0, atol=1e-13)
    inner = _ns_points(16, seed=4)
    assert_taylor_matches_autograd(model, ns_m2, inner)
    restored = ParametricMLP(NetworkConfig.from_dict(model.config.to_dict())).double()
    restored.load_state_dict(model.state_dict())
    assert torch.equal(restored(inner), model(inner))
