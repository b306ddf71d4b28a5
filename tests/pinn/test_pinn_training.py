"""Trainer: loss reduction, checkpoint/resume equals an uninterrupted run, NaN guard, stops."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from nan_cases import NaNResidualFrom

from pinnpce.pdes import get_case
from pinnpce.pinn.collocation import build_pools
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.training import (
    TrainingDivergedError,
    loss_terms,
    resolve_device,
    train,
)
from pinnpce.stages.train import validation_set

NODES = np.polynomial.legendre.leggauss(3)[0]

TINY = pinn_config_from_params(dict(
    hidden=(24, 24), fourier_modes=4, n_interior=400, n_ic=40, n_bc=40, batch_interior=256,
    batch_ic=64, batch_bc=32, steps=30, log_every=5, val_every=10, checkpoint_every=10, val_nx=16,
    val_nt=5, lr=3e-3))


class _Interrupted(Exception):
    pass




def _full_pool_loss(model, case, cfg) -> float:
    pools = build_pools(case, NODES, cfg.n_interior, cfg.n_ic, cfg.n_bc, seed=123)
    t = {k: torch.as_tensor(getattr(pools, k), dtype=torch.float32)
         for k in ("interior", "ic", "ic_targets")}
    terms = loss_terms(model.float(), case, cfg, t["interior"], t["ic"], t["ic_targets"])
    return float(sum(v.detach() for v in terms.values()))


def test_tiny_training_reduces_the_loss():
    case = get_case("burgers")
    cfg = dataclasses.replace(TINY, steps=300, lr=5e-3, batch_interior=400)
    untrained = train(case, dataclasses.replace(cfg, steps=1, lr=1e-12), NODES, seed=0,
                      device="cpu", progress=False).model
    trained = train(case, cfg, NODES, seed=0, device="cpu", progress=False)
    before = _full_pool_loss(untrained, case, cfg)
    after = _full_pool_loss(trained.model, case, cfg)
    assert after < before / 10.0, (before, after)  # measured: 5.4e-3 -> 1.8e-4
    assert trained.stop_reason == "steps"
    log = trained.log
    assert np.all(np.diff(log["step"]) > 0) and log["step"][-1] == 300
    assert np.all(np.diff(log["wall_seconds"]) >= 0)
    assert log["lr"][0] == pytest.approx(cfg.lr, rel=1e-3)
    assert log["lr"][-1] < 0.05 * cfg.lr  # cosine annealing towards lr_min


def test_resume_equals_uninterrupted_run(tmp_path):
    case = get_case("burgers")
    val = validation_set(case, NODES, 16, 5)
    full = train(case, TINY, NODES, seed=4, device="cpu", validation=val, progress=False,
                 checkpoint_path=tmp_path / "a.pt")

    def interrupt(step, _values):
        if step == 25:
            raise _Interrupted

    ckpt = tmp_path / "b.pt"
    with pytest.raises(_Interrupted):
        train(case, TINY, NODES, seed=4, device="cpu", validation=val, progress=False,
              checkpoint_path=ckpt, callbacks=[interrupt])
    assert ckpt.exists()
    resumed = train(case, TINY, NODES, seed=4, device="cpu", validation=val, progress=False,
                    checkpoint_path=ckpt)
    assert resumed.resumed_from_step == 20
    for (k, a), b in zip(full.model.state_dict().items(),
                         resumed.model.state_dict().values(), strict=True):
        assert torch.equal(a, b), k
    for key in ("step", "loss", "loss_pde", "loss_ic", "lr", "val_step", "val_rel_l2"):
        np.testing.assert_array_equal(full.log[key], resumed.log[key], err_msg=key)
    # A checkpoint from other settings is ignored, not silently continued.
    other = train(case, dataclasses.replace(TINY, lr=1e-3), NODES, seed=4, device="cpu",
                  progress=False, checkpoint_path=ckpt)
    assert other.resumed_from_step == 0


def test_nan_guard_names_term_and_step():
    case = NaNResidualFrom(get_case("burgers"), at=3)
    with pytest.raises(TrainingDivergedError, match=r"step 3: loss_pde is nan; lower pinn.lr"):
        train(case, TINY, NODES, seed=0, device="cpu", progress=False)


def test_nan_guard_in_initial_condition():
    base = get_case("burgers")

    @dataclasses.dataclass(frozen=True)
    class BadIC(type(base)):
        def initial_condition(self, *coords, nu=None):
            return {"u": np.full(np.shape(coords[0]), np.inf)}

    with pytest.raises(ValueError, match="initial condition is not finite"):
        train(BadIC(), TINY, NODES, seed=0, device="cpu", progress=False)
    cfg = dataclasses.replace(TINY, scale_outputs=False, ic="soft")
    with pytest.raises(TrainingDivergedError, match=r"step 1: loss_ic is (inf|nan)"):
        train(BadIC(), cfg, NODES, seed=0, device="cpu", progress=False)
    with pytest.raises(ValueError, match="initial condition is not finite"):  # hard IC: the fit
        train(BadIC(), dataclasses.replace(cfg, ic="hard"), NODES, seed=0, device="cpu",
              progress=False)


def test_early_stopping_time_limit_and_lbfgs():
    case = get_case("burgers")
    val = validation_set(case, NODES, 16, 5)
    cfg = dataclasses.replace(TINY, steps=400, val_every=2, patience=1, lr=1e-9)
    res = train(case, cfg, NODES, seed=0, device="cpu", validation=val, progress=False)
    assert res.stop_reason == "early_stopping"
    assert res.log["step"][-1] < 400
    cfg = dataclasses.replace(TINY, steps=10**6, time_limit_seconds=0.5)
    res = train(case, cfg, NODES, seed=0, device="cpu", progress=False)
    assert res.stop_reason == "time_limit"
    cfg = dataclasses.replace(TINY, steps=20, lbfgs_steps=15, lbfgs_batch=200)
    res = train(case, cfg, NODES, seed=0, device="cpu", validation=val, progress=False)
    assert 21 <= res.log["step"][-1] <= 35 and np.isnan(res.log["lr"][-1])
    assert np.isfinite(res.final_losses["loss"]) and np.isfinite(res.val_rel_l2)
    adam_loss = res.log["loss"][-2]
    assert res.final_losses["loss"] < adam_loss  # the polish lowers the loss of its batch
    res64 = train(case, dataclasses.replace(cfg, lbfgs_dtype="float64"), NODES, seed=0,
                  device="cpu", validation=val, progress=False)
    assert next(res64.model.parameters()).dtype == torch.float64
    assert np.isfinite(res64.final_losses["loss"])


def test_penalty_bc_loss_is_active_and_fourier_is_zero():
    case = get_case("kdv")
    res = train(case, dataclasses.replace(TINY, bc="penalty", activation="silu", steps=5,
                                          log_every=1), NODES, seed=0, device="cpu",
                progress=False)
    assert np.all(res.log["loss_bc"] > 0)
    res = train(case, dataclasses.replace(TINY, steps=5, log_every=1), NODES, seed=0,
                device="cpu", progress=False)
    assert np.all(res.log["loss_bc"] == 0)


def test_training_is_deterministic():
    case = get_case("ns")
    cfg = dataclasses.replace(TINY, steps=6, batch_interior=64)
    a = train(case, cfg, NODES, seed=1, device="cpu", progress=False)
    b = train(case, cfg, NODES, seed=1, device="cpu", progress=False)
    np.testing.assert_array_equal(a.log["loss"], b.log["loss"])


def test_resolve_device():
    assert resolve_device("cpu").type == "cpu"
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="device: 'gpu'"):
        resolve_device("gpu")


def test_training_writes_progress_lines_with_eta(caplog: pytest.LogCaptureFixture) -> None:
    """Every phase reports through pinnpce.progress: ETA lines of the first-order steps
    (with the loss), the L-BFGS polish's start and end, a closing line with the rate."""
    case = get_case("burgers")
    cfg = dataclasses.replace(TINY, steps=20, lbfgs_steps=5, lbfgs_batch=200)
    with caplog.at_level("INFO", logger="pinnpce"):
        train(case, cfg, NODES, seed=0, device="cpu", progress=False)
    lines = [r.getMessage() for r in caplog.records]
    eta = [line for line in lines if line.startswith("train burgers: ") and "ETA" in line]
    assert eta and "20/20 step (100 %)" in eta[-1] and "loss=" in eta[-1]
    assert any(line.startswith("train burgers: done 20/20 step in ") for line in lines)
    assert any("L-BFGS polish, at most 5 iterations on 200 interior points" in line
               for line in lines)
    assert any("L-BFGS polish done" in line for line in lines)
