"""Provenance: every artifact records the git commit and dirty flag, the
SHA-256 of its params' canonical JSON and the package versions; the provenance table
lists them."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import h5py
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pinnpce import io  # noqa: E402
from pinnpce.config import load_config, params_json, stage_params  # noqa: E402
from pinnpce.pdes import CASES  # noqa: E402
from pinnpce.plotting.common import save_figure  # noqa: E402
from pinnpce.reporting.formatting import csv_text, write_text  # noqa: E402
from pinnpce.reporting.provenance_table import (  # noqa: E402
    PROVENANCE_COLUMNS,
    provenance_rows,
    write_provenance_table,
)

REPO = Path(__file__).resolve().parents[2]
REQUIRED_VERSIONS = ("torch", "numpy", "scipy", "cvxpy", "snakemake")


def quick_params(case: str, stage: str) -> dict:
    config = load_config([REPO / "config" / "config.yaml", REPO / "config" / "quick.yaml"],
                         known_cases=dict(CASES))
    return stage_params(config, case, stage)


def in_git_checkout() -> bool:
    result = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(io.__file__).parent,
                            capture_output=True, text=True, check=False)
    return result.returncode == 0


def assert_complete(record: dict, config: dict | None) -> None:
    assert set(REQUIRED_VERSIONS) <= record["versions"].keys(), record["versions"]
    assert record["versions"]["numpy"] == np.__version__
    expected = None if config is None else \
        hashlib.sha256(params_json(config).encode()).hexdigest()
    assert record["config_sha256"] == expected
    if in_git_checkout():
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(io.__file__).parent,
                              capture_output=True, text=True, check=True).stdout.strip()
        assert record["git_commit"] == head
        assert isinstance(record["git_dirty"], bool)
    else:
        assert record["git_commit"] == "unknown" and record["git_dirty"] is None


def test_config_hash_is_the_sha256_of_the_rules_params_json() -> None:
    """The hash is over the exact string Snakemake passes as --params (config.params_json)."""
    for stage in ("train", "project", "smpc"):
        params = quick_params("burgers", stage)
        assert io.canonical_json(params) == params_json(params)
        assert io.config_sha256(params) == hashlib.sha256(params_json(params).encode()).hexdigest()
    one, two = quick_params("burgers", "smpc"), quick_params("burgers", "smpc")
    two["smpc"]["horizon"] += 1
    assert io.config_sha256(one) != io.config_sha256(two)


def test_hdf5_artifact_records_commit_dirty_flag_config_hash_and_versions(tmp_path: Path) -> None:
    config = quick_params("burgers", "project")
    path = io.write_artifact(tmp_path / "a.h5", "pce_fields", {"x": np.ones(3)},
                             provenance={"config": config, "seed": None})
    art = io.read_artifact(path, "pce_fields")
    assert_complete(art.provenance, config)
    assert art.provenance["config"] == config
    assert io.read_provenance(path) == art.provenance


def test_git_state_outside_a_checkout_is_unknown(monkeypatch: pytest.MonkeyPatch) -> None:
    io.git_state.cache_clear()
    monkeypatch.setattr(io, "_git", lambda *args: None)
    try:
        assert io.git_state() == {"git_commit": "unknown", "git_dirty": None,
                                  "git_revision": "unknown"}
    finally:
        io.git_state.cache_clear()


def test_figures_and_tables_record_the_running_stage(tmp_path: Path) -> None:
    params = {"figure": "fig_x", "cases": ["burgers"]}
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    with io.stage_provenance(params):
        save_figure(fig, [tmp_path / "f.pdf", tmp_path / "f.png", tmp_path / "f.svg"])
        write_text(tmp_path / "t.md", "| a |\n|---|\n| 1 |\n")
        write_text(tmp_path / "t.tex", "\\begin{tabular}{l}\\end{tabular}")
        write_text(tmp_path / "t.csv", csv_text(["a"], [[1]]))
    for name in ("f.pdf", "f.png", "f.svg", "t.md", "t.tex"):
        assert_complete(io.read_provenance(tmp_path / name), params)
    assert (tmp_path / "t.csv").read_text() == "a\n1\n"  # CSV stays plain
    assert (tmp_path / "t.md").read_text().startswith("| a |\n|---|\n| 1 |\n<!-- pinnpce")
    with pytest.raises(io.ArtifactError, match="record no provenance"):
        io.read_provenance(tmp_path / "t.csv")
    outside = tmp_path / "outside.md"
    write_text(outside, "x\n")
    assert io.read_provenance(outside)["config_sha256"] is None


def test_pinnpce_run_train_stamps_the_model_file(tmp_path: Path) -> None:
    """`pinnpce run` (what every rule calls): model.pt records the hash of its --params."""
    params = quick_params("burgers", "train")
    params["pinn"] |= {"steps": 4, "val_every": 2, "log_every": 2, "lbfgs_steps": 0,
                       "checkpoint_every": 2, "n_interior": 64, "batch_interior": 32}
    text = params_json(params)
    out = tmp_path / "pinn"
    result = subprocess.run(
        [sys.executable, "-m", "pinnpce.cli", "run", "train", "--case", "burgers",
         "--params", text, "--output", f"model={out / 'model.pt'}",
         "--output", f"log_h5={out / 'train_log.h5'}",
         "--output", f"metrics={out / 'metrics.json'}"],
        capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr[-3000:]
    model, log = io.read_provenance(out / "model.pt"), io.read_provenance(out / "train_log.h5")
    assert_complete(model, params)
    assert model["config_sha256"] == log["config_sha256"] == \
        hashlib.sha256(text.encode()).hexdigest()


def test_provenance_table_lists_every_recorded_file(tmp_path: Path) -> None:
    config = {"order": 3}
    io.write_artifact(tmp_path / "a.h5", "pce_fields", {"x": np.ones(2)},
                      provenance={"config": config})
    with h5py.File(tmp_path / "old.h5", "w") as h5:  # written before provenance existed
        h5["x"] = np.ones(2)
    (tmp_path / "m.json").write_text("{}")
    files = [tmp_path / "a.h5", tmp_path / "old.h5", tmp_path / "m.json"]
    rows = provenance_rows(files)
    assert [Path(row["file"]).name for row in rows] == ["a.h5", "old.h5"]  # JSON has none
    assert rows[0]["config_sha256"] == io.config_sha256(config)
    assert rows[0]["numpy"] == np.__version__
    assert rows[1]["git_commit"] == "none recorded"
    write_provenance_table(files, md=tmp_path / "p.md", csv=tmp_path / "p.csv")
    header, *body = (tmp_path / "p.csv").read_text().splitlines()
    assert header.split(",") == list(PROVENANCE_COLUMNS) and len(body) == 2
    md = (tmp_path / "p.md").read_text()
    assert io.config_sha256(config)[:12] in md and "none recorded" in md
    assert json.loads(md[md.rindex(io.PROVENANCE_MARK) + len(io.PROVENANCE_MARK):
                         md.rindex("-->")])["versions"]
