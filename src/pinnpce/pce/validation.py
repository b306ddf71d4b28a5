"""Argument checks shared by the modules of :mod:`pinnpce.pce` (one message format)."""

from __future__ import annotations

import numpy as np

from .errors import PCEError

__all__ = ["as_float64", "require_int"]


def require_int(value: object, argument: str, minimum: int, what: str) -> int:
    """Return ``value`` as an int if it is an integer (not a bool) >= ``minimum``.

    Raises:
        PCEError: ``"<argument>: <what> must be an int >= <minimum>; got <value>"``.
    """
    if (isinstance(value, bool) or not isinstance(value, int | np.integer)
            or int(value) < minimum):
        raise PCEError(f"{argument}: {what} must be an int >= {minimum}; got {value!r}")
    return int(value)


def as_float64(value: object, argument: str, expected: str) -> np.ndarray:
    """``value`` as a float64 array; ``expected`` describes the shape, e.g. ``"(n, M=2)"``.

    Raises:
        PCEError: ``value`` is not numeric (strings, objects) or is a ragged nested list.
    """
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        text = str(exc)
        if "inhomogeneous" in text or "sequence" in text:
            text = ("got ragged nested sequences (rows of unequal length); pad or stack them "
                    "into a rectangular array")
        raise PCEError(f"{argument}: expected a numeric array of shape {expected}; {text}"
                       ) from None
