"""PCE-structured output N = Σ_k s r^k c_k(x, t) ψ_k(ξ) and the Gauss-projected PDE loss."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from pinnpce.pce.families import get_family
from pinnpce.pdes import get_case, periodic_grid
from pinnpce.pinn.config import PinnConfigError, pinn_config_from_params
from pinnpce.pinn.derivatives import autograd_derivatives, taylor_derivatives
from pinnpce.pinn.pce_output import (
    estimate_ratio,
    expand_to_nodes,
    gauss_rule,
    n_loss_nodes,
    orthonormal_basis,
    projected_residual_loss,
)
from pinnpce.pinn.surrogate import ParametricSurrogate, load_surrogate, save_model
from pinnpce.pinn.training import loss_terms, make_network, train

CASES = [("burgers", "tanh"), ("kdv", "silu"), ("ns", "tanh")]


def _points(case, n: int, seed: int) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    d = len(case.lengths)
    u = torch.rand(n, d + 2, generator=gen, dtype=torch.float64)
    pts = u * torch.tensor([*case.lengths, case.T, 2.0], dtype=torch.float64)
    pts[:, d + 1] -= 1.0
    return pts


def _model(case_name: str, activation: str, ic: str = "soft", order: int = 2, seed: int = 3):
    case = get_case(case_name)
    torch.manual_seed(seed)
    cfg = pinn_config_from_params(dict(
        hidden=(20, 16), activation=activation, fourier_modes=4, ic=ic, pce_output=order,
        pce_output_ratio=0.3))
    model = make_network(case, cfg).double()
    with torch.no_grad():  # O(1) outputs of every head, so the check below is not trivial
        model.layers[-1].bias.normal_(generator=torch.Generator().manual_seed(seed))
    return case, model


@pytest.mark.parametrize("family", ["legendre", "hermite"])
def test_basis_equals_pce_family_and_gauss_rule_is_orthonormal(family):
    xi = torch.linspace(-2.0, 2.0, 41, dtype=torch.float64)
    ours = orthonormal_basis(family, xi, 5).numpy()
    ref = get_family(family).evaluate(xi.numpy(), 5)
    assert np.max(np.abs(ours - ref)) <= 1e-12 * np.max(np.abs(ref))
    nodes, weights = gauss_rule(family, n_loss_nodes(3))
    psi = orthonormal_basis(family, torch.from_numpy(nodes), 3).numpy()
    assert np.max(np.abs(psi.T @ (weights[:, None] * psi) - np.eye(4))) <= 1e-12


@pytest.mark.parametrize(("case_name", "activation"), CASES)
def test_output_equals_coefficient_sum_by_hand(case_name, activation):
    case, model = _model(case_name, activation)
    pts = _points(case, 50, seed=1)
    n_out, order, ratio = len(case.components), 2, 0.3
    # the MLP by hand on the ξ-free features; coefficient column c·(P+1) + k
    d = len(case.lengths)
    feats = []
    for s in range(d):
        phase = pts[:, s:s + 1] * model.wavenumbers[s]
        feats += [torch.cos(phase), torch.sin(phase)]
    h = torch.cat([*feats, 2.0 * pts[:, d:d + 1] / case.T - 1.0], dim=1)
    act = {"tanh": torch.tanh, "silu": torch.nn.functional.silu}[activation]
    with torch.no_grad():
        for layer in model.layers[:-1]:
            h = act(h @ layer.weight.T + layer.bias)
        raw = (h @ model.layers[-1].weight.T + model.layers[-1].bias).numpy()
        out = model(pts).numpy()
    scale = model.config.output_scale
    xi = pts[:, -1].numpy()
    legendre = [np.ones_like(xi), xi, 0.5 * (3 * xi**2 - 1)]
    want = np.zeros((len(xi), n_out))
    for c in range(n_out):
        for k in range(order + 1):
            want[:, c] += (scale[c] * ratio**k * raw[:, c * (order + 1) + k]
                           * np.sqrt(2 * k + 1) * legendre[k])
    assert np.max(np.abs(out - want)) <= 1e-12 * np.max(np.abs(want))
    # the ξ-dependence is exactly the degree-P polynomial: a degree-P fit in ξ is exact
    base = pts[:1].repeat(7, 1)
    base[:, -1] = torch.linspace(-1, 1, 7, dtype=torch.float64)
    with torch.no_grad():
        vals = model(base).numpy()
    fit = np.polynomial.polynomial.polyfit(base[:, -1].numpy(), vals, order)
    resid = vals - np.polynomial.polynomial.polyval(base[:, -1].numpy(), fit).T
    assert np.max(np.abs(resid)) <= 1e-12 * np.max(np.abs(vals))


@pytest.mark.parametrize("ic", ["soft", "hard"])
@pytest.mark.parametrize(("case_name", "activation"), CASES)
def test_taylor_equals_autograd(case_name, activation, ic, assert_taylor_matches_autograd):
    case, model = _model(case_name, activation, ic=ic)
    pts = _points(case, 64, seed=2)
    assert_taylor_matches_autograd(model, case, pts, floor=1e-30)
    names = case.derivatives_needed
    # parameter gradients of a residual loss agree too
    grads = []
    for fn in (taylor_derivatives, autograd_derivatives):
        model.zero_grad()
        d = fn(model, pts, names, case.components, case.space_names)
        sum(r.square().mean() for r in case.residual(d, case.parameter.from_standard(
            pts[:, -1]))).backward()
        grads.append(torch.cat([p.grad.flatten() for p in model.parameters()]))
    assert float((grads[0] - grads[1]).abs().max()) <= 1e-12 * float(grads[1].abs().max())


def test_projected_loss_by_hand():
    """R = a + b ψ_1 + e ψ_3 (P = 2): L = a² + β_1 b² + e² (ψ_3 is the remainder)."""
    nodes, weights = gauss_rule("legendre", n_loss_nodes(2))
    x = torch.from_numpy(nodes)
    psi4 = orthonormal_basis("legendre", x, 3)
    a, b, e = 0.7, -0.2, 0.05
    r = (a + b * psi4[:, 1] + e * psi4[:, 3]).repeat(3)  # three identical points
    beta = torch.tensor([1.0, 25.0, 625.0], dtype=torch.float64)
    got = projected_residual_loss([r], psi4[:, :3], torch.from_numpy(weights), beta)
    assert abs(float(got) - (a * a + 25.0 * b * b + e * e)) <= 1e-12
    plain = projected_residual_loss([r], psi4[:, :3], torch.from_numpy(weights),
                                    torch.ones(3, dtype=torch.float64))
    assert abs(float(plain) - float((r[:4].square() * torch.from_numpy(weights)).sum())) <= 1e-12
    pts = torch.arange(6, dtype=torch.float64).reshape(2, 3)
    exp = expand_to_nodes(pts, x)
    assert exp.shape == (2 * len(x), 3)
    assert torch.equal(exp[len(x) + 1, :2], pts[1, :2]) and float(exp[len(x) + 1, 2]) == nodes[1]


def test_estimate_ratio_taylor_green_closed_form():
    """Taylor–Green u ∝ exp(−2νt): r = |ν(1) − ν(0)| · T · 2 (κ² = |k|² = 2)."""
    case = get_case("ns")
    dnu = float(case.parameter.from_standard(1.0) - case.parameter.from_standard(0.0))
    assert estimate_ratio(case) == pytest.approx(abs(dnu) * case.T * 2.0, rel=1e-10)


def test_bad_keys_are_named():
    with pytest.raises(PinnConfigError, match="causal_bins"):
        pinn_config_from_params(dict(pce_output=2, causal_bins=4))
    with pytest.raises(PinnConfigError, match="pce_output"):
        pinn_config_from_params(dict(pce_output=-1))


@pytest.mark.parametrize("ic", ["soft", "hard"])
def test_grid_evaluation_runs_the_mlp_once_and_equals_the_network(ic):
    """``evaluate`` of a pce_output network computes the MLP once on the (t, x, y) grid and
    only ψ_k(ξ) and the IC transform per ξ: the same fields as the network point by point
    (u, v), and p in the zero-mean gauge of the 32 x 32 grid (module docstring)."""
    case, model = _model("ns", "tanh", ic=ic)
    surrogate = ParametricSurrogate(model, case, {})
    t, x, y = np.linspace(0.0, case.T, 3), periodic_grid(case.lengths[0], 8), \
        periodic_grid(case.lengths[1], 4)
    xi = np.array([[-0.8], [0.1], [0.6]])
    got = surrogate.evaluate({"t": t, "x": x, "y": y}, xi)  # (3, 3, nt, nx, ny)

    def network(t, x, y):
        mesh = np.meshgrid(xi[:, 0], t, x, y, indexing="ij")
        inputs = np.stack([mesh[2], mesh[3], mesh[1], mesh[0]], axis=-1).reshape(-1, 4)
        with torch.no_grad():
            out = model(torch.from_numpy(inputs)).numpy()
        return np.moveaxis(out.reshape(len(xi), len(t), len(x), len(y), 3), -1, 1)

    want = network(t, x, y)
    scale = np.abs(want).max()
    np.testing.assert_allclose(got[:, :2], want[:, :2], rtol=0, atol=1e-14 * scale)
    gauge = network(t, periodic_grid(case.lengths[0], 32), periodic_grid(case.lengths[1], 32))
    p_mean = gauge[:, 2].mean(axis=(2, 3))[:, :, None, None]
    np.testing.assert_allclose(got[:, 2], want[:, 2] - p_mean, rtol=0, atol=1e-14 * scale)
    assert np.abs(got[:, 2] - want[:, 2]).max() > 1e-6 * scale  # the gauge did something


def test_tiny_run_trains_and_model_file_round_trips(tmp_path):
    case = get_case("ns")
    nodes = np.polynomial.legendre.leggauss(3)[0]
    cfg = pinn_config_from_params(dict(
        hidden=(24, 24), fourier_modes=2, n_interior=300, n_ic=40, batch_interior=256,
        batch_ic=64, steps=150, log_every=10, val_every=100, lr=5e-3, ic="hard", pce_output=2))
    first = train(case, dataclasses.replace(cfg, steps=1, lr=1e-12), nodes, seed=0,
                  device="cpu", progress=False)
    result = train(case, cfg, nodes, seed=0, device="cpu", progress=False)
    assert result.log["loss_pde"][-1] < first.log["loss_pde"][0] / 10.0
    assert result.model.config.pce_order == 2
    path = save_model(tmp_path / "model.pt", result.model, "ns", {}, {"pce_output": 2})
    surrogate = load_surrogate(path)
    pts = _points(case, 40, seed=7).numpy()
    with torch.no_grad():
        want = result.model(torch.as_tensor(pts, dtype=torch.float32)).double().numpy()
    assert np.max(np.abs(surrogate.evaluate_points(pts) - want)) <= 1e-6
    terms = loss_terms(result.model, case, cfg, torch.as_tensor(pts, dtype=torch.float32)[:32],
                       torch.as_tensor(pts[:4], dtype=torch.float32),
                       torch.zeros(4, 2, dtype=torch.float32))
    assert np.isfinite(float(terms["loss_pde"].detach()))


def test_ns_ablation_turns_pce_output_off_for_ns_only():
    import yaml

    from pinnpce.config import load_config, stage_params
    from pinnpce.pinn.config import pinn_config_from_params

    root = Path(__file__).resolve().parents[2] / "config"
    variant = root / "ablations" / "ns_pce_output_off.yaml"
    base = load_config(root / "config.yaml")
    config = load_config([root / "config.yaml", variant])
    assert set(yaml.safe_load(variant.read_text())) == {"run", "ns"}  # its run and the ns section
    for case in config["cases"]:
        a = pinn_config_from_params(stage_params(base, case, "train")["pinn"]).to_dict()
        b = pinn_config_from_params(stage_params(config, case, "train")["pinn"]).to_dict()
        changed = {k for k in a if a[k] != b[k]}
        assert changed == ({"pce_output"} if case == "ns" else set()), (case, changed)
    assert pinn_config_from_params(stage_params(base, "ns", "train")["pinn"]).pce_output == 2
    assert pinn_config_from_params(stage_params(config, "ns", "train")["pinn"]).pce_output == 0
