"""Argument checks shared by the modules of :mod:`pinnpce.pce` (one message format)."""

from __future__ import annotations

import numpy as np

from .errors import PCEError

__all__ = ["as_float64", "as_generator", "require_finite", "require_int"]


def require_int(value: object, argument: str, minimum: int, what: str) -> int:
    """Return ``value`` as an int if it is an integer (not a bool) >= ``minimum``.

    Raises:
        PCEError: ``"<argument>: <what> must be an int >= <minimum>; got <value>"``.
    """
    if (isinstance(value, bool) or not isinstance(value, int | np.integer)
            or int(value) < minimum):
        raise PCEError(f"{argument}: {what} must be an int >= {minimum}; got {_short(value)}")
    return int(value)


def as_float64(value: object, argument: str, expected: str) -> np.ndarray:
    """``value`` as a float64 array; ``expected`` describes the shape, e.g. ``"(n, M=2)"``.

    Raises:
        PCEError: ``value`` is not numeric (strings, objects), complex (the imaginary
            part would be dropped) or a ragged nested list.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value  # the common case, without the checks below
    try:
        raw = np.asarray(value)
        if raw.dtype.kind == "c":
            raise PCEError(
                f"{argument}: expected a real array of shape {expected}; got complex values "
                f"(the imaginary part would be dropped): pass the real part (np.real) or the "
                f"modulus explicitly"
            )
        if value is None or (raw.dtype.kind == "O" and any(x is None for x in raw.ravel())):
            raise PCEError(f"{argument}: expected a numeric array of shape {expected}; got None "
                           f"where numbers belong")
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        if isinstance(exc, PCEError):
            raise
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "inhomogeneous" in text or "sequence" in text:
            text = ("got ragged nested sequences (rows of unequal length); pad or stack them "
                    "into a rectangular array")
        elif "complex" in text:
            text = "got complex values: pass the real part (np.real) explicitly"
        raise PCEError(f"{argument}: expected a numeric array of shape {expected}; {text}"
                       ) from None
    return array


def require_finite(array: np.ndarray, argument: str, fix: str) -> None:
    """Raise :class:`PCEError` if ``array (*shape)`` holds NaN/inf: the count and the first index.

    ``fix`` ends the message, e.g. ``"fix the model evaluations at those nodes"``.
    """
    finite = np.isfinite(array)
    if finite.all():
        return
    bad = int(array.size - np.count_nonzero(finite))
    first = np.unravel_index(int(np.argmin(finite.ravel())), array.shape)
    where = f"index {tuple(int(i) for i in first)}"
    if array.ndim:
        where += f" (node {int(first[0])})"
    raise PCEError(
        f"{argument}: {bad} non-finite entr{'y' if bad == 1 else 'ies'} (NaN/inf); the first "
        f"is at {where}; {fix}"
    )


def as_generator(rng: object, argument: str = "rng") -> np.random.Generator:
    """``rng`` (a ``numpy.random.Generator``, a non-negative int seed, a SeedSequence, a
    BitGenerator or ``None``) as a Generator.

    Raises:
        PCEError: anything else (a string, a float, a negative seed).
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, int | np.integer) and not isinstance(rng, bool)
                       and int(rng) >= 0) or isinstance(rng, np.random.SeedSequence
                                                         | np.random.BitGenerator):
        return np.random.default_rng(rng)  # type: ignore[arg-type]
    raise PCEError(
        f"{argument}: expected a numpy.random.Generator, a non-negative int seed or None; "
        f"got {_short(rng)}"
    )


def _short(value: object) -> str:
    text = repr(value).replace("\n", " ")
    return text if len(text) <= 80 else text[:77] + "..."
