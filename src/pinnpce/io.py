"""HDF5 and JSON artifacts, written atomically and stamped with provenance.

Every artifact the pipeline passes between rules goes through this module:

* writes go to a temporary file in the destination folder and are moved into
  place with :func:`os.replace`, so a killed job never leaves a half-written
  file that a later rule would read; a full disk or quota is one ``OSError``
  naming the file (:class:`DiskFullError`), with nothing left behind, and the
  temporaries a killed job left are removed when its rerun writes the same
  file (:func:`remove_stale_temporaries`);
* each HDF5 artifact carries its ``kind`` and a ``provenance`` attribute
  (:func:`provenance_record`: the config subsection that produced it and the
  SHA-256 of its canonical JSON, the seed, the git commit and dirty flag, the
  versions of the packages the numbers depend on, creation time); model files
  and figures carry the same record (:func:`stage_provenance` gives it the
  params of the running stage);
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
import contextvars
import datetime as _dt
import errno
import functools
import glob
import hashlib
import json
import os
import platform
import subprocess
import tempfile
import uuid
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "Artifact",
    "ArtifactError",
    "DiskFullError",
    "PROVENANCE_PACKAGES",
    "atomic_output",
    "canonical_json",
    "config_sha256",
    "figure_metadata",
    "git_revision",
    "git_state",
    "package_versions",
    "provenance_record",
    "read_artifact",
    "read_json",
    "read_provenance",
    "remove_stale_temporaries",
    "stage_provenance",
    "text_provenance_line",
    "write_artifact",
    "write_bytes",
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
    "actuator_sweep": "actuator_sweep (snakemake results/<case>/actuators/actuator_sweep.h5)",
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


#: Packages whose versions every artifact records (the numbers depend on them).
PROVENANCE_PACKAGES = ("pinnpce", "numpy", "scipy", "torch", "h5py", "cvxpy", "snakemake")


def package_versions() -> dict[str, str]:
    """Installed versions of :data:`PROVENANCE_PACKAGES` (a missing one is left out)."""
    versions: dict[str, str] = {}
    for name in PROVENANCE_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def _git(*args: str) -> str | None:
    """stdout of ``git <args>`` in this package's folder, or None (no git, not a repo).

    ``--no-optional-locks``: jobs running side by side never take the index lock.
    """
    try:
        out = subprocess.run(["git", "--no-optional-locks", *args],
                             cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


@functools.lru_cache(maxsize=1)
def git_state() -> dict[str, Any]:
    """The git commit of the source tree this package is imported from, and its dirty flag.

    Returns ``{"git_commit": <40 hex digits> | "unknown", "git_dirty": bool | None,
    "git_revision": <git describe --always --dirty> | "unknown"}``. Dirty means a
    tracked file differs from the commit (``git status --untracked-files=no``, the
    same rule as ``git describe --dirty``). Cached for the process: a stage's
    artifacts all record the state the stage started with.
    """
    commit = _git("rev-parse", "--verify", "HEAD")
    if not commit:
        return {"git_commit": "unknown", "git_dirty": None, "git_revision": "unknown"}
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"git_commit": commit,
            "git_dirty": None if status is None else bool(status),
            "git_revision": _git("describe", "--always", "--dirty", "--abbrev=12") or commit}


def git_revision() -> str:
    """The git revision of the working tree (``git describe``, with ``-dirty``), or ``unknown``."""
    return str(git_state()["git_revision"])


def canonical_json(obj: Any) -> str:
    """The canonical JSON of ``obj``: sorted keys, no spaces (what the rules pass as params)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)


def config_sha256(config: Any) -> str:
    """SHA-256 (hex) of :func:`canonical_json` of a stage's params: equal params, equal hash."""
    return hashlib.sha256(canonical_json(config).encode("utf-8")).hexdigest()


#: The params of the stage running in this process (set by :func:`stage_provenance`).
_STAGE_PARAMS: contextvars.ContextVar[Mapping[str, Any] | None] = contextvars.ContextVar(
    "pinnpce_stage_params", default=None)

_NO_CONFIG = object()


