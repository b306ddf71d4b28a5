"""Artifacts: atomic writes, provenance, and clear errors for bad files."""

from __future__ import annotations

import os
from pathlib import Path

import h5py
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


def test_missing_artifact_names_path_and_rule(tmp_path: Path) -> None:
    with pytest.raises(io.ArtifactError, match=r"missing artifact.*run project"):
        io.read_artifact(tmp_path / "nope.h5", "pce_fields")


def test_foreign_hdf5_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as h5:
        h5["x"] = np.ones(3)
    with pytest.raises(io.ArtifactError, match="foreign HDF5"):
        io.read_artifact(path, "pce_fields")


def test_wrong_kind_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    io.write_artifact(path, "decay", {"x": np.ones(2)})
    with pytest.raises(io.ArtifactError, match="expected an artifact of kind 'pce_fields'"):
        io.read_artifact(path, "pce_fields")


def test_truncated_file_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    io.write_artifact(path, "pce_fields", {"x": np.ones(1000)})
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(io.ArtifactError, match="unreadable or truncated"):
        io.read_artifact(path, "pce_fields")


def test_missing_dataset_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "a.h5"
    io.write_artifact(path, "pce_fields", {"x": np.ones(2)})
    with pytest.raises(io.ArtifactError, match=r"lacks datasets \['mean'\]"):
        io.read_artifact(path, "pce_fields", required=["mean"])
    art = io.read_artifact(path, "pce_fields")
    with pytest.raises(io.ArtifactError, match="no dataset 'std'"):
        art["std"]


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
    path.write_text("{broken")
    with pytest.raises(io.ArtifactError, match="not valid JSON"):
        io.read_json(path)
