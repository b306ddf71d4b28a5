"""The Fourier embedding makes the network and all its derivatives exactly periodic."""

from __future__ import annotations

import math

import pytest
import torch

from pinnpce.pdes import get_case
from pinnpce.pinn.config import PinnConfigError, pinn_config_from_params
from pinnpce.pinn.derivatives import taylor_derivatives
from pinnpce.pinn.network import NetworkConfig, NetworkConfigError, ParametricMLP
from pinnpce.pinn.training import make_network


def _face_pairs(case, s: int, n: int = 32) -> tuple[torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(s)
    d = len(case.lengths)
    u = torch.rand(n, d + 2, generator=gen, dtype=torch.float64)
    low = u * torch.tensor([*case.lengths, case.T, 2.0], dtype=torch.float64)
    low[:, -1] -= 1.0
    low[:, s] = 0.0
    high = low.clone()
    high[:, s] = case.lengths[s]
    return low, high


@pytest.mark.parametrize(("case_name", "activation"),
                         [("burgers", "tanh"), ("kdv", "silu"), ("ns", "tanh")])
def test_fourier_embedding_is_exactly_periodic(case_name, activation):
    case = get_case(case_name)
    torch.manual_seed(0)
    model = make_network(case, pinn_config_from_params(dict(
        hidden=(32, 32), activation=activation, fourier_modes=6))).double()
    for s in range(len(case.lengths)):
        low, high = _face_pairs(case, s)
        with torch.no_grad():
            a = taylor_derivatives(model, low, case.derivatives_needed, case.components,
                                   case.space_names)
            b = taylor_derivatives(model, high, case.derivatives_needed, case.components,
                                   case.space_names)
        for name in case.derivatives_needed:
            scale = max(1.0, float(a[name].abs().max()))
            assert float((a[name] - b[name]).abs().max()) <= 1e-12 * scale, name
        # and far away: shift by two periods
        shifted = low.clone()
        shifted[:, s] += 2 * case.lengths[s]
        torch.testing.assert_close(model(shifted), model(low), rtol=0, atol=1e-12)


def test_penalty_mode_is_not_periodic():
    """Control: with raw x (the paper's penalty BC) a random network is not periodic."""
    case = get_case("burgers")
    torch.manual_seed(0)
    model = make_network(case, pinn_config_from_params(dict(
        hidden=(32, 32), bc="penalty"))).double()
    low, high = _face_pairs(case, 0)
    with torch.no_grad():
        assert float((model(low) - model(high)).abs().max()) > 1e-3


def test_features_and_normalisation():
    cfg = NetworkConfig(lengths=(4.0,), T=5.0, n_outputs=1, hidden=(8,), fourier_modes=3)
    model = ParametricMLP(cfg).double()
    assert cfg.n_features == 2 * 3 + 2
    x = torch.tensor([[1.0, 5.0, -1.0]], dtype=torch.float64)
    feats, derivs = model.embed_with_derivatives(x, {0: 2, 1: 1})
    k = torch.arange(1, 4, dtype=torch.float64)
    phase = 2 * math.pi * k / 4.0
    expected = torch.cat([torch.cos(phase), torch.sin(phase), torch.tensor([1.0, -1.0],
                                                                          dtype=torch.float64)])
    torch.testing.assert_close(feats[0], expected)
    torch.testing.assert_close(derivs[(0, 1)][0, :3], -phase * torch.sin(phase))
    torch.testing.assert_close(derivs[(0, 2)][0, 3:6], -(phase**2) * torch.sin(phase))
    assert float(derivs[(1, 1)][0, -2]) == pytest.approx(2.0 / 5.0)


def test_network_config_roundtrip_and_errors():
    cfg = NetworkConfig(lengths=(1.0, 2.0), T=1.0, n_outputs=3, hidden=(4, 4))
    assert NetworkConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(NetworkConfigError, match="pinn.activation"):
        NetworkConfig(lengths=(1.0,), T=1.0, n_outputs=1, activation="relu")
    with pytest.raises(NetworkConfigError, match="pinn.fourier_modes"):
        NetworkConfig(lengths=(1.0,), T=1.0, n_outputs=1, fourier_modes=0)
    with pytest.raises(NetworkConfigError, match="pinn.hidden"):
        NetworkConfig(lengths=(1.0,), T=1.0, n_outputs=1, hidden=())


def test_pinn_config_errors_name_the_key():
    with pytest.raises(PinnConfigError,
                       match=r"pinn\.hiden: unknown key \(did you mean 'hidden'\?\)"):
        pinn_config_from_params({"hiden": [3]})
    with pytest.raises(PinnConfigError, match="pinn.bc"):
        pinn_config_from_params({"bc": "dirichlet"})
    with pytest.raises(PinnConfigError, match="pinn.steps"):
        pinn_config_from_params({"steps": 0})
    with pytest.raises(PinnConfigError, match="pinn.node_fraction"):
        pinn_config_from_params({"node_fraction": 1.5})
    assert pinn_config_from_params({"hidden": [5, 6]}).hidden == (5, 6)
    assert pinn_config_from_params(None) == pinn_config_from_params({})
