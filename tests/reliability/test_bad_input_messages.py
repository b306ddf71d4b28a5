"""Bad input ends in one clear line: config faults through
`pinnpce validate-config`, and command-line / stage faults through `pinnpce run`.

Each test asserts the message a user sees: the key path or file, and what to do.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from pinnpce import cli

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def in_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)  # config/config.yaml is the base every --config merges over


def check_config(tmp_path: Path, capsys: pytest.CaptureFixture[str], override: dict) -> str:
    """Exit status 1 and the one stderr line of `pinnpce validate-config quick.yaml <override>`."""
    extra = tmp_path / "override.yaml"
    extra.write_text(yaml.safe_dump(override))
    status = cli.main(["validate-config", "config/quick.yaml", str(extra)])
    err = capsys.readouterr().err.strip()
    assert status == 1, err
    assert "\n" not in err, f"expected one line, got:\n{err}"
    assert err.startswith("config error in config/config.yaml + config/quick.yaml + ")
    return err


@pytest.mark.parametrize(("override", "expected"), [
    ({"kdv": {"pde": {"nu_range": [-0.5, 1.2]}}}, "kdv.pde.nu_range: must be positive"),
    ({"kdv": {"pde": {"nu_range": [1.2, 0.8]}}},
     "kdv.pde.nu_range: lower end 1.2 must be below the upper end 0.8"),
    ({"ns": {"smpc": {"horizon": 0}}}, "ns.smpc.horizon"),
    ({"ns": {"smpc": {"input_bounds": [0.1, -0.1]}}},
     "ns.smpc.input_bounds: lower end 0.1 must be at most the upper end -0.1"),
    ({"ns": {"smpc": {"chance": {"lower": 1.0, "upper": 0.5}}}},
     "ns.smpc.chance.lower = 1.0 is above ns.smpc.chance.upper = 0.5"),
    ({"burgers": {"smpc": {"chance": {"delta": 1.5}}}}, "burgers.smpc.chance.delta"),
    ({"burgers": {"smpc": {"chance": {"delta": 0}}}}, "burgers.smpc.chance.delta"),
    ({"cases": ["burgers", "no_such_case"], "no_such_case": {}},
     "cases[1]: 'no_such_case' has no PDE module"),
    ({"kdv": {"pde": {"nu": 1.0}}}, "kdv.pde.nu: the kdv case has no parameter 'nu'"),
    ({"burgers": {"quadrature": {"n_nodes": 2}}},
     "burgers.pce.order = 3 is too large for burgers.quadrature.n_nodes = 2"),
    ({"burgers": {"grid": {"nx": "fine"}}}, "burgers.grid.nx: expected integer >= 2, got 'fine'"),
], ids=["negative_range", "inverted_range", "zero_horizon", "input_bounds", "chance_bounds",
        "delta_above_one", "delta_zero", "case_without_module", "pde_key", "order_vs_nodes",
        "wrong_type"])
def test_config_faults(tmp_path: Path, capsys: pytest.CaptureFixture[str], override: dict,
                       expected: str) -> None:
    assert expected in check_config(tmp_path, capsys, override)


def test_zero_horizon_semantic_message(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    """Where no schema bounds a horizon, the semantic rule still names it."""
    from pinnpce.config.semantics import value_problems

    problems = dict(value_problems("kdv", {"smpc": {"prediction_horizon": 0}}))
    assert problems["kdv.smpc.prediction_horizon"].endswith("at least 1 step, got 0")


def test_good_config_passes(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["validate-config", "config/quick.yaml"]) == 0
    assert "config OK" in capsys.readouterr().out


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    status = cli.main(list(argv))
    return status, capsys.readouterr().err.strip()


def test_missing_input_names_path_and_command(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    model = tmp_path / "results" / "burgers" / "pinn" / "model.pt"
    status, err = run(capsys, "run", "project", "--case", "burgers", "--params", "{}",
                      "--input", f"model={model}", "--output", f"fields={tmp_path / 'f.h5'}",
                      "--output", f"metrics={tmp_path / 'm.json'}")
    assert status == 1 and "\n" not in err
    assert f"missing input(s) model={model}" in err and f"snakemake {model}" in err
    assert not (tmp_path / "f.h5").exists()


@pytest.mark.parametrize(("argv", "expected"), [
    (["run", "smpc", "--case", "ns", "--params", "{not json"], "--params is not valid JSON"),
    (["run", "smpc", "--case", "ns", "--params", "[1, 2]"], "--params must be a JSON object"),
    (["run", "smpc", "--case", "ns", "--params", "{}", "--input", "fields"],
     "--input expects name=path, got 'fields'"),
    (["run", "smpc", "--case", "ns", "--params", "{}", "--threads", "0"],
     "--threads must be >= 1, got 0"),
])
def test_usage_errors_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str],
                             expected: str) -> None:
    status, err = run(capsys, *argv)
    assert status == 2 and expected in err and "\n" not in err, err


def test_stage_error_is_one_line_with_traceback_in_log(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A foreign file given as the model: one line on the terminal, the traceback in --log."""
    model = tmp_path / "model.pt"
    model.write_text("not a torch checkpoint")
    log = tmp_path / "project.log"
    status, err = run(capsys, "run", "project", "--case", "burgers", "--params",
                      json.dumps({"pde": {}, "pce": {"order": 3, "family": "legendre",
                                                     "n_nodes": 5}, "grid": {}}),
                      "--input", f"model={model}", "--output", f"fields={tmp_path / 'f.h5'}",
                      "--output", f"metrics={tmp_path / 'm.json'}", "--log", str(log))
    assert status == 1
    assert err.startswith("pinnpce project burgers: ") and "\n" not in err, err
    assert "(--debug for the traceback)" in err
    assert "Traceback" in log.read_text()
    assert not (tmp_path / "f.h5").exists() and not (tmp_path / "m.json").exists()


def test_unknown_figure_lists_known_ones(capsys: pytest.CaptureFixture[str]) -> None:
    status, err = run(capsys, "figures", "--figure", "fig_nope", "--config", "config/quick.yaml")
    assert status == 1 and "--figure 'fig_nope' is not a figure; known: fig_" in err


def test_standalone_stage_needs_a_case(capsys: pytest.CaptureFixture[str]) -> None:
    status, err = run(capsys, "train", "--config", "config/quick.yaml")
    assert status == 2 and "pinnpce train needs --case (one of burgers, kdv, ns, " in err
