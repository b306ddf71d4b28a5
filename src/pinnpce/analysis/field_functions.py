"""Field functions ξ ↦ w(·, ξ) on a grid, and the sub-grids the Monte Carlo runs use.

A *field function* maps standard variables ``xi (n, M)`` to fields
``(n, n_comp, nt, *space)`` on a fixed output grid. Every analysis routine
takes one, so it runs equally on a closed form, a reference solver or a
trained PINN.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from pinnpce.analysis.spacetime_norms import AnalysisError

__all__ = [
    "FieldFunction",
    "component_indices",
    "reference_field_function",
    "select_components",
    "strided_grid",
    "subsample",
    "surrogate_components_function",
    "surrogate_field_function",
]

FieldFunction = Callable[[np.ndarray], np.ndarray]

_AXES = ("t", "x", "y", "z")


def reference_field_function(case: Any, grid: Mapping[str, np.ndarray],
                             settings: Any) -> FieldFunction:
    """ξ ``(n, M)`` -> reference solution ``(n, n_comp, nt, *space)`` (uncontrolled, float64).

    Uses :func:`pinnpce.solvers.reference_solution` with ν = case.parameter(ξ[:, 0]) and
    ``settings`` (:class:`pinnpce.solvers.ReferenceSettings` or the complete
    ``reference`` section).
    """
    from pinnpce.solvers import reference_solution

    def field(xi: np.ndarray) -> np.ndarray:
        xi = np.asarray(xi, dtype=np.float64).reshape(len(xi), -1)
        nu = case.parameter.from_standard(xi[:, 0])
        return np.asarray(reference_solution(case, nu, grid, settings), dtype=np.float64)

    return field


def surrogate_field_function(surrogate: Any, grid: Mapping[str, np.ndarray]) -> FieldFunction:
    """ξ ``(n, M)`` -> ``surrogate.evaluate(grid, xi)`` as float64 ``(n, n_comp, nt, *space)``."""

    def field(xi: np.ndarray) -> np.ndarray:
        xi = np.asarray(xi, dtype=np.float64).reshape(len(xi), -1)
        return np.asarray(surrogate.evaluate(grid, xi), dtype=np.float64)

    return field


def surrogate_components_function(surrogate: Any, grid: Mapping[str, np.ndarray],
                                  components: Sequence[int]) -> FieldFunction:
    """ξ ``(b, 1)`` -> PINN ``(b, len(components), nt, *space)`` on ``grid`` (float64).

    Without the pressure among ``components``, the raw network outputs
    (``surrogate.evaluate_points``) are used: the same values as ``evaluate`` for those
    components, without the pressure gauge's 32^d evaluation per (ξ, t).
    """
    case = surrogate.case
    comp = list(components)
    p = case.components.index("p") if "p" in case.components else None
    if p is not None and p in comp:
        return lambda xi: surrogate.evaluate(grid, xi)[:, comp]
    t = np.asarray(grid["t"], dtype=np.float64)
    space = [np.asarray(grid[n], dtype=np.float64) for n in case.space_names]

    def fn(xi: np.ndarray) -> np.ndarray:
        xi = np.asarray(xi, dtype=np.float64).reshape(-1)
        mesh = np.meshgrid(xi, t, *space, indexing="ij")  # C order (ξ, t, x[, y])
        points = np.stack([m.reshape(-1) for m in (*mesh[2:], mesh[1], mesh[0])], axis=1)
        values = surrogate.evaluate_points(points).reshape(*mesh[0].shape, -1)
        return np.moveaxis(values, -1, 1)[:, comp]

    return fn


def component_indices(components: Sequence[str], wanted: Sequence[str]) -> list[int]:
    """Positions of ``wanted`` in ``components`` (error names the missing one)."""
    missing = [c for c in wanted if c not in components]
    if missing:
        raise AnalysisError(f"components {missing} not among the field's {list(components)}")
    return [list(components).index(c) for c in wanted]


def select_components(field_fn: FieldFunction, indices: Sequence[int]) -> FieldFunction:
    """The field function restricted to the components at ``indices`` (axis 1)."""
    idx = list(indices)

    def field(xi: np.ndarray) -> np.ndarray:
        return field_fn(xi)[:, idx]

    return field


def strided_grid(grid: Mapping[str, np.ndarray], strides: Mapping[str, int]
                 ) -> tuple[dict[str, np.ndarray], tuple[np.ndarray, ...]]:
    """Every ``strides[axis]``-th point of each axis (t keeps its last point, T).

    Args:
        grid: ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}``.
        strides: e.g. ``{"t": 2, "x": 4}``; missing axes keep every point. A
            spatial stride must divide the axis length so the sub-grid stays a
            uniform periodic grid.

    Returns:
        The sub-grid and the index arrays (one per axis, in grid order t, x, y).
    """
    unknown = sorted(set(strides) - set(grid))
    if unknown:
        raise AnalysisError(f"validate.mc_stride: unknown axes {unknown}; grid axes {list(grid)}")
    sub: dict[str, np.ndarray] = {}
    index: list[np.ndarray] = []
    for name in _AXES:
        if name not in grid:
            continue
        axis = np.asarray(grid[name])
        step = int(strides.get(name, 1))
        if step < 1:
            raise AnalysisError(f"validate.mc_stride.{name}: must be >= 1, got {step}")
        idx = np.arange(0, axis.size, step)
        if name == "t" and idx[-1] != axis.size - 1:
            idx = np.append(idx, axis.size - 1)
        elif name != "t" and axis.size % step:
            raise AnalysisError(
                f"validate.mc_stride.{name}={step} must divide the grid's n{name}={axis.size}"
            )
        sub[name] = axis[idx]
        index.append(idx)
    return sub, tuple(index)


def subsample(values: np.ndarray, index: tuple[np.ndarray, ...]) -> np.ndarray:
    """``values (..., nt, *space)`` restricted to the sub-grid ``index`` of :func:`strided_grid`."""
    v = np.asarray(values)
    lead = v.ndim - len(index)
    if lead < 0:
        raise AnalysisError(f"values: shape {v.shape} has fewer axes than the grid ({len(index)})")
    return v[(Ellipsis, *np.ix_(*index))] if lead else v[np.ix_(*index)]
