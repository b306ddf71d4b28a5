"""One input check the SMPC problem builders and the measurement models share."""

from __future__ import annotations

import numpy as np

__all__ = ["real_array"]


def real_array(value: object, argument: str, expected: str) -> np.ndarray:
    """``value`` as a float64 array, or a one-line ValueError naming ``argument``.

    Refuses what numpy would turn into garbage: complex values (the imaginary part
    would be dropped), None, strings, ragged nested lists. ``expected`` is the shape in
    words, e.g. ``"(q, n)"``; returns the float64 array of ``value``'s own shape
    (``np.shape(value)``, which the caller then checks against ``expected``).
    """
    try:
        raw = np.asarray(value)
        if raw.dtype.kind in "cUSV" or value is None or (
                raw.dtype.kind == "O" and any(x is None or isinstance(x, complex | str)
                                              for x in raw.ravel())):
            raise TypeError(f"got {raw.dtype.name if raw.dtype.kind != 'O' else 'objects'}")
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "inhomogeneous" in text or "sequence" in text:
            text = "got ragged nested sequences (rows of unequal length)"
        raise ValueError(f"{argument}: expected real numbers of shape {expected}; {text}"
                         ) from None
