"""Argument checks shared by the solvers: one-line :class:`SolverInputError` naming the argument.

Every public solver entry point turns what it is given into float64 arrays and sizes
here, so a wrong type, a NaN/inf, a negative or fractional size or an absurd grid is
refused with a message that starts with the argument's name, never a raw numpy/Python
exception from deep inside a step.

The grid budget: one state of a solver holds at most :data:`MAX_GRID_POINTS` points
(nx in 1D, n² in 2D), refused before any array is allocated.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

__all__ = ["MAX_GRID_POINTS", "SolverInputError", "check_choice", "check_grid_size",
           "check_non_negative_int", "check_parameter_bound", "check_positive_step", "finite_array",
           "float_array", "shown"]

#: Largest number of grid points of one solver state (nx in 1D, n² in 2D): 2^24.
MAX_GRID_POINTS = 2**24


class SolverInputError(ValueError):
    """Bad argument to a solver (the message names the argument and the fix)."""


def shown(value: Any) -> str:
    """A one-line repr of ``value`` for a message (at most 60 characters)."""
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."


def _integral(value: Any) -> bool:
    """A real integer value (int, numpy integer, or an integral finite float), not a bool."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    return math.isfinite(float(value)) and float(value) == int(value)


def check_grid_size(value: Any, name: str, minimum: int, *, even: bool = False,
                    dimensions: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (even where asked) whose ``dimensions``-th power
    fits :data:`MAX_GRID_POINTS`; SolverInputError naming ``name`` otherwise."""
    what = f"an even integer >= {minimum}" if even else f"an integer >= {minimum}"
    if not _integral(value) or int(value) < minimum or (even and int(value) % 2):
        raise SolverInputError(f"{name} must be {what}, got {shown(value)}")
    if int(value) ** dimensions > MAX_GRID_POINTS:
        raise SolverInputError(
            f"{name} = {int(value)} gives {int(value) ** dimensions} grid points, above the "
            f"solver budget of {MAX_GRID_POINTS} (pinnpce.solvers.arguments.MAX_GRID_POINTS)")
    return int(value)


def check_positive_step(value: Any, name: str = "dt") -> float:
    """``value`` as a finite float > 0; SolverInputError naming ``name`` otherwise."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or not (math.isfinite(float(value)) and float(value) > 0)):
        raise SolverInputError(f"{name} must be a positive number, got {shown(value)}")
    return float(value)


def check_non_negative_int(value: Any, name: str) -> int:
    """``value`` as an int >= 0 (e.g. a step count); SolverInputError naming ``name``."""
    if not _integral(value) or int(value) < 0:
        raise SolverInputError(f"{name} must be a non-negative integer, got {shown(value)}")
    return int(value)


def check_choice(value: Any, name: str, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of the strings ``choices``; SolverInputError naming ``name``."""
    if not isinstance(value, str) or value not in choices:
        raise SolverInputError(f"{name} must be one of {choices}, got {shown(value)}")
    return value


def float_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a float64 array ``(*shape)``, the shape of ``value``; SolverInputError
    naming ``name`` when it is not real numbers (None, a string, a ragged list, complex)."""
    if type(value) is np.ndarray and value.dtype == np.float64:  # the solvers' hot path
        return value
    if value is None or isinstance(value, str | bytes):
        raise SolverInputError(f"{name} must be real numbers, got {shown(value)}")
    try:
        array = np.asarray(value)
        if np.iscomplexobj(array) or array.dtype.kind not in "biuf":
            raise TypeError(f"got {shown(value)}")
        return array.astype(np.float64, copy=False)
    except (TypeError, ValueError) as err:
        raise SolverInputError(f"{name} must be real numbers ({' '.join(str(err).split())})"
                               ) from None


def finite_array(value: Any, name: str) -> np.ndarray:
    """:func:`float_array` ``(*shape)`` whose every entry is finite (an initial state,
    output times); SolverInputError naming ``name`` otherwise."""
    array = float_array(value, name)
    # a NaN/inf makes the sum NaN/inf (one pass, no temporary); only then (or on an
    # overflow of finite values) the exact check runs
    with np.errstate(over="ignore", invalid="ignore"):
        total = array.sum()
    if not math.isfinite(total) and not np.isfinite(array).all():
        raise SolverInputError(f"{name} must be finite, got {int(np.sum(~np.isfinite(array)))} "
                               "NaN/inf entries")
    return array


def check_parameter_bound(case: Any, nu_col: np.ndarray, name: str = "nu") -> np.ndarray:
    """``nu_col`` (B, 1) unchanged, after checking it exceeds the case's
    ``parameter_lower_bound`` (the :class:`~pinnpce.pdes.base.ParameterLowerBound`
    capability, e.g. a viscosity > 0) where the case declares one."""
    bound = getattr(case, "parameter_lower_bound", None)
    if type(bound) in (int, float) and nu_col.size and (nu_col <= bound).any():
        raise SolverInputError(
            f"{name} must be > {float(bound):g} for the {case.name} case (its "
            f"parameter_lower_bound), got min = {float(nu_col.min()):g}")
    return nu_col
