"""Artifact writes under faults: a full disk is one DiskFullError naming the file with nothing
left behind (HDF5, model files, JSON; no crash of the interpreter at exit, which libhdf5's own
failed writes caused), and the temporaries a SIGKILLed writer leaves are removed by the next
job that writes the same output."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from small_disk import small_tmpfs

from pinnpce import cli, io
from pinnpce.io import DiskFullError, read_artifact, remove_stale_temporaries, write_artifact


def test_a_failed_flush_is_a_disk_full_error_naming_the_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def no_room(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(io.os, "fsync", no_room)
    target = tmp_path / "fields.h5"
    with pytest.raises(DiskFullError) as caught:
        write_artifact(target, "pce_fields", {"coefficients": np.ones((4, 3))})
    message = str(caught.value)
    assert str(target) in message and "No space left on device" in message
    assert "\n" not in message and caught.value.errno == errno.ENOSPC
    assert os.listdir(tmp_path) == []


def test_libhdf5_and_torch_write_errors_are_recognised_as_a_full_disk(tmp_path: Path) -> None:
    hdf5 = RuntimeError("Disable slist on flush dest failure failed (file write failed: "
                        "errno = 28, error message = 'No space left on device')")
    with pytest.raises(DiskFullError, match="out.h5 was not written"):
        with io.atomic_output(tmp_path / "out.h5"):
            raise hdf5
    with pytest.raises(ValueError):  # anything else passes through unchanged
        with io.atomic_output(tmp_path / "out.h5"):
            raise ValueError("bad value")
    assert os.listdir(tmp_path) == []


def test_the_hdf5_image_reads_back_as_written(tmp_path: Path) -> None:
    data = {"coefficients": np.arange(24.0).reshape(2, 3, 4), "flags": np.array([1, 0, 1])}
    path = write_artifact(tmp_path / "fields.h5", "pce_fields", data, attrs={"order": 3})
    back = read_artifact(path, "pce_fields")
    assert back.attrs["order"] == 3
    for name, array in data.items():
        assert back[name].tobytes() == array.tobytes() and back[name].dtype == array.dtype


def test_stale_temporaries_of_one_output_are_removed_and_nothing_else(tmp_path: Path) -> None:
    target = tmp_path / "model.pt"
    stale = [tmp_path / ".model.pt.tmp.abc123.pt", tmp_path / ".model.pt.tmp.x.pt"]
    kept = [tmp_path / ".other.pt.tmp.abc.pt", tmp_path / "model.pt",
            tmp_path / ".model.pt.mc_pinn.npz", tmp_path / ".model.pt.tmpfile"]
    for path in stale + kept:
        path.write_bytes(b"x")
    assert sorted(remove_stale_temporaries(target)) == sorted(stale)
    assert all(path.exists() for path in kept) and not any(p.exists() for p in stale)
    assert remove_stale_temporaries(tmp_path / "absent" / "file.h5") == []


def test_a_job_removes_what_a_killed_attempt_left_beside_its_outputs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fields, metrics = tmp_path / "reference.h5", tmp_path / "metrics.json"
    left = [tmp_path / ".reference.h5.tmp.k1ll3d.h5", tmp_path / ".metrics.json.tmp.9.json"]
    for path in left:
        path.write_bytes(b"half")
    # the reference stage fills what {} lacks from its defaults (a closed-form Burgers run)
    status = cli.main(["run", "reference", "--case", "burgers", "--params", "{}",
                       f"--output=fields={fields}", f"--output=metrics={metrics}"])
    assert status == 0, capsys.readouterr().err
    assert not any(path.exists() for path in left)
    assert sorted(os.listdir(tmp_path)) == ["metrics.json", "reference.h5"]
    read_artifact(fields, "reference_fields")


FULL_DISK_WRITER = textwrap.dedent("""
    import sys
    import numpy as np
    from pinnpce import cli  # the one-line error path of every stage
    from pinnpce.io import write_artifact
    from pinnpce.pinn.network import NetworkConfig, ParametricMLP
    from pinnpce.pinn.surrogate import save_model

    folder = sys.argv[1]
    try:
        if sys.argv[2] == "h5":
            write_artifact(f"{folder}/fields.h5", "pce_fields",
                           {"coefficients": np.ones((40, 64, 64))})
        else:
            model = ParametricMLP(NetworkConfig(lengths=(1.0,), T=1.0, n_outputs=1,
                                               hidden=(256, 256, 256)))
            save_model(f"{folder}/model.pt", model, "burgers", {}, {})
    except Exception as err:
        print(cli._one_line(err), file=sys.stderr)
        sys.exit(1)
""")


@pytest.mark.parametrize("kind", ["h5", "pt"])
def test_a_full_tmpfs_is_one_line_and_a_clean_exit(tmp_path: Path, kind: str) -> None:
    folder = tmp_path / "small"
    folder.mkdir()
    with small_tmpfs(folder, "64k"):
        result = subprocess.run([sys.executable, "-c", FULL_DISK_WRITER, str(folder), kind],
                                capture_output=True, text=True, timeout=300)
        assert result.returncode == 1, (result.returncode, result.stderr[-3000:])
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("DiskFullError"), result.stderr[-3000:]
        name = "fields.h5" if kind == "h5" else "model.pt"
        assert f"{folder}/{name} was not written" in lines[0]
        assert os.listdir(folder) == []
