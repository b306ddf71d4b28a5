"""HDF5 and JSON artifacts, written atomically and stamped with provenance.

Every artifact the pipeline passes between rules goes through this module:

* writes go to a temporary file in the destination folder and are moved into
  place with :func:`os.replace`, so a killed job never leaves a half-written
  file that a later rule would read;
* each HDF5 artifact carries its ``kind`` and provenance attributes (the config
  subsection that produced it as JSON, the seed, package versions, git
  revision, creation time);
* numeric datasets carry a Fletcher-32 checksum and the file a SHA-256 digest
  of its attributes, provenance and every dataset's name, shape, dtype and
  values, so a corrupted byte makes the read fail instead of returning wrong
  numbers (hashing costs about 0.2 s per 100 MB);
* reading checks the kind and the required datasets and raises
  :class:`ArtifactError` naming the path, what is wrong and what to run.

This module imports nothing else from the package (a leaf in the import layers).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import json
import os
import subprocess
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "Artifact",
    "ArtifactError",
    "atomic_output",
    "package_versions",
    "git_revision",
    "read_artifact",
    "read_json",
    "write_artifact",
    "write_json",
]

#: 2: numeric datasets carry Fletcher-32 checksums and the file a metadata digest.
ARTIFACT_FORMAT_VERSION = 2

#: Root attributes that belong to the artifact format, not to the caller.
_FORMAT_ATTRS = ("pinnpce_kind", "pinnpce_format", "pinnpce_digest", "provenance")

#: Which rule produces each artifact kind: used in error messages.
PRODUCER = {
    "pce_fields": "project (snakemake results/<case>/pce/fields.h5)",
    "reference_fields": "reference (snakemake results/<case>/reference/reference.h5)",
    "train_log": "train (snakemake results/<case>/pinn/model.pt)",
    "decay": "decay (snakemake results/<case>/decay/decay.h5)",
    "validation": "validate (snakemake results/<case>/validation/validation.h5)",
    "closed_loop": "smpc (snakemake results/<case>/smpc/closed_loop.h5)",
    "mc_smpc": "baseline (snakemake results/<case>/baseline/mc_smpc.h5)",
    "polynomial_chaos": "pinnpce.pce.PolynomialChaos.save",
}


class ArtifactError(RuntimeError):
    """A missing, truncated, foreign or incompatible artifact."""


@dataclass
class Artifact:
    """An artifact read back from disk.

    Attributes:
        path: where it was read from.
        kind: the artifact kind stored in the file.
        datasets: name -> numpy array (all loaded eagerly).
        attrs: user attributes, JSON-decoded where they were encoded.
        provenance: config, seed, versions, git revision, created.
    """

    path: Path
    kind: str
    datasets: dict[str, np.ndarray] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.datasets[name]
        except KeyError:
            raise ArtifactError(
                f"{self.path}: artifact of kind {self.kind!r} has no dataset {name!r} "
                f"(has: {sorted(self.datasets)}); rerun {PRODUCER.get(self.kind, 'its rule')}"
            ) from None


def package_versions() -> dict[str, str]:
    """Versions of the packages whose behaviour the numbers depend on."""
    versions: dict[str, str] = {}
    for name in ("pinnpce", "numpy", "scipy", "torch", "h5py", "cvxpy", "snakemake"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def git_revision() -> str:
    """The git revision of the working tree (with ``-dirty``), or ``unknown``."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=12"],
            cwd=here, capture_output=True, text=True, timeout=5, check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success.

    On an exception the temporary file is removed and ``path`` is untouched.
    ``suffix`` defaults to the suffix of ``path`` (matplotlib picks the format
    from it).
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(
        prefix=f".{final.name}.tmp.",
        suffix=final.suffix if suffix is None else suffix,
        dir=final.parent,
    )
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def _encode_attr(value: Any) -> Any:
    if isinstance(value, str | bool | int | float | np.integer | np.floating):
        return value
    return "json:" + json.dumps(value, default=_json_default, sort_keys=True)


def _stored(value: Any) -> Any:
    """Strings as fixed-length UTF-8 bytes: kept in the checksummed object header.

    h5py writes a ``str`` as a variable-length string in the global heap, which
    has no checksum; a corrupted heap can make libhdf5 loop forever on read.
    """
    return np.bytes_(value.encode("utf-8")) if isinstance(value, str) else value


