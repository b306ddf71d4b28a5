"""The residual vector r of the LM phase: ‖r‖² is the training loss, ∂r/∂θ is its Jacobian."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from pinnpce.pdes import get_case
from pinnpce.pinn.collocation import build_pools
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.residual_rows import flat_parameters, residual_system
from pinnpce.pinn.training import _batch, _to_tensors, _weighted, loss_terms, make_network

NODES = np.polynomial.legendre.leggauss(3)[0]
SMALL = pinn_config_from_params(dict(
    hidden=(12, 10), fourier_modes=3, n_interior=60, n_ic=20, n_bc=20, batch_interior=48,
    batch_ic=16, batch_bc=12, lambda_pde=3.0, lambda_ic=2.0, lambda_bc=0.5))

SETTINGS = {
    "burgers plain": ("burgers", {}),
    "burgers causal": ("burgers", {"causal_bins": 4, "causal_eps": 50.0}),
    "burgers soft ic, penalty bc": ("burgers", {"ic": "soft", "bc": "penalty"}),
    "kdv causal": ("kdv", {"activation": "silu", "causal_bins": 3}),
    "kdv penalty": ("kdv", {"activation": "silu", "bc": "penalty", "ic": "soft"}),
    "ns pce_output": ("ns", {"pce_output": 2, "batch_interior": 30}),
    "ns pce_output soft ic": ("ns", {"pce_output": 1, "ic": "soft", "pce_balance": 2.0}),
}


def _setup(name: str, overrides: dict):
    case = get_case(name)
    cfg = dataclasses.replace(SMALL, **overrides)
    torch.manual_seed(0)
    model = make_network(case, cfg).double()
    pools = build_pools(case, NODES, cfg.n_interior, cfg.n_ic, cfg.n_bc, cfg.xi_sampling,
                        cfg.node_fraction, seed=0)
    batch = _batch(_to_tensors(pools, torch.device("cpu"), torch.float64), cfg,
                   torch.Generator().manual_seed(3))
    return case, cfg, model, batch


@pytest.mark.parametrize("label", list(SETTINGS))
def test_squared_norm_is_the_weighted_loss(label):
    case, cfg, model, batch = _setup(*SETTINGS[label])
    system = residual_system(model, case, cfg, batch)
    terms = loss_terms(model, case, cfg, **batch)
    expected = float(_weighted(terms, cfg).detach())
    assert float(system.residual.square().sum()) == pytest.approx(expected, rel=1e-12)
    for key, value in terms.items():
        assert system.terms[key] == pytest.approx(float(value.detach()), rel=1e-12,
                                                  abs=1e-30), key


@pytest.mark.parametrize("label", ["burgers causal", "kdv penalty", "ns pce_output soft ic"])
def test_jacobian_rows_equal_autograd(label):
    case, cfg, model, batch = _setup(*SETTINGS[label])
    system = residual_system(model, case, cfg, batch)
    jac = system.jacobian()
    params = [p for _, p in flat_parameters(model)]
    assert jac.shape == (system.residual.numel(), sum(p.numel() for p in params))
    # rows of r recomputed with the graph (causal weights fixed inside the system)
    r = torch.cat([g.rows(g.module(*g.args)).reshape(-1) for g in system._groups])
    rng = np.random.default_rng(0)
    scale = float(jac.abs().max())
    for row in rng.choice(r.numel(), size=6, replace=False):
        grads = torch.autograd.grad(r[row], params, retain_graph=True, allow_unused=True)
        ref = torch.cat([(g if g is not None else torch.zeros_like(p)).reshape(-1)
                         for g, p in zip(grads, params, strict=True)])
        np.testing.assert_allclose(jac[row].numpy(), ref.numpy(), rtol=1e-10,
                                   atol=1e-12 * scale)


def test_autograd_derivatives_give_the_taylor_system():
    """pinn.derivatives: autograd (the ablation) leaves the LM phase on Taylor jets."""
    case, cfg, model, batch = _setup("burgers", {"derivatives": "autograd"})
    system = residual_system(model, case, cfg, batch)
    taylor = residual_system(model, case, dataclasses.replace(cfg, derivatives="taylor"),
                             batch)
    assert torch.equal(system.residual, taylor.residual)
    assert torch.equal(system.jacobian(), taylor.jacobian())


@pytest.mark.parametrize("label", list(SETTINGS))
def test_per_point_jacobian_equals_vmap_jacrev(label):
    case, cfg, model, batch = _setup(*SETTINGS[label])
    fast = residual_system(model, case, cfg, batch).jacobian()
    reference = residual_system(model, case, cfg, batch, reference_jacobian=True).jacobian()
    np.testing.assert_allclose(fast.numpy(), reference.numpy(), rtol=1e-10,
                               atol=1e-12 * float(reference.abs().max()))
