"""Hard initial condition w = w_0 + φ(t) N: exact at t = 0, exact series derivatives, trains."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from pinnpce.pdes import get_case
from pinnpce.pinn.config import PinnConfigError, pinn_config_from_params
from pinnpce.pinn.derivatives import autograd_derivatives, taylor_derivatives
from pinnpce.pinn.initial import ICFitError, evaluate_series, fit_initial_condition, series_tensors
from pinnpce.pinn.surrogate import load_surrogate, save_model
from pinnpce.pinn.training import loss_terms, make_network, train

CASES = [("burgers", "tanh"), ("kdv", "silu"), ("ns", "tanh")]


def _points(case, n: int, seed: int, t: float | None = None) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    d = len(case.lengths)
    u = torch.rand(n, d + 2, generator=gen, dtype=torch.float64)
    pts = u * torch.tensor([*case.lengths, case.T, 2.0], dtype=torch.float64)
    pts[:, d + 1] -= 1.0
    if t is not None:
        pts[:, d] = t
    return pts


def _hard_model(case_name: str, activation: str, ic_time: str = "linear", seed: int = 3):
    case = get_case(case_name)
    torch.manual_seed(seed)
    cfg = pinn_config_from_params(dict(
        hidden=(20, 16), activation=activation, fourier_modes=4, ic="hard", ic_time=ic_time))
    return case, make_network(case, cfg).double()


def _w0(case, pts: torch.Tensor) -> np.ndarray:
    d = len(case.lengths)
    x = pts.detach().numpy()
    w0 = case.initial_condition(*x[:, :d].T, nu=case.parameter.from_standard(x[:, d + 1]))
    return np.column_stack([np.broadcast_to(w0[c], (len(x),)) for c in case.ic_components])


@pytest.mark.parametrize("ic_time", ["linear", "exp"])
@pytest.mark.parametrize(("case_name", "activation"), CASES)
def test_output_equals_initial_condition_at_t0_for_any_weights(case_name, activation, ic_time):
    case, model = _hard_model(case_name, activation, ic_time)
    pts = _points(case, 200, seed=5, t=0.0)
    idx = [case.components.index(c) for c in case.ic_components]
    ref = _w0(case, pts)
    for scale in (1.0, 30.0):  # also far from the initialisation
        with torch.no_grad():
            for p in model.parameters():
                p.mul_(scale)
            out = model(pts).numpy()[:, idx]
        err = np.max(np.abs(out - ref))
        assert err <= 1e-12 * max(1.0, np.max(np.abs(ref))), (scale, err)
    # ...and the network part is really there for t > 0
    later = _points(case, 200, seed=5, t=0.5 * case.T)
    with torch.no_grad():
        assert np.max(np.abs(model(later).numpy()[:, idx] - _w0(case, later))) > 1e-3


@pytest.mark.parametrize("ic_time", ["linear", "exp"])
@pytest.mark.parametrize(("case_name", "activation"), CASES)
def test_taylor_equals_autograd_with_hard_ic(case_name, activation, ic_time,
                                            assert_taylor_matches_autograd):
    case, model = _hard_model(case_name, activation, ic_time)
    assert_taylor_matches_autograd(model, case, _points(case, 64, seed=1))


def test_parameter_gradients_agree_with_hard_ic():
    case, model = _hard_model("kdv", "silu", "exp")
    pts = _points(case, 48, seed=2)
    nu = case.parameter.from_standard(pts[:, -1])
    grads = []
    for method in (taylor_derivatives, autograd_derivatives):
        model.zero_grad()
        d = method(model, pts, case.derivatives_needed, case.components, case.space_names)
        sum(r.square().mean() for r in case.residual(d, nu)).backward()
        grads.append(torch.cat([p.grad.reshape(-1) for p in model.parameters()]))
    assert float((grads[0] - grads[1]).abs().max()) <= 1e-12 * float(grads[1].abs().max())


def _burgers_w0_torch(x: torch.Tensor, nu: torch.Tensor) -> torch.Tensor:
    """Eq. burgers_analytical at t = 0 in torch (closed form, for autograd in x)."""
    e = torch.exp(math.pi**2 * nu * 5.0)
    return 2.0 * nu * math.pi * e * torch.sin(math.pi * x) / (2.0 + e * torch.cos(math.pi * x))


def test_series_derivatives_equal_closed_form_burgers():
    """Burgers' w_0 depends on ν: series (Fourier in x, Chebyshev in ξ) vs autograd of the
    Cole–Hopf closed form, value and ∂x, ∂x², ∂x³, at ξ between the Chebyshev points."""
    case = get_case("burgers")
    series = fit_initial_condition(case)
    assert series.coef_re.shape[2] == 24  # ν-dependent: Chebyshev table in ξ
    pts = _points(case, 300, seed=7)
    value, derivs = evaluate_series(series_tensors(series), pts, {0: 3})
    x = pts[:, 0].clone().requires_grad_(True)
    nu = case.parameter.from_standard(pts[:, 2])
    ref = [_burgers_w0_torch(x, nu)]
    for _ in range(3):
        (g,) = torch.autograd.grad(ref[-1].sum(), x, create_graph=True)
        ref.append(g)
    got = [value[:, 0]] + [derivs[(0, j)][:, 0] for j in (1, 2, 3)]
    # measured 6e-15, 5e-14, 3.5e-12, 5e-11: ω^j amplifies the ~1e-16 FFT floor of the
    # dropped high modes (Burgers' residual reads up to ∂x²)
    for j, (a, b) in enumerate(zip(got, ref, strict=True)):
        b = b.detach()
        tol = (1e-13, 1e-12, 2e-11, 2e-10)[j]
        assert float((a - b).abs().max()) <= tol * float(b.abs().max()), j


def test_nu_independent_ic_uses_one_table():
    for name in ("kdv", "ns"):
        series = fit_initial_condition(get_case(name))
        assert series.coef_re.shape[2] == 1 and series.fit_error < 1e-13


def test_too_few_chebyshev_points_are_refused():
    with pytest.raises(ICFitError, match="pinn.ic_xi_points"):
        fit_initial_condition(get_case("burgers"), xi_points=6)


def test_bad_ic_settings_name_the_key():
    with pytest.raises(PinnConfigError, match="pinn.ic"):
        pinn_config_from_params(dict(ic="exact"))
    with pytest.raises(PinnConfigError, match="pinn.ic_time"):
        pinn_config_from_params(dict(ic_time="quadratic"))
    with pytest.raises(PinnConfigError, match="pinn.ic_time_scale"):
        pinn_config_from_params(dict(ic_time_scale=0.0))


def test_tables_stay_float64_and_survive_the_model_file(tmp_path):
    """Training in float32 casts the MLP, not the IC series: the saved model is exact at t = 0."""
    case, model = _hard_model("burgers", "tanh")
    model.float()
    assert model.hard_ic is not None and model.hard_ic.coef_re.dtype == torch.float64
    assert model.layers[0].weight.dtype == torch.float32
    path = save_model(tmp_path / "model.pt", model, "burgers", {}, {"ic": "hard"})
    surrogate = load_surrogate(path)
    pts = _points(case, 100, seed=9, t=0.0).numpy()
    err = np.max(np.abs(surrogate.evaluate_points(pts)[:, 0]
                        - _w0(case, torch.from_numpy(pts))[:, 0]))
    assert err <= 1e-12


def test_tiny_run_with_hard_ic_trains():
    case = get_case("kdv")
    nodes = np.polynomial.legendre.leggauss(3)[0]
    cfg = pinn_config_from_params(dict(
        hidden=(24, 24), activation="silu", fourier_modes=6, n_interior=400, n_ic=40,
        batch_interior=256, batch_ic=64, steps=200, log_every=10, val_every=100, lr=5e-3,
        ic="hard"))
    first = train(case, dataclasses.replace(cfg, steps=1, lr=1e-12), nodes, seed=0,
                  device="cpu", progress=False)
    result = train(case, cfg, nodes, seed=0, device="cpu", progress=False)
    assert result.log["loss_pde"][-1] < first.log["loss_pde"][0] / 10.0
    assert float(np.max(result.log["loss_ic"])) < 1e-12  # float32: w_0 to ~1e-7
    pts = _points(case, 64, seed=4, t=0.0).float()
    terms = loss_terms(result.model, case, cfg, pts, pts, torch.as_tensor(
        _w0(case, pts.double()), dtype=torch.float32))
    assert float(terms["loss_ic"].detach()) < 1e-12


def test_causal_weights():
    """L = (1/n_b) Σ w_i L_i, w_i = exp(−ε Σ_{k<i} L_k), by hand on three bins."""
    from pinnpce.pinn.training import _causal_residual_loss

    t = torch.tensor([0.1, 0.2, 0.9, 1.5, 1.9, 1.95], dtype=torch.float64)  # T = 2, 3 bins
    r2 = torch.tensor([1.0, 3.0, 4.0, 0.5, 1.5, 2.5], dtype=torch.float64, requires_grad=True)
    per_bin = [2.0, 4.0, 1.5]  # bins [0, 2/3), [2/3, 4/3), [4/3, 2]
    for eps in (0.0, 0.3):
        w = [1.0, math.exp(-eps * 2.0), math.exp(-eps * 6.0)]
        want = sum(a * b for a, b in zip(w, per_bin, strict=True)) / 3
        got = _causal_residual_loss(r2, t, 2.0, 3, eps)
        assert float(got.detach()) == pytest.approx(want, rel=1e-14)
    (grad,) = torch.autograd.grad(got, r2)  # the weights are not differentiated
    expected = [w[0] / 2 / 3] * 2 + [w[1] / 3] + [w[2] / 3 / 3] * 3
    np.testing.assert_allclose(grad.numpy(), expected, rtol=1e-14)
