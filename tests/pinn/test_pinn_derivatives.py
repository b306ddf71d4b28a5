"""Taylor-mode derivatives equal nested autograd (float64, 1e-12), also through backprop."""

from __future__ import annotations

import pytest
import torch

from pinnpce.pdes import CASES as PDE_CASES
from pinnpce.pdes import get_case
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.derivatives import (
    autograd_derivatives,
    parse_derivative,
    taylor_derivatives,
)
from pinnpce.pinn.training import make_network

CASES = [("burgers", "tanh"), ("kdv", "silu"), ("ns", "tanh"), ("kdv", "sin"), ("ns", "silu")]


def _points(case, n: int, seed: int) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    u = torch.rand(n, len(case.lengths) + 2, generator=gen, dtype=torch.float64)
    scale = torch.tensor([*case.lengths, case.T, 2.0], dtype=torch.float64)
    shift = torch.tensor([0.0] * len(case.lengths) + [0.0, -1.0], dtype=torch.float64)
    return u * scale + shift


def _model(case_name: str, activation: str, bc: str, ic: str = "hard"):
    case = get_case(case_name)
    torch.manual_seed(3)
    cfg = pinn_config_from_params(dict(
        hidden=(24, 16, 12), activation=activation, bc=bc, fourier_modes=5, ic=ic))
    return case, make_network(case, cfg).double()


@pytest.mark.parametrize("bc", ["fourier", "penalty"])
@pytest.mark.parametrize(("case_name", "activation"), CASES)
def test_taylor_equals_autograd(case_name, activation, bc, assert_taylor_matches_autograd):
    case, model = _model(case_name, activation, bc)
    assert_taylor_matches_autograd(model, case, _points(case, 64, seed=1))


@pytest.mark.parametrize("case_name", sorted(PDE_CASES))
def test_taylor_equals_autograd_for_every_case(case_name, assert_taylor_matches_autograd):
    """Every registered case (a module of pinnpce/pdes or of a package named in
    PINNPCE_CASE_PACKAGES): the derivatives its residual reads, soft IC (the hard IC needs an
    exactly periodic Fourier series of u0, which not every case has)."""
    case, model = _model(case_name, "tanh", "fourier", ic="soft")
    assert_taylor_matches_autograd(model, case, _points(case, 64, seed=1))


def test_parameter_gradients_agree():
    """The training gradient dJ/dθ through Taylor mode equals the one through autograd."""
    case, model = _model("kdv", "silu", "fourier")
    x = _points(case, 48, seed=2)
    nu = case.parameter.from_standard(x[:, -1])
    grads = []
    for method in (taylor_derivatives, autograd_derivatives):
        model.zero_grad()
        d = method(model, x, case.derivatives_needed, case.components, case.space_names)
        loss = sum(r.square().mean() for r in case.residual(d, nu))
        loss.backward()
        grads.append(torch.cat([p.grad.reshape(-1) for p in model.parameters()]))
    scale = float(grads[1].abs().max())
    assert float((grads[0] - grads[1]).abs().max()) <= 1e-12 * scale


def test_derivatives_against_closed_form_function():
    """A one-layer tanh network with known weights: u = w2 tanh(w1·x_feature + b) by hand."""
    case = get_case("burgers")
    cfg = pinn_config_from_params(dict(
        hidden=(1,), activation="tanh", bc="penalty", scale_outputs=False, ic="soft"))
    model = make_network(case, cfg).double()
    with torch.no_grad():
        for layer in model.layers:
            layer.weight.zero_()
            layer.bias.zero_()
        model.layers[0].weight[0, 0] = 0.7  # on the normalised x feature 2x/L - 1
        model.layers[0].bias[0] = 0.1
        model.layers[1].weight[0, 0] = 1.3
    x = torch.tensor([[0.3, 1.0, 0.2], [2.5, 4.0, -0.5]], dtype=torch.float64)
    out = taylor_derivatives(model, x, ("u", "u_x", "u_xx", "u_t"), case.components,
                             case.space_names)
    c = 0.7 * 2.0 / case.L
    a = c * x[:, 0] - 0.7 + 0.1
    th = torch.tanh(a)
    torch.testing.assert_close(out["u"], 1.3 * th, rtol=0, atol=1e-15)
    torch.testing.assert_close(out["u_x"], 1.3 * c * (1 - th**2), rtol=0, atol=1e-15)
    torch.testing.assert_close(out["u_xx"], 1.3 * c**2 * (-2 * th * (1 - th**2)), rtol=0,
                               atol=1e-15)
    torch.testing.assert_close(out["u_t"], torch.zeros(2, dtype=torch.float64), rtol=0, atol=0)


def test_parse_and_refusals():
    assert parse_derivative("u_xx", ("u",), ("x",)) == (0, (0, 0))
    assert parse_derivative("p_y", ("u", "v", "p"), ("x", "y")) == (2, (1,))
    assert parse_derivative("v_t", ("u", "v", "p"), ("x", "y")) == (1, (2,))
    with pytest.raises(ValueError, match="unknown component 'w'"):
        parse_derivative("w_x", ("u",), ("x",))
    with pytest.raises(ValueError, match="variables must be among"):
        parse_derivative("u_z", ("u",), ("x",))
    case, model = _model("ns", "tanh", "fourier")
    x = _points(case, 4, seed=0)
    with pytest.raises(ValueError, match="mixed derivatives"):
        taylor_derivatives(model, x, ("u_xy",), case.components, case.space_names)
    with pytest.raises(ValueError, match="orders above 3"):
        taylor_derivatives(model, x, ("u_xxxx",), case.components, case.space_names)
    mixed = autograd_derivatives(model, x, ("u_xy",), case.components, case.space_names)
    assert mixed["u_xy"].shape == (4,)
