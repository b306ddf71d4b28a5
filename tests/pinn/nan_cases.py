"""A PDE case wrapper whose residual turns NaN: the trainers' NaN guards are tested with it."""

from __future__ import annotations


class NaNResidualFrom:
    """A case whose residual turns NaN from its ``at``-th evaluation on (one per step of a
    first-order phase)."""

    def __init__(self, case, at: int) -> None:
        self._case, self.at, self.calls = case, at, 0

    def __getattr__(self, name):
        return getattr(self._case, name)

    def residual(self, d, nu, forcing=0.0):
        self.calls += 1
        r = self._case.residual(d, nu, forcing)
        return tuple(x * float("nan") for x in r) if self.calls >= self.at else r
