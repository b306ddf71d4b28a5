"""Robustness of pinnpce.io: refused broken artifacts, and atomic writes.

A missing, truncated, foreign, wrong-kind, newer-format or incompatible-config
artifact is reported as :class:`pinnpce.io.ArtifactError` naming the path,
what is wrong and the rule to run; a writer killed before the rename leaves the
destination untouched.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from pinnpce import io, pce

CONFIG = {"pde": {"nu_range": [0.008, 0.012]}, "pce": {"order": 3, "n_nodes": 5},
          "grid": {"nx": 64, "nt": 11}}


def _write(path: Path, kind: str = "pce_fields") -> Path:
    return io.write_artifact(
        path, kind, {"mean": np.arange(2000.0).reshape(4, 500), "t": np.linspace(0, 1, 11)},
        attrs={"order": 3, "families": ["legendre"]},
        provenance={"config": CONFIG, "seed": 3},
    )


@pytest.mark.parametrize("kind", sorted(io.PRODUCER))
def test_missing_artifact_names_path_and_rule(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "results" / "burgers" / "x.h5"
    with pytest.raises(io.ArtifactError) as err:
        io.read_artifact(path, kind)
    message = str(err.value)
    assert message.startswith(f"{path}: missing artifact of kind {kind!r}")
    assert f"run {io.PRODUCER[kind]}" in message


def test_truncated_artifact_at_any_length_is_reported(tmp_path: Path) -> None:
    path = _write(tmp_path / "fields.h5")
    data = path.read_bytes()
    cuts = sorted({0, 1, 8, 512, len(data) // 2, len(data) - 1,
                   *np.random.default_rng(0).integers(1, len(data), 25).tolist()})
    for cut in cuts:
        path.write_bytes(data[:cut])
        with pytest.raises(io.ArtifactError) as err:
            io.read_artifact(path, "pce_fields")
        message = str(err.value)
        assert message.startswith(f"{path}: unreadable, truncated or corrupted HDF5 "
                                  f"file"), (cut, message)
        assert message.endswith(f"delete it and rerun {io.PRODUCER['pce_fields']}"), cut


def test_corrupted_data_byte_fails_the_checksum(tmp_path: Path) -> None:
    path = _write(tmp_path / "fields.h5")
    with h5py.File(path, "r") as h5:
        chunk = h5["mean"].id.get_chunk_info(0)
    data = bytearray(path.read_bytes())
    for offset in (0, chunk.size // 2, chunk.size - 1):
        corrupted = bytearray(data)
        corrupted[chunk.byte_offset + offset] ^= 0x10
        path.write_bytes(bytes(corrupted))
        with pytest.raises(io.ArtifactError, match=r"unreadable, truncated or corrupted HDF5 "
                                                   r"file.*rerun project"):
            io.read_artifact(path, "pce_fields")
    path.write_bytes(bytes(data))
    np.testing.assert_array_equal(io.read_artifact(path, "pce_fields")["mean"],
                                  np.arange(2000.0).reshape(4, 500))


@pytest.mark.parametrize("tamper", ["attr value", "provenance", "scalar dataset", "rename",
                                    "array values", "format attribute name"])
def test_changed_metadata_fails_the_digest(tmp_path: Path, tamper: str) -> None:
    path = io.write_artifact(tmp_path / "fields.h5", "pce_fields",
                             {"mean": np.ones((3, 4)), "order": np.int64(3)},
                             attrs={"order": 3, "families": ["legendre"]},
                             provenance={"config": CONFIG, "seed": 3})
    with h5py.File(path, "a") as h5:
        if tamper == "attr value":
            h5.attrs["order"] = 4
        elif tamper == "provenance":
            h5.attrs["provenance"] = h5.attrs["provenance"].replace(b'"seed": 3', b'"seed": 4')
        elif tamper == "scalar dataset":
            h5["order"][()] = 5
        elif tamper == "array values":  # rewritten through HDF5: Fletcher-32 is recomputed
            h5["mean"][1, 2] = 1.0 + 2.0**-52
        elif tamper == "format attribute name":  # must not turn the digest check off
            h5.attrs["pinnpce_formax"] = h5.attrs["pinnpce_format"]
            del h5.attrs["pinnpce_format"]
        else:
            h5.move("mean", "std")
    with pytest.raises(io.ArtifactError, match=r"corrupted HDF5 artifact \(its metadata digest "
                                               r"does not match.*rerun project"):
        io.read_artifact(path, "pce_fields")


def test_format_1_file_without_digest_is_still_read(tmp_path: Path) -> None:
    path = tmp_path / "old.h5"
    with h5py.File(path, "w") as h5:
        h5.attrs["pinnpce_kind"] = "pce_fields"
        h5.attrs["pinnpce_format"] = 1
        h5.attrs["order"] = 3
        h5.attrs["provenance"] = json.dumps({"config": CONFIG, "seed": 3})
        h5["mean"] = np.ones(3)
    art = io.read_artifact(path, "pce_fields", required=["mean"], expect_config=CONFIG)
    assert art.attrs == {"order": 3} and art.provenance["seed"] == 3


def test_reserved_attribute_names_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"\['pinnpce_kind'\] are reserved"):
        io.write_artifact(tmp_path / "a.h5", "pce_fields", {"x": np.ones(2)},
                          attrs={"pinnpce_kind": "decay"})
    assert list(tmp_path.iterdir()) == []


def test_text_file_in_place_of_hdf5(tmp_path: Path) -> None:
    path = tmp_path / "fields.h5"
    path.write_text("not an HDF5 file\n")
    with pytest.raises(io.ArtifactError, match=r"unreadable, truncated or corrupted HDF5 "
                                               r"file.*rerun project"):
        io.read_artifact(path, "pce_fields")


def test_directory_in_place_of_artifact(tmp_path: Path) -> None:
    path = tmp_path / "fields.h5"
    path.mkdir()
    with pytest.raises(io.ArtifactError) as err:
        io.read_artifact(path, "pce_fields")
    assert str(err.value).startswith(f"{path}: expected an HDF5 file of kind 'pce_fields' but "
                                     f"found a directory")
    assert "run project" in str(err.value)


def test_foreign_hdf5_names_path_and_rule(tmp_path: Path) -> None:
    path = tmp_path / "reference.h5"
    with h5py.File(path, "w") as h5:
        h5["mean"] = np.ones(3)
        h5.attrs["creator"] = "someone else"
    with pytest.raises(io.ArtifactError) as err:
        io.read_artifact(path, "reference_fields")
    message = str(err.value)
    assert message.startswith(f"{path}: expected an artifact of kind 'reference_fields' but "
                              f"found a foreign HDF5 file")
    assert f"rerun {io.PRODUCER['reference_fields']}" in message


def test_artifact_of_another_kind_names_both_kinds(tmp_path: Path) -> None:
    path = _write(tmp_path / "fields.h5", kind="decay")
    with pytest.raises(io.ArtifactError, match=r"expected an artifact of kind 'pce_fields' but "
                                               r"found 'decay' \(another artifact\); rerun "
                                               r"project"):
        io.read_artifact(path, "pce_fields")


def test_newer_format_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path / "fields.h5")
    with h5py.File(path, "a") as h5:
        h5.attrs["pinnpce_format"] = io.ARTIFACT_FORMAT_VERSION + 1
    with pytest.raises(io.ArtifactError, match=rf"format {io.ARTIFACT_FORMAT_VERSION + 1} is "
                                               r"newer than this pinnpce reads"):
        io.read_artifact(path, "pce_fields")


def test_missing_dataset_says_incompatible_version(tmp_path: Path) -> None:
    path = _write(tmp_path / "fields.h5")
    with pytest.raises(io.ArtifactError, match=r"lacks datasets \['coefficients', 'std'\].*"
                                               r"rerun project"):
        io.read_artifact(path, "pce_fields", required=["mean", "coefficients", "std"])
    art = io.read_artifact(path, "pce_fields")
    with pytest.raises(io.ArtifactError, match=r"has no dataset 'std' \(has: \['mean', 't'\]\); "
                                               r"rerun project"):
        art["std"]


def test_incompatible_config_lists_each_differing_key(tmp_path: Path) -> None:
    path = _write(tmp_path / "fields.h5")
    art = io.read_artifact(path, "pce_fields", expect_config=CONFIG)  # same config: accepted
    assert art.provenance["config"] == CONFIG
    io.read_artifact(path, "pce_fields", expect_config={"pce": {"order": 3}})  # a subset
    io.read_artifact(path, "pce_fields", expect_config={"pde": {"nu_range": (0.008, 0.012)}})
    expected = {"pce": {"order": 4, "n_nodes": 5}, "grid": {"nx": 64, "nt": 21},
                "quadrature": {"family": "legendre"}}
    with pytest.raises(io.ArtifactError) as err:
        io.read_artifact(path, "pce_fields", expect_config=expected)
    message = str(err.value)
    assert message.startswith(f"{path}: artifact of kind 'pce_fields' was written by an "
                              f"incompatible config")
    assert "pce.order: file has 3, config has 4" in message
    assert "grid.nt: file has 11, config has 21" in message
    assert "quadrature: absent in the file" in message
    assert "n_nodes" not in message and "nx" not in message
    assert message.endswith(f"rerun {io.PRODUCER['pce_fields']}")


def test_polynomial_chaos_load_reports_bad_files(tmp_path: Path) -> None:
    path = tmp_path / "chaos.h5"
    with pytest.raises(io.ArtifactError, match="missing artifact.*PolynomialChaos.save"):
        pce.PolynomialChaos.load(path)
    _write(path)
    with pytest.raises(io.ArtifactError, match="kind 'polynomial_chaos' but found 'pce_fields'"):
        pce.PolynomialChaos.load(path)


@pytest.mark.parametrize("content", [b"", b"{\"a\": 1", b"\xff\xfe\x00garbage"])
def test_broken_json_is_reported_with_its_path(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "metrics.json"
    path.write_bytes(content)
    with pytest.raises(io.ArtifactError) as err:
        io.read_json(path)
    assert str(err.value).startswith(f"{path}: ")
    assert "rerun its rule" in str(err.value)


def test_json_missing_or_directory(tmp_path: Path) -> None:
    with pytest.raises(io.ArtifactError, match="missing JSON file"):
        io.read_json(tmp_path / "metrics.json")
    (tmp_path / "dir.json").mkdir()
    with pytest.raises(io.ArtifactError, match="unreadable"):
        io.read_json(tmp_path / "dir.json")


_KILLED_WRITER = """
import os, signal, sys
import numpy as np
from pinnpce import io

