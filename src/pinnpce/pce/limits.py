"""The size budget of :mod:`pinnpce.pce`: absurd requests are refused before allocation.

A builder computes the size of what it is asked for from its arguments alone (a
product of node counts, C(M+P, P), a convolution over Smolyak levels) and raises
:class:`~pinnpce.pce.PCEError` before it allocates anything when the size exceeds the
budget in force:

* ``max_points`` (default 10^7): the nodes of a quadrature rule (a Smolyak rule is
  counted before its shared nodes are merged: that is what the combination technique
  allocates), the terms of a multi-index set or basis (a hyperbolic set counts the
  total-degree set it is cut from), the degree + 1 of a univariate evaluation and the
  samples of :meth:`PolynomialChaos.sample`;
* ``max_bytes`` (default 2 GiB): one float64 array a builder allocates, e.g. the
  ``(n, n)`` table ψ_k(ξ_j) behind the Christoffel weights of an n-point Gauss rule
  (so n <= 16384 by default), the ``(N, M)`` nodes of a rule or the ``(*xi, degree + 1)``
  table of :meth:`OrthonormalFamily.evaluate`.

Raise (or lower) the budget for one block, e.g. a study that needs a bigger rule::

    with pce.limits.size_budget(max_points=10**8, max_bytes=16 * 2**30):
        rule = pce.gauss_rule(["legendre"] * 9, n=8)

(a context variable: restored on exit, private to the thread / asyncio task), or for
the whole process with :func:`set_size_budget`. Arrays handed in by the caller
(``values``, ``xi``) are not budgeted: they already exist.
"""

from __future__ import annotations

import contextvars
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .errors import PCEError

__all__ = [
    "DEFAULT_BUDGET",
    "SizeBudget",
    "check_bytes",
    "check_points",
    "current_budget",
    "set_size_budget",
    "size_budget",
]


@dataclass(frozen=True)
class SizeBudget:
    """The largest request a :mod:`pinnpce.pce` builder accepts.

    Attributes:
        max_points: nodes of a rule, terms of a basis, samples of one draw.
        max_bytes: bytes of one float64 array a builder allocates.
    """

    max_points: int
    max_bytes: int

    def __post_init__(self) -> None:
        for key in ("max_points", "max_bytes"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise PCEError(f"{key}: the size budget must be an int >= 1; got {value!r}")
            object.__setattr__(self, key, int(value))


#: The budget in force unless :func:`set_size_budget` or :func:`size_budget` changes it.
DEFAULT_BUDGET = SizeBudget(max_points=10**7, max_bytes=2 * 2**30)

_process_budget = DEFAULT_BUDGET
_block_budget: contextvars.ContextVar[SizeBudget | None] = contextvars.ContextVar(
    "pinnpce_pce_size_budget", default=None)


def current_budget() -> SizeBudget:
    """The budget in force here: the innermost :func:`size_budget` block, else the process's."""
    block = _block_budget.get()
    return _process_budget if block is None else block


def _replaced(max_points: int | None, max_bytes: int | None) -> SizeBudget:
    budget = current_budget()
    return SizeBudget(
        max_points=budget.max_points if max_points is None else max_points,
        max_bytes=budget.max_bytes if max_bytes is None else max_bytes,
    )


def set_size_budget(max_points: int | None = None, max_bytes: int | None = None) -> SizeBudget:
    """Set the process-wide budget (``None`` keeps a value); return the previous one.

    ``set_size_budget(**vars(DEFAULT_BUDGET))`` restores the default.
    """
    global _process_budget
    previous = _process_budget
    _process_budget = _replaced(max_points, max_bytes)
    return previous


@contextmanager
def size_budget(max_points: int | None = None, max_bytes: int | None = None
                ) -> Iterator[SizeBudget]:
    """Use another budget inside a ``with`` block (``None`` keeps the value in force)."""
    token = _block_budget.set(_replaced(max_points, max_bytes))
    try:
        yield current_budget()
    finally:
        _block_budget.reset(token)


def check_points(count: int, argument: str, what: str) -> None:
    """Raise :class:`PCEError` if ``count`` points/terms exceed ``max_points``.

    ``what`` names the object, e.g. ``"the tensor Gauss rule"``; ``argument`` the
    argument to lower.
    """
    limit = current_budget().max_points
    if count > limit:
        raise PCEError(
            f"{argument}: {what} would have {_count(count)} points/terms, above the size budget "
            f"max_points={limit:,}; lower {argument}, or raise the budget with "
            f"pinnpce.pce.limits.size_budget(max_points=...) (a with block) or "
            f"set_size_budget(...)"
        )


def check_bytes(n_values: int, argument: str, what: str) -> None:
    """Raise :class:`PCEError` if an array of ``n_values`` float64 exceeds ``max_bytes``."""
    limit = current_budget().max_bytes
    needed = 8 * int(n_values)
    if needed > limit:
        raise PCEError(
            f"{argument}: {what} needs {_gib(needed)} GiB ({_count(n_values)} float64), above "
            f"the size budget max_bytes={_gib(limit)} GiB; lower {argument}, or raise the budget "
            f"with pinnpce.pce.limits.size_budget(max_bytes=...) (a with block) or "
            f"set_size_budget(...)"
        )


def _count(value: int) -> str:
    return f"{value:,}" if value < 10**15 else f"{float(value):.3g}"


def _gib(n_bytes: int) -> str:
    return f"{n_bytes / 2**30:.3g}"
