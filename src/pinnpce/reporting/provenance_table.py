"""``results/tables/provenance.{md,csv}``: where every file of a run came from.

One row per file, read from the file itself (:func:`pinnpce.io.read_provenance`):
the git commit it was made from and whether the tree was dirty, the SHA-256 of
the canonical JSON of the params its rule was given (equal hashes, equal
params), the versions of torch, numpy, scipy, cvxpy and snakemake, and when it
was written. The CSV is shown in ``snakemake --report`` (category Provenance).
A file that records no provenance (written before it was recorded) gets
``none recorded`` and the rule to rerun is its own.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

from pinnpce.io import ArtifactError, read_provenance
from pinnpce.reporting.formatting import csv_text, markdown_table, write_text

__all__ = ["PROVENANCE_COLUMNS", "RECORDED_SUFFIXES", "provenance_rows",
           "write_provenance_table"]

#: Packages whose versions get a column (every record holds more: pinnpce, h5py).
VERSION_COLUMNS = ("torch", "numpy", "scipy", "cvxpy", "snakemake")
PROVENANCE_COLUMNS = ("file", "git_commit", "git_dirty", "config_sha256", *VERSION_COLUMNS,
                      "created")
#: File types that carry a provenance record (CSV and JSON have no place for one).
RECORDED_SUFFIXES = (".h5", ".pt", ".png", ".pdf", ".svg", ".md", ".tex")


def _dirty_text(value: object) -> str:
    return {True: "dirty", False: "clean"}.get(value, "unknown")  # type: ignore[arg-type]


def provenance_rows(paths: Iterable[str | os.PathLike[str]]) -> list[dict[str, str]]:
    """One row per file of ``paths`` with a :data:`RECORDED_SUFFIXES` suffix, in order.

    Columns: :data:`PROVENANCE_COLUMNS`; ``git_commit`` is the full 40-digit hash
    (``unknown`` outside a git checkout), ``config_sha256`` the full hash (``—``
    for a file made without params, e.g. this table).
    """
    rows = []
    for raw in paths:
        path = Path(raw)
        if path.suffix.lower() not in RECORDED_SUFFIXES:
            continue
        row = {"file": str(path)}
        try:
            record = read_provenance(path)
        except ArtifactError:
            rows.append(row | {column: "none recorded" for column in PROVENANCE_COLUMNS[1:]})
            continue
        versions = record.get("versions") or {}
        row |= {
            "git_commit": str(record.get("git_commit") or record.get("git_revision")
                              or "unknown"),
            "git_dirty": _dirty_text(record.get("git_dirty")),
            "config_sha256": str(record.get("config_sha256") or "—"),
            **{name: str(versions.get(name, "—")) for name in VERSION_COLUMNS},
            "created": str(record.get("created", "—")),
        }
        rows.append(row)
    return rows


def write_provenance_table(paths: Sequence[str | os.PathLike[str]], md: str | os.PathLike[str],
                           csv: str | os.PathLike[str]) -> list[dict[str, str]]:
    """Write the provenance rows of ``paths`` as Markdown (``md``) and CSV (``csv``).

    The Markdown shortens the hashes to 12 digits; the CSV keeps them whole.
    Returns the rows.
    """
    rows = provenance_rows(paths)
    short = [{**row, "git_commit": row["git_commit"][:12],
              "config_sha256": row["config_sha256"][:12]} for row in rows]
    commits = sorted({(row["git_commit"], row["git_dirty"]) for row in rows})
    summary = ", ".join(f"`{commit[:12]}` ({dirty})" for commit, dirty in commits) or "—"
    lines = ["# Provenance of every file of this run", "",
             f"Made from git commit(s): {summary}. `config_sha256`: SHA-256 of the canonical "
             "JSON of the params the file's rule was given (equal hashes, equal params).", "",
             markdown_table(list(PROVENANCE_COLUMNS),
                            [[row[column] for column in PROVENANCE_COLUMNS] for row in short]),
             ""]
    write_text(md, "\n".join(lines))
    write_text(csv, csv_text(PROVENANCE_COLUMNS,
                             [[row[column] for column in PROVENANCE_COLUMNS] for row in rows]))
    return rows