def killed_before_rename(src, dst):
    os.kill(os.getpid(), signal.SIGKILL)

io.os.replace = killed_before_rename
target = sys.argv[1]
if target.endswith(".json"):
    io.write_json(target, {"burgers.pce.order": 4})
else:
    io.write_artifact(target, "pce_fields", {"mean": np.zeros((4, 500))})
"""


@pytest.mark.parametrize("name", ["fields.h5", "metrics.json"])
def test_writer_killed_before_rename_leaves_previous_artifact(tmp_path: Path, name: str) -> None:
    """SIGKILL after the data is written but before os.replace: the old file is intact."""
    path = tmp_path / name
    if name.endswith(".json"):
        io.write_json(path, {"burgers.pce.order": 3})
        before = path.read_bytes()
    else:
        _write(path)
        before = path.read_bytes()
    proc = subprocess.run([sys.executable, "-c", _KILLED_WRITER, str(path)],
                          capture_output=True, timeout=120, check=False,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    assert path.read_bytes() == before
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != name]
    assert all(p.startswith(f".{name}.tmp.") for p in leftovers), leftovers
    if name.endswith(".json"):
        assert json.loads(path.read_text()) == {"burgers.pce.order": 3}
    else:
        np.testing.assert_array_equal(io.read_artifact(path, "pce_fields")["mean"],
                                      np.arange(2000.0).reshape(4, 500))


_FLIPPER = """
import json
import sys
import numpy as np
from pinnpce import io

