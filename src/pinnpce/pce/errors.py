"""The single error type of :mod:`pinnpce.pce`."""

from __future__ import annotations

__all__ = ["PCEError"]


class PCEError(ValueError):
    """Bad input to the polynomial-chaos engine.

    Every message names the offending argument, what is wrong with it and how
    to fix it, on one line: line breaks in the message (e.g. from the repr of an
    array argument) are folded into single spaces.
    """

    def __init__(self, message: object = "") -> None:
        super().__init__(" ".join(str(message).split()))
