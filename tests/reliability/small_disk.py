"""A small tmpfs mounted over a test folder: the full disk of the storage-fault tests.

Mounting needs root; without it the test is skipped (not failed), with the reason."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest


@contextmanager
def small_tmpfs(folder: Path, size: str) -> Iterator[Path]:
    """Mount a tmpfs of ``size`` (mount's syntax, e.g. ``"16k"``) over ``folder`` for the
    block, unmounted on exit; ``pytest.skip`` where it cannot be mounted."""
    mount = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                           capture_output=True, text=True)
    if mount.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {mount.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)


def remount(folder: Path, size: str) -> None:
    """Give the tmpfs over ``folder`` a new ``size`` (the fault gone: room again)."""
    subprocess.run(["mount", "-o", f"remount,size={size}", str(folder)], check=True)
