"""Numerical faults: NaN/Inf in the config is refused before any job, a
diverging training stops with the step and the loss term that blew up and writes
nothing under an output name."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from pinnpce import cli

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def in_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)


def test_nan_and_inf_in_the_config_are_refused(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    override = tmp_path / "nan.yaml"
    override.write_text("burgers:\n  pinn: {lr: .nan}\nkdv:\n  pde: {nu_range: [0.8, .inf]}\n")
    assert cli.main(["validate-config", "config/quick.yaml", str(override)]) == 1
    err = capsys.readouterr().err
    assert "burgers.pinn.lr: must be a finite number, got nan" in err
    assert "kdv.pde.nu_range: must be a finite number, got [0.8, inf]" in err


def test_diverging_training_names_step_and_term(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    override = tmp_path / "diverge.yaml"
    override.write_text(yaml.safe_dump({"cases": ["burgers"],
                                        "burgers": {"pinn": {"lr": 1.0e30, "steps": 50}}}))
    results = tmp_path / "results"
    status = cli.main(["train", "--case", "burgers", "--config", "config/quick.yaml",
                       str(override), "--results", str(results)])
    err = capsys.readouterr().err.strip()
    assert status == 1 and "\n" not in err, err
    assert err.startswith("pinnpce train burgers: TrainingDivergedError: training diverged at "
                          "step "), err
    assert any(f"{term} is " in err for term in ("loss_pde", "loss_ic", "loss_bc")), err
    assert "lower pinn.lr" in err
    pinn = results / "burgers" / "pinn"
    written = sorted(p.name for p in pinn.iterdir()) if pinn.exists() else []
    assert not {"model.pt", "train_log.h5", "metrics.json"} & set(written), written
