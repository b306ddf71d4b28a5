"""The Levenberg-Marquardt phase: the damped Gauss-Newton step, loss decrease, resume inside
the phase equals an uninterrupted run (bitwise), the NaN guard, the log's phases."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from nan_cases import NaNResidualFrom

from pinnpce.pdes import get_case
from pinnpce.pinn.config import PinnConfigError, pinn_config_from_params
from pinnpce.pinn.second_order import damped_gauss_newton_step
from pinnpce.pinn.training import PHASES, TrainingDivergedError, train
from pinnpce.stages.train import validation_set

NODES = np.polynomial.legendre.leggauss(3)[0]
TINY = pinn_config_from_params(dict(
    hidden=(16, 16), fourier_modes=4, n_interior=300, n_ic=40, n_bc=40, batch_interior=128,
    batch_ic=64, steps=40, log_every=10, val_every=20, checkpoint_every=20, val_nx=16, val_nt=5,
    lr=3e-3, lm_steps=12, lm_batch=96, lm_val_every=4, lm_checkpoint_every=4))


class _Interrupted(Exception):
    pass


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("shape", [(30, 50), (50, 30)], ids=["kernel", "normal"])
def test_step_solves_the_damped_normal_equations(shape, dtype):
    rng = np.random.default_rng(1)
    a = torch.as_tensor(rng.normal(size=shape)).to(dtype)
    r = torch.as_tensor(rng.normal(size=shape[0])).to(dtype)
    mu = 0.3
    step, model = damped_gauss_newton_step(a, r, mu)
    a64, r64 = a.double(), r.double()
    expected = -torch.linalg.solve(a64.T @ a64 + mu * torch.eye(shape[1], dtype=torch.float64),
                                   a64.T @ r64)
    # float64 Jacobian: to round-off; float32: the Gram matrix is formed in float32
    rtol = 1e-9 if dtype == torch.float64 else 1e-4
    np.testing.assert_allclose(step.numpy(), expected.numpy(), rtol=rtol,
                               atol=rtol * float(expected.abs().max()))
    assert step.dtype == torch.float64
    assert model == pytest.approx(float((r64 + a64 @ expected).square().sum()), rel=rtol)


def test_lm_phase_lowers_the_loss_and_logs_its_phase():
    case = get_case("burgers")
    val = validation_set(case, NODES, 16, 5)
    adam_only = train(case, dataclasses.replace(TINY, lm_steps=0), NODES, seed=0, device="cpu",
                      validation=val, progress=False)
    res = train(case, TINY, NODES, seed=0, device="cpu", validation=val, progress=False)
    log = res.log
    lm_rows = log["phase"] == PHASES.index("lm")
    assert lm_rows.sum() == TINY.lm_steps
    assert np.all(np.diff(log["step"]) > 0) and log["step"][-1] == TINY.steps + TINY.lm_steps
    assert np.all(np.isnan(log["lr"][lm_rows])) and np.all(log["damping"][lm_rows] > 0)
    assert np.all(np.isnan(log["damping"][~lm_rows]))
    assert np.all(np.diff(log["cpu_seconds"]) >= 0)
    assert set(log["val_phase"]) == {0.0, 1.0}
    # measured: validation error 0.55 after the 40 Adam steps, 0.31 after 12 LM steps more
    assert res.val_rel_l2 < 0.7 * adam_only.val_rel_l2, (adam_only.val_rel_l2, res.val_rel_l2)


@pytest.mark.parametrize("lm_dtype", ["float32", "float64"])
def test_resume_inside_the_lm_phase_equals_an_uninterrupted_run(tmp_path, lm_dtype):
    case = get_case("burgers")
    cfg = dataclasses.replace(TINY, causal_bins=4, lm_dtype=lm_dtype)
    val = validation_set(case, NODES, 16, 5)
    full = train(case, cfg, NODES, seed=2, device="cpu", validation=val, progress=False)
    kill_at = cfg.steps + 6  # two LM steps after the LM checkpoint at 4

    def interrupt(step, _values):
        if step == kill_at:
            raise _Interrupted

    ckpt = tmp_path / "checkpoint.pt"
    with pytest.raises(_Interrupted):
        train(case, cfg, NODES, seed=2, device="cpu", validation=val, progress=False,
              checkpoint_path=ckpt, callbacks=[interrupt])
    resumed = train(case, cfg, NODES, seed=2, device="cpu", validation=val, progress=False,
                    checkpoint_path=ckpt)
    assert resumed.resumed_from_step == cfg.steps + 4
    for (k, a), b in zip(full.model.state_dict().items(),
                         resumed.model.state_dict().values(), strict=True):
        assert torch.equal(a, b), k
    assert {p.dtype for p in resumed.model.parameters()} == {getattr(torch, lm_dtype)}
    for key in ("step", "loss", "loss_pde", "damping", "phase", "val_step", "val_rel_l2"):
        np.testing.assert_array_equal(full.log[key], resumed.log[key], err_msg=key)


def test_lm_phase_is_deterministic():
    case = get_case("ns")
    cfg = dataclasses.replace(TINY, steps=4, lm_steps=3, batch_interior=64, lm_batch=40,
                              pce_output=1)
    a = train(case, cfg, NODES, seed=1, device="cpu", progress=False)
    b = train(case, cfg, NODES, seed=1, device="cpu", progress=False)
    np.testing.assert_array_equal(a.log["loss"], b.log["loss"])
    for x, y in zip(a.model.parameters(), b.model.parameters(), strict=True):
        assert torch.equal(x, y)




def test_nan_guard_names_the_lm_step():
    # one residual call per Adam step: NaN from the first LM step on
    case = NaNResidualFrom(get_case("burgers"), at=TINY.steps + 1)
    with pytest.raises(TrainingDivergedError, match=r"LM step 1: loss_pde is nan"):
        train(case, TINY, NODES, seed=0, device="cpu", progress=False)


def test_lm_settings_are_checked():
    with pytest.raises(PinnConfigError, match="pinn.lm_damping must be > 0"):
        dataclasses.replace(TINY, lm_damping=0.0)
    with pytest.raises(PinnConfigError, match="pinn.lm_average must be in"):
        dataclasses.replace(TINY, lm_average=1.0)
    with pytest.raises(PinnConfigError, match="pinn.lm_dtype"):
        dataclasses.replace(TINY, lm_dtype="float16")


def test_iterate_average_is_handed_on_and_resumes(tmp_path):
    case = get_case("burgers")
    cfg = dataclasses.replace(TINY, lm_average=0.8)
    val = validation_set(case, NODES, 16, 5)
    last = train(case, dataclasses.replace(cfg, lm_average=0.0), NODES, seed=3,
                 device="cpu", validation=val, progress=False)
    averaged = train(case, cfg, NODES, seed=3, device="cpu", validation=val, progress=False)
    # the same iterates (the average does not feed back), a different final model
    np.testing.assert_array_equal(last.log["loss"], averaged.log["loss"])
    assert not all(torch.equal(a, b) for a, b in zip(last.model.parameters(),
                                                      averaged.model.parameters(), strict=True))
    assert averaged.val_rel_l2 == averaged.log["val_rel_l2"][-1]

    def interrupt(step, _values):
        if step == cfg.steps + 7:
            raise _Interrupted

    ckpt = tmp_path / "checkpoint.pt"
    with pytest.raises(_Interrupted):
        train(case, cfg, NODES, seed=3, device="cpu", validation=val, progress=False,
              checkpoint_path=ckpt, callbacks=[interrupt])
    resumed = train(case, cfg, NODES, seed=3, device="cpu", validation=val, progress=False,
                    checkpoint_path=ckpt)
    for a, b in zip(averaged.model.parameters(), resumed.model.parameters(), strict=True):
        assert torch.equal(a, b)
    np.testing.assert_array_equal(averaged.log["val_rel_l2"], resumed.log["val_rel_l2"])
