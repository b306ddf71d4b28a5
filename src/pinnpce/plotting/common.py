"""Shared plotting machinery: the Agg backend, atomic saving, artifact reading, time lookup.

Every figure function of :mod:`pinnpce.plotting` reads artifacts through
:func:`load` (so a missing artifact raises :class:`pinnpce.io.ArtifactError`
naming the path and the rule to run) and writes through :func:`save_figure`
(PDF and PNG, each atomically via :func:`pinnpce.io.atomic_output`).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pinnpce.io import (  # noqa: E402
    Artifact,
    ArtifactError,
    atomic_output,
    figure_metadata,
    read_artifact,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "PathLike", "component_index", "first_present", "load", "nearest_time_indices",
    "new_figure", "save_figure", "scalar_attr", "times_in_grid", "unavailable",
    "PRIMARY_COLOR", "SECONDARY_COLOR", "TERTIARY_COLOR", "REFERENCE_COLOR",
]

LOGGER = logging.getLogger("pinnpce")

PathLike = str | os.PathLike[str]

#: The paper's inset colours: state on the primary axis in blue, error in orange.
PRIMARY_COLOR = "tab:blue"
SECONDARY_COLOR = "tab:orange"
TERTIARY_COLOR = "tab:green"
REFERENCE_COLOR = "black"

plt.rcParams.update({
    "figure.dpi": 100, "savefig.dpi": 150, "font.size": 9, "axes.titlesize": 9,
    "axes.labelsize": 9, "legend.fontsize": 8, "xtick.labelsize": 8, "ytick.labelsize": 8,
    "pdf.fonttype": 42,
})


def load(path: PathLike, kind: str, required: Iterable[str] = ()) -> Artifact:
    """Read an artifact, checking its kind and the datasets the figure needs."""
    return read_artifact(path, kind, required=tuple(required))


def new_figure(width: float = 6.4, height: float = 4.0, **subplots: Any) -> tuple[Figure, Any]:
    """A figure and its axes (``plt.subplots`` with ``constrained_layout``)."""
    return plt.subplots(figsize=(width, height), layout="constrained", **subplots)


def save_figure(fig: Figure, outputs: Sequence[PathLike]) -> list[Path]:
    """Save ``fig`` to every path in ``outputs`` (format from the suffix), atomically, and close it.

    Each file records its provenance in its metadata (:func:`pinnpce.io.figure_metadata`).

    Raises:
        ValueError: no output path, or a suffix other than ``.pdf``/``.png``/``.svg``.
    """
    if not outputs:
        raise ValueError("save_figure: give at least one output path (.pdf and/or .png)")
    written = []
    try:
        for out in outputs:
            path = Path(out)
            if path.suffix not in (".pdf", ".png", ".svg"):
                raise ValueError(f"figure output {path}: suffix must be .pdf, .png or .svg")
            with atomic_output(path) as tmp:
                fig.savefig(tmp, format=path.suffix[1:],
                            metadata=figure_metadata(path.suffix[1:]))
            written.append(path)
            # The first save placed the axes (constrained layout); later formats keep
            # those positions instead of solving the layout again.
            fig.set_layout_engine("none")
    finally:
        plt.close(fig)
    return written


def nearest_time_indices(t: np.ndarray, times: Sequence[float], source: Path) -> list[int]:
    """Indices of the grid times nearest to ``times`` (each must lie within the grid).

    ``t``: ``(nt,)`` the artifact's increasing time grid; returns one index per time.

    Raises:
        ArtifactError: a requested time outside [t_0, t_end] of the artifact at ``source``.
    """
    t = np.asarray(t, dtype=np.float64)
    span = t[-1] - t[0]
    tolerance = 0.5 * span / max(len(t) - 1, 1)
    indices = []
    for time in times:
        if time < t[0] - tolerance or time > t[-1] + tolerance:
            raise ArtifactError(
                f"{source}: requested time t = {time} is outside the artifact's grid "
                f"[{t[0]:g}, {t[-1]:g}]; change the figure's times or the case's grid"
            )
        indices.append(int(np.argmin(np.abs(t - time))))
    return indices


def component_index(artifact: Artifact, name: str) -> int:
    """Position of field component ``name`` in the artifact's ``components`` attribute."""
    components = list(artifact.attrs.get("components", ["u"]))
    if name not in components:
        raise ArtifactError(
            f"{artifact.path}: artifact has components {components}, not {name!r}"
        )
    return components.index(name)


def times_in_grid(t: np.ndarray, times: Sequence[float], source: Path) -> list[float]:
    """The requested ``times`` that lie in [t_0, t_end] of the artifact; the others are dropped
    with a warning (a config may shorten the horizon). If none is left, three evenly spaced
    times in (t_0, t_end] are used instead (also with a warning). ``t``: ``(nt,)`` the
    artifact's increasing time grid."""
    t = np.asarray(t, dtype=np.float64)
    tolerance = 0.5 * (t[-1] - t[0]) / max(len(t) - 1, 1)
    kept = [float(x) for x in times if t[0] - tolerance <= x <= t[-1] + tolerance]
    if len(kept) < len(times):
        LOGGER.warning("%s: times %s lie outside the grid [%g, %g]; showing %s", source,
                       [x for x in times if x not in kept], t[0], t[-1], kept or "three others")
    if not kept:
        kept = [float(t[0] + (t[-1] - t[0]) * k / 3.0) for k in (1, 2, 3)]
    return kept


def first_present(artifact: Artifact, names: Sequence[str]) -> str | None:
    """The first of ``names`` that is a dataset of ``artifact`` (``None`` if none is)."""
    for name in names:
        if name in artifact.datasets:
            return name
    return None


def scalar_attr(artifact: Artifact, name: str) -> float | None:
    """A finite numeric attribute or 0-d/1-element dataset ``name`` of ``artifact``, else None."""
    value: Any = artifact.attrs.get(name)
    if value is None and name in artifact.datasets and np.size(artifact.datasets[name]) == 1:
        value = np.asarray(artifact.datasets[name]).reshape(())
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if np.isfinite(number) else None


def unavailable(ax: Any, message: str, source: PathLike | None = None) -> None:
    """Mark ``ax`` as not drawn: the panel states what is missing (also logged as a warning)."""
    text = message if source is None else f"{message}\n({source})"
    LOGGER.warning("figure panel not drawn: %s", text.replace("\n", " "))
    ax.text(0.5, 0.5, "not available:\n" + text, ha="center", va="center", wrap=True,
            transform=ax.transAxes, fontsize=7, color="0.35")
    ax.set_xticks([])
    ax.set_yticks([])