source, target, seed, count = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
data = open(source, "rb").read()
ref = io.read_artifact(source, "pce_fields")
outcome = {"error": 0, "identical": 0, "silent": []}
for pos in np.random.default_rng(seed).choice(len(data), size=count, replace=False):
    flipped = bytearray(data)
    flipped[pos] ^= 0xFF
    open(target, "wb").write(bytes(flipped))
    try:
        art = io.read_artifact(target, "pce_fields")
    except io.ArtifactError:
        outcome["error"] += 1
        continue
    same = (sorted(art.datasets) == sorted(ref.datasets) and art.attrs == ref.attrs
            and art.provenance == ref.provenance
            and all(np.array_equal(art.datasets[k], ref.datasets[k]) for k in ref.datasets))
    if same:
        outcome["identical"] += 1
    else:
        outcome["silent"].append(int(pos))
print(json.dumps(outcome))
"""


def test_a_flipped_byte_is_an_error_or_harmless(tmp_path: Path) -> None:
    """400 random single-byte flips: each read raises ArtifactError or returns the same content.

    Run in a subprocess with a timeout: with variable-length strings in the
    global heap, libhdf5 could loop forever or crash on some flips (seen before
    format 2 stored strings fixed-length); an exhaustive run over all 12,208
    bytes of a similar file gave 9,813 errors, 2,395 identical reads, none
    silent, no hang, no crash.
    """
    source = io.write_artifact(
        tmp_path / "fields.h5", "pce_fields",
        {"x": np.arange(1000.0), "mean": np.ones((3, 4)), "n": np.int64(7)},
        attrs={"order": 3, "families": ["legendre"]}, provenance={"config": CONFIG, "seed": 1})
    proc = subprocess.run(
        [sys.executable, "-c", _FLIPPER, str(source), str(tmp_path / "flipped.h5"), "0", "400"],
        capture_output=True, text=True, timeout=120, check=False,
        env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    outcome = json.loads(proc.stdout)
    assert outcome["silent"] == [], f"flips read back as different content: {outcome}"
    assert outcome["error"] > 200
