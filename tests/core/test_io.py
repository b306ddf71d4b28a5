"""Artifacts: round trip with provenance, atomic writes (bad files: tests/reliability)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from pinnpce import io


def test_roundtrip_with_provenance(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    io.write_artifact(
        path, "pce_fields", {"mean": np.arange(6.0).reshape(2, 3)},
        attrs={"components": ["u"], "order": 3}, provenance={"config": {"order": 3}, "seed": 7},
    )
    art = io.read_artifact(path, "pce_fields", required=["mean"])
    np.testing.assert_array_equal(art["mean"], np.arange(6.0).reshape(2, 3))
    assert art.attrs == {"components": ["u"], "order": 3}
    assert art.provenance["seed"] == 7
    assert art.provenance["config"] == {"order": 3}
    assert "numpy" in art.provenance["versions"]
    assert "git_revision" in art.provenance


def test_failed_write_leaves_previous_file_and_no_temporaries(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    io.write_artifact(path, "pce_fields", {"x": np.ones(2)})
    with pytest.raises(TypeError):
        io.write_artifact(path, "pce_fields", {"x": np.ones(2)}, attrs={"bad": object()})
    assert io.read_artifact(path, "pce_fields")["x"].shape == (2,)
    assert sorted(os.listdir(tmp_path)) == ["a.h5"]


def test_atomic_output_removes_temporary_on_error(tmp_path: Path) -> None:
    target = tmp_path / "fig.png"
    with pytest.raises(RuntimeError), io.atomic_output(target) as tmp:
        tmp.write_text("partial")
        raise RuntimeError("killed")
    assert not target.exists()
    assert os.listdir(tmp_path) == []


def test_json_roundtrip_and_nan(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    io.write_json(path, {"a.b.c": np.float64(1.5), "n": float("nan"), "arr": np.arange(2)})
    assert io.read_json(path) == {"a.b.c": 1.5, "n": None, "arr": [0, 1]}