def _decode_attr(value: Any) -> Any:
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, str) and value.startswith("json:"):
        return json.loads(value[5:])
    if isinstance(value, np.generic):
        return value.item()
    return value


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _dataset_record(data: np.ndarray) -> list[Any]:
    """What the digest covers of one dataset: shape, dtype and the SHA-256 of its values.

    The values are hashed as read (little-endian, C order), so a corrupted
    datatype message that changes how intact bytes are interpreted is caught
    too (the Fletcher-32 checksum sees only the stored bytes).
    """
    record: list[Any] = [list(data.shape), f"{data.dtype.kind}{data.dtype.itemsize}"]
    if data.dtype.kind in "biufcS":
        canonical = np.ascontiguousarray(data.astype(data.dtype.newbyteorder("<"), copy=False))
        record.append(hashlib.sha256(memoryview(canonical.reshape(-1)).cast("B")).hexdigest())
    return record


def _checksummed(data: np.ndarray) -> bool:
    """Whether a dataset is stored chunked with a Fletcher-32 checksum."""
    return data.ndim >= 1 and data.size > 0 and data.dtype.kind in "biufc"


def _metadata_digest(kind: str, version: int, attrs: Mapping[str, Any], provenance: str,
                     datasets: Mapping[str, list[Any]]) -> str:
    """SHA-256 of the canonical JSON of everything the file says about itself."""
    payload = {"kind": kind, "format": version, "attrs": dict(attrs), "provenance": provenance,
               "datasets": dict(datasets)}
    text = json.dumps(payload, default=_json_default, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def write_artifact(
    path: str | os.PathLike[str],
    kind: str,
    datasets: Mapping[str, np.ndarray],
    attrs: Mapping[str, Any] | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> Path:
    """Write an HDF5 artifact atomically.

    Args:
        path: destination ``.h5`` file.
        kind: artifact kind (e.g. ``"pce_fields"``), checked on read.
        datasets: name -> array; non-finite values are allowed (they are data).
        attrs: small metadata; non-scalars are stored as JSON strings.
        provenance: ``{"config": dict, "seed": int, ...}``; versions, git
            revision and creation time are added here.

    Returns:
        The final path.
    """
    import h5py

    prov = dict(provenance or {})
    prov.setdefault("versions", package_versions())
    prov.setdefault("git_revision", git_revision())
    prov.setdefault("created", _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))
    final = Path(path)
    encoded = {str(key): _encode_attr(value) for key, value in (attrs or {}).items()}
    clash = sorted(set(encoded) & set(_FORMAT_ATTRS))
    if clash:
        raise ValueError(f"write_artifact: attribute name(s) {clash} are reserved by the format")
    prov_text = json.dumps(prov, default=_json_default, sort_keys=True)
    records: dict[str, list[Any]] = {}
    # libver v110+: superblock, object headers and chunk indexes carry checksums
    with atomic_output(final) as tmp, h5py.File(tmp, "w", libver=("v110", "latest")) as h5:
        h5.attrs["pinnpce_kind"] = _stored(kind)
        h5.attrs["pinnpce_format"] = ARTIFACT_FORMAT_VERSION
        for key, value in encoded.items():
            h5.attrs[key] = _stored(value)
        h5.attrs["provenance"] = _stored(prov_text)
        for name, array in datasets.items():
            data = np.asarray(array)
            if _checksummed(data):
                # chunked with a Fletcher-32 checksum: a corrupted byte fails the read
                h5.create_dataset(name, data=data, chunks=True, fletcher32=True)
            else:
                h5.create_dataset(name, data=data)
            records[name] = _dataset_record(data)
        decoded = {key: _decode_attr(value) for key, value in h5.attrs.items()
                   if key not in _FORMAT_ATTRS}
        h5.attrs["pinnpce_digest"] = _stored(_metadata_digest(
            kind, ARTIFACT_FORMAT_VERSION, decoded, prov_text, records))
    return final


def _config_mismatches(stored: Any, expected: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys of ``expected`` whose value differs from ``stored`` (nested dicts recurse)."""
    diffs: list[str] = []
    stored_map = stored if isinstance(stored, Mapping) else {}
    for key, want in expected.items():
        name = f"{prefix}{key}"
        if key not in stored_map:
            diffs.append(f"{name}: absent in the file, config has {want!r}")
        elif isinstance(want, Mapping):
            diffs.extend(_config_mismatches(stored_map[key], want, prefix=f"{name}."))
        else:
            # compare as JSON so tuples/lists and numpy scalars match what was stored
            have = stored_map[key]
            if json.dumps(have, default=_json_default, sort_keys=True) != json.dumps(
                want, default=_json_default, sort_keys=True
            ):
                diffs.append(f"{name}: file has {have!r}, config has {want!r}")
    return diffs


def read_artifact(
    path: str | os.PathLike[str],
    kind: str,
    required: Iterable[str] = (),
    expect_config: Mapping[str, Any] | None = None,
) -> Artifact:
    """Read an HDF5 artifact, checking its kind, format, required datasets and config.

    Args:
        path: the ``.h5`` file.
        kind: the artifact kind it must carry.
        required: dataset names it must contain.
        expect_config: if given, every (nested) key of it must equal the
            ``provenance["config"]`` the file was written with, e.g.
            ``{"pce": {"order": 3}}``; a differing or absent key is an error.

    Raises:
        ArtifactError: file missing, not a file, unreadable/truncated/corrupted
            (Fletcher-32 or metadata digest mismatch), foreign or of another
            kind, of a newer format, lacking a required dataset, or written by
            a different config; the message names the path, what is wrong and
            the rule to rerun.
    """
    import h5py

    p = Path(path)
    producer = PRODUCER.get(kind, "the rule that writes it")
    if not p.exists():
        raise ArtifactError(f"{p}: missing artifact of kind {kind!r}; run {producer}")
    if not p.is_file():
        raise ArtifactError(f"{p}: expected an HDF5 file of kind {kind!r} but found a "
                            f"directory or special file; remove it and run {producer}")
    try:
        with h5py.File(p, "r") as h5:
            found = _decode_attr(h5.attrs.get("pinnpce_kind", ""))
            if found != kind:
                raise ArtifactError(
                    f"{p}: expected an artifact of kind {kind!r} but found "
                    f"{repr(found) + ' (another artifact)' if found else 'a foreign HDF5 file'}"
                    f"; rerun {producer}"
                )
            version = _decode_attr(h5.attrs.get("pinnpce_format", 1))
            if not isinstance(version, int) or version > ARTIFACT_FORMAT_VERSION:
                raise ArtifactError(
                    f"{p}: artifact format {version!r} is newer than this pinnpce reads "
                    f"({ARTIFACT_FORMAT_VERSION}); rerun {producer} with this version"
                )
            datasets = {name: h5[name][()] for name in h5 if isinstance(h5[name], h5py.Dataset)}
            attrs = {k: _decode_attr(v) for k, v in h5.attrs.items() if k not in _FORMAT_ATTRS}
            prov_raw = _decode_attr(h5.attrs.get("provenance", "{}"))
            provenance = json.loads(prov_raw)
            stored_digest = _decode_attr(h5.attrs.get("pinnpce_digest", ""))
            if version >= 2 or stored_digest:
                records = {name: _dataset_record(np.asarray(data))
                           for name, data in datasets.items()}
                digest = _metadata_digest(kind, version, attrs, prov_raw, records)
                if stored_digest != digest:
                    raise ArtifactError(
                        f"{p}: corrupted HDF5 artifact (its metadata digest does not match its "
                        f"attributes and datasets); delete it and rerun {producer}"
                    )
    except ArtifactError:
        raise
    except Exception as exc:  # h5py raises OSError, KeyError, RuntimeError, TypeError, ...
        raise ArtifactError(
            f"{p}: unreadable, truncated or corrupted HDF5 file ({exc}); delete it and rerun "
            f"{producer}"
        ) from exc
    missing = [name for name in required if name not in datasets]
    if missing:
        raise ArtifactError(
            f"{p}: artifact of kind {kind!r} lacks datasets {missing}; "
            f"it was written by an incompatible version: rerun {producer}"
        )
    if expect_config is not None:
        diffs = _config_mismatches(provenance.get("config"), expect_config)
        if diffs:
            raise ArtifactError(
                f"{p}: artifact of kind {kind!r} was written by an incompatible config "
                f"({'; '.join(diffs)}); rerun {producer}"
            )
    return Artifact(path=p, kind=kind, datasets=datasets, attrs=attrs, provenance=provenance)


def write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write ``obj`` as pretty JSON atomically (sorted keys, NaN written as null)."""

    def clean(value: Any) -> Any:
        if isinstance(value, dict):
            return {str(k): clean(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v) for v in value]
        if isinstance(value, np.ndarray):
            return clean(value.tolist())
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and not np.isfinite(value):
            return None
        return value

    final = Path(path)
    with atomic_output(final) as tmp:
        text = json.dumps(clean(obj), indent=2, sort_keys=True, default=_json_default)
        tmp.write_text(text + "\n")
    return final


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON file, raising :class:`ArtifactError` naming the path on failure."""
    p = Path(path)
    if not p.exists():
        raise ArtifactError(f"{p}: missing JSON file; run the rule that writes it")
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ArtifactError(f"{p}: unreadable ({exc}); remove it and rerun its rule") from exc
    except UnicodeDecodeError as exc:
        raise ArtifactError(f"{p}: not a UTF-8 JSON text file ({exc}); delete it and rerun "
                            f"its rule") from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{p}: not valid JSON ({exc}); delete it and rerun its rule") from exc