@contextlib.contextmanager
def stage_provenance(params: Mapping[str, Any]) -> Iterator[None]:
    """While a stage runs: files written without an explicit config record ``params``.

    ``pinnpce run <stage>`` wraps the stage in this, so a model file or a figure
    (which have no ``provenance`` argument) records the same config hash as the
    stage's HDF5 artifacts.
    """
    token = _STAGE_PARAMS.set(params)
    try:
        yield
    finally:
        _STAGE_PARAMS.reset(token)


def provenance_record(config: Any = _NO_CONFIG) -> dict[str, Any]:
    """Where a file came from: git commit and dirty flag, config hash, versions, time.

    Args:
        config: the params that produced the file; by default those of the running
            stage (:func:`stage_provenance`), or None when there is none.

    Returns:
        ``{"git_commit", "git_dirty", "git_revision", "config_sha256" (of
        :func:`canonical_json` of ``config``; None without one), "versions"
        (:func:`package_versions`), "python", "created" (UTC, ISO 8601)}``.
    """
    if config is _NO_CONFIG:
        config = _STAGE_PARAMS.get()
    return {
        **git_state(),
        "config_sha256": None if config is None else config_sha256(config),
        "versions": package_versions(),
        "python": platform.python_version(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


#: Marker before the provenance JSON in PDF ``Keywords``, SVG ``Description`` and the
#: comment line of Markdown/LaTeX tables; PNG files hold it in a text chunk of this key.
PROVENANCE_MARK = "pinnpce provenance "
PNG_PROVENANCE_KEY = "pinnpce_provenance"


def figure_metadata(fmt: str) -> dict[str, str]:
    """``savefig(metadata=...)`` for ``fmt`` (``pdf``, ``png`` or ``svg``): the running
    stage's :func:`provenance_record` as JSON (a PNG text chunk, PDF ``Keywords``, SVG
    ``Description``)."""
    text = json.dumps(provenance_record(), sort_keys=True)
    if fmt == "png":
        return {PNG_PROVENANCE_KEY: text}
    return {"Keywords" if fmt == "pdf" else "Description": PROVENANCE_MARK + text}


def text_provenance_line(suffix: str) -> str | None:
    """The comment line a ``.md`` or ``.tex`` table ends with (:func:`provenance_record`
    of the running stage); None for other text files (CSV has no comment syntax)."""
    text = json.dumps(provenance_record(), sort_keys=True)
    if suffix == ".md":
        return f"<!-- {PROVENANCE_MARK}{text} -->\n"
    if suffix == ".tex":
        return f"% {PROVENANCE_MARK}{text}\n"
    return None


def _marked_json(text: str, path: Path) -> dict[str, Any]:
    start = text.rfind(PROVENANCE_MARK)
    if start < 0:
        raise ArtifactError(f"{path}: records no provenance (no {PROVENANCE_MARK.strip()!r})")
    try:
        record, _ = json.JSONDecoder().raw_decode(text[start + len(PROVENANCE_MARK):])
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{path}: unreadable provenance record ({exc})") from exc
    return record


def _pdf_keywords(data: bytes) -> str:
    """The ``/Keywords (...)`` literal string of a PDF's info dictionary, unescaped."""
    start = data.rfind(b"/Keywords (")
    if start < 0:
        return ""
    out, i, depth = bytearray(), start + len(b"/Keywords ("), 1
    while i < len(data):
        byte = data[i]
        if byte == 0x5C and i + 1 < len(data):  # backslash escape
            out.append(data[i + 1])
            i += 2
            continue
        depth += {0x28: 1, 0x29: -1}.get(byte, 0)
        if depth == 0:
            break
        out.append(byte)
        i += 1
    return out.decode("latin-1")


def read_provenance(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The provenance record a file carries, whatever its type.

    HDF5 artifacts (the ``provenance`` attribute), model files (``.pt``: the
    ``provenance`` entry), PNG (text chunk), PDF (``Keywords``), SVG
    (``Description``), Markdown and LaTeX tables (their last comment line).

    Raises:
        ArtifactError: missing file, a type that records none (CSV, JSON), or a
            file without a readable record.
    """
    p = Path(path)
    if not p.is_file():
        raise ArtifactError(f"{p}: missing file")
    suffix = p.suffix.lower()
    if suffix == ".h5":
        import h5py

        try:
            with h5py.File(p, "r") as h5:
                raw = h5.attrs.get("provenance")
        except OSError as exc:
            raise ArtifactError(f"{p}: unreadable HDF5 file ({exc})") from exc
        if raw is None:
            raise ArtifactError(f"{p}: HDF5 file without a provenance attribute")
        return json.loads(_decode_attr(raw))
    if suffix == ".pt":
        import torch

        payload = torch.load(p, map_location="cpu", weights_only=True)
        record = payload.get("provenance") if isinstance(payload, dict) else None
        if not isinstance(record, dict):
            raise ArtifactError(f"{p}: model file without a provenance entry")
        return record
    if suffix == ".png":
        from PIL import Image

        with Image.open(p) as image:
            text = image.info.get(PNG_PROVENANCE_KEY)
        if text is None:
            raise ArtifactError(f"{p}: PNG without a {PNG_PROVENANCE_KEY!r} text chunk")
        return json.loads(text)
    if suffix == ".pdf":
        return _marked_json(_pdf_keywords(p.read_bytes()), p)
    if suffix in (".svg", ".md", ".tex"):
        return _marked_json(p.read_text(encoding="utf-8", errors="replace"), p)
    raise ArtifactError(f"{p}: {suffix or 'this'} files record no provenance (only HDF5, "
                        ".pt, PNG, PDF, SVG, Markdown and LaTeX files do)")


#: errno values that mean "no room": a full file system, a full quota, a file too large.
_NO_ROOM = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


class DiskFullError(OSError):
    """An artifact could not be written for lack of space (ENOSPC, EDQUOT, EFBIG).

    Its message is one line naming the file, says nothing was written there and what
    to do; ``errno`` is that of the failed write.
    """


def _temporary_prefix(final: Path) -> str:
    return f".{final.name}.tmp."


def remove_stale_temporaries(path: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporaries an earlier, killed writer of ``path`` left beside it.

    :func:`atomic_output` removes its temporary file on any exception, but a job killed
    by SIGKILL (or a power loss) runs no cleanup: its ``.<name>.tmp.*`` file stays in the
    results folder. The stage CLI calls this for every output of a job before the job
    runs; one job owns its outputs (Snakemake runs at most one job per output at a
    time), so any such file is a dead writer's.

    Returns:
        The paths removed.
    """
    final = Path(path)
    removed = []
    with contextlib.suppress(FileNotFoundError, NotADirectoryError):
        for stale in final.parent.glob(f"{glob.escape(_temporary_prefix(final))}*"):
            if stale.is_file() or stale.is_symlink():
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()
                    removed.append(stale)
    return removed


def _no_room(exc: BaseException) -> int | None:
    """The errno of a "no space" failure anywhere in ``exc``'s chain, else None.

    libhdf5 and torch report a failed write as RuntimeError text (``errno = 28``,
    ``No space left on device``); Python's own writes raise OSError.
    """
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in _NO_ROOM:
            return exc.errno
        text = str(exc)
        if "No space left on device" in text or "errno = 28" in text:
            return errno.ENOSPC
        if "Disk quota exceeded" in text:
            return errno.EDQUOT
        exc = exc.__cause__ or exc.__context__  # type: ignore[assignment]
    return None


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success.

    On an exception the temporary file is removed and ``path`` is untouched; a full
    disk or quota (:data:`_NO_ROOM`, also as libhdf5's or torch's RuntimeError) is
    re-raised as one :class:`DiskFullError` naming ``path``. ``suffix`` defaults to the
    suffix of ``path`` (matplotlib picks the format from it).
    """
    final = Path(path)
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(
            prefix=_temporary_prefix(final),
            suffix=final.suffix if suffix is None else suffix,
            dir=final.parent,
        )
    except OSError as exc:
        if exc.errno in _NO_ROOM:
            raise _disk_full(final, exc.errno) from exc
        raise
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.replace(tmp, final)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        code = None if isinstance(exc, DiskFullError) else _no_room(exc)
        if code is not None:
            raise _disk_full(final, code) from exc
        raise


def _disk_full(final: Path, code: int) -> DiskFullError:
    return DiskFullError(code, f"{os.strerror(code)}: {final} was not written (nothing "
                               f"half-written left; free space on the file system of "
                               f"{final.parent} and rerun)")


def write_bytes(path: str | os.PathLike[str], data: bytes | memoryview) -> Path:
    """Write ``data`` to ``path`` atomically, flushed to disk before it is moved into place."""
    final = Path(path)
    with atomic_output(final) as tmp, open(tmp, "wb") as out:
        out.write(data)
        out.flush()
        os.fsync(out.fileno())
    return final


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


def _completed_provenance(provenance: Mapping[str, Any] | None) -> dict[str, Any]:
    """``provenance`` with every key of :func:`provenance_record` it lacks filled in."""
    prov = dict(provenance or {})
    record = provenance_record(prov["config"]) if "config" in prov else provenance_record()
    for key, value in record.items():
        prov.setdefault(key, value)
    return prov


def _artifact_image(kind: str, encoded: Mapping[str, Any], prov_text: str,
                    datasets: Mapping[str, np.ndarray]) -> bytes:
    """The bytes of the HDF5 artifact: format attributes, ``encoded`` attributes, the
    provenance JSON, the datasets (checksummed where possible) and the metadata digest."""
    import h5py

    records: dict[str, list[Any]] = {}
    # Built in memory (the core driver, no backing file) and written to disk in one Python
    # write: libhdf5 never writes to disk itself, so a full disk is a clean DiskFullError
    # (a failed write inside libhdf5 leaves it in a state that crashed the interpreter at
    # exit); the image has the layout a file written in place would have (same libver,
    # chunks and checksums: read_artifact cannot tell them apart).
    # libver v110+: superblock, object headers and chunk indexes carry checksums
    with h5py.File(f"pinnpce-{uuid.uuid4().hex}.h5", "w", driver="core", backing_store=False,
                   block_size=1 << 20, libver=("v110", "latest")) as h5:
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
        h5.flush()
        return h5.id.get_file_image()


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
        datasets: name -> array of any shape ``(*shape)`` and any dtype h5py stores;
            non-finite values are allowed (they are data).
        attrs: small metadata; non-scalars are stored as JSON strings.
        provenance: ``{"config": dict, "seed": int, ...}``; the rest of
            :func:`provenance_record` (git commit and dirty flag, the SHA-256 of
            the config's canonical JSON, versions, creation time) is added here.

    Returns:
        The final path.
    """
    prov = _completed_provenance(provenance)
    final = Path(path)
    encoded = {str(key): _encode_attr(value) for key, value in (attrs or {}).items()}
    clash = sorted(set(encoded) & set(_FORMAT_ATTRS))
    if clash:
        raise ValueError(f"write_artifact: attribute name(s) {clash} are reserved by the format")
    prov_text = json.dumps(prov, default=_json_default, sort_keys=True)
    image = _artifact_image(kind, encoded, prov_text, datasets)
    return write_bytes(final, image)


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


def _check_artifact_file(p: Path, kind: str, producer: str) -> None:
    """Raise ArtifactError unless ``p`` exists and is a regular file."""
    if not p.exists():
        raise ArtifactError(f"{p}: missing artifact of kind {kind!r}; run {producer}")
    if not p.is_file():
        raise ArtifactError(f"{p}: expected an HDF5 file of kind {kind!r} but found a "
                            f"directory or special file; remove it and run {producer}")


def _verified_contents(h5: Any, p: Path, kind: str, producer: str
                       ) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Datasets, attributes and provenance of the open ``h5`` file at ``p`` after checking its
    kind, its format version and (format >= 2) its metadata digest."""
    import h5py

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
    return datasets, attrs, provenance


def _check_datasets_and_config(p: Path, kind: str, producer: str, datasets: Mapping[str, Any],
                               provenance: Mapping[str, Any], required: Iterable[str],
                               expect_config: Mapping[str, Any] | None) -> None:
    """Raise ArtifactError when a ``required`` dataset is missing or the provenance config
    differs from ``expect_config``."""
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
    _check_artifact_file(p, kind, producer)
    try:
        with h5py.File(p, "r") as h5:
            datasets, attrs, provenance = _verified_contents(h5, p, kind, producer)
    except ArtifactError:
        raise
    except Exception as exc:  # h5py raises OSError, KeyError, RuntimeError, TypeError, ...
        raise ArtifactError(
            f"{p}: unreadable, truncated or corrupted HDF5 file ({exc}); delete it and rerun "
            f"{producer}"
        ) from exc
    _check_datasets_and_config(p, kind, producer, datasets, provenance, required, expect_config)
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
