"""The working set of chance rows an SQP update linearises (``smpc.row_screening``).

Of the p = N·q tightened chance rows g(θ) ≤ 0 (eq. smpc_chance_tightened), the SQP of
:mod:`pinnpce.smpc.control.sqp` forms the Jacobian rows G_W (|W|, K) of a working set W
only: the rows with g > −τ at a linearised point, every row kept before in the same update
(W only grows within an update) and the rows of the warm working set. The QP then has the
rows W alone (the others are dropped from it, not given zero rows). The rules that keep
this exact (they use the exact g (p,) of every row, which every evaluation gives) are
stated in :func:`pinnpce.smpc.control.sqp.sqp_solve`; this module holds W, its growth and
the map between the QP's working-set indices over [G_W; I; −I] and those over [G; I; −I].
"""

from __future__ import annotations

import numpy as np

__all__ = ["RowScreen", "screening_tau"]


def screening_tau(tau: float | None) -> float | None:
    """``smpc.row_screening`` checked: τ > 0 as a float, or None for off (None or 0); any
    other value (negative, NaN, infinite) a one-line error naming the key."""
    if tau is not None and not (np.isfinite(tau) and float(tau) >= 0):
        raise ValueError(f"smpc.row_screening must be null, 0 (off) or a finite tau > 0, got {tau}")
    return float(tau) if tau else None


class RowScreen:
    """W ⊆ {0..p−1} of one SQP update, or all p rows when screening is off (τ None or 0).

    Args:
        n_rows: p, the number of chance rows.
        n_moves: K, the number of free moves (the bounds' indices follow the rows').
        tau: τ > 0 of the screening g > −τ (None or 0: off, every row linearised).
    """

    def __init__(self, n_rows: int, n_moves: int, tau: float | None) -> None:
        self.n_rows, self.n_moves = int(n_rows), int(n_moves)
        self.tau = screening_tau(tau)
        self.kept = np.ones(self.n_rows, dtype=bool) if self.tau is None \
            else np.zeros(self.n_rows, dtype=bool)

    @property
    def on(self) -> bool:
        """Whether rows are screened (τ > 0)."""
        return self.tau is not None

    def index(self) -> np.ndarray | None:
        """W (|W|,) ascending, or None when screening is off (all rows)."""
        return None if self.tau is None else np.flatnonzero(self.kept)

    def near_outside(self, rows: np.ndarray) -> np.ndarray:
        """Rows outside W with g > −τ: rows g (p,) -> mask (p,) (all False when off)."""
        if self.tau is None:
            return np.zeros(self.n_rows, dtype=bool)
        return ~self.kept & (np.asarray(rows) > -self.tau)

    def violated_outside(self, rows: np.ndarray) -> np.ndarray:
        """Rows outside W with g > 0: rows g (p,) -> mask (p,)."""
        return ~self.kept & (np.asarray(rows) > 0.0)

    def inactive_outside(self, rows: np.ndarray) -> bool:
        """Whether every row outside W is strictly inactive, g ≤ −τ < 0, at rows g (p,)."""
        return self.tau is None or bool(np.all(np.asarray(rows)[~self.kept] <= -self.tau))

    def grow(self, mask: np.ndarray) -> bool:
        """Add the rows of ``mask`` (p,) to W; whether W grew."""
        new = np.asarray(mask, dtype=bool) & ~self.kept
        self.kept |= new
        return bool(new.any())

    def safeguard(self, trial_rows: np.ndarray | None, worst: np.ndarray) -> np.ndarray | None:
        """Rule (b) of :func:`~pinnpce.smpc.control.sqp.sqp_solve` -> the rows to add (p,).

        Args:
            trial_rows: g (p,) at the line search's accepted trial (None: it failed).
            worst: (p,) each row's largest g over the trials evaluated.

        Returns:
            Where the search failed or ``trial_rows`` violates a row outside W, the mask
            (p,) of the rows outside W with g > −τ at some trial (to add before re-solving
            the QP at the same point); None where the step stands, or nothing is left to
            add (a true failure).
        """
        if self.tau is None:
            return None
        if trial_rows is not None and not self.violated_outside(trial_rows).any():
            return None
        add = self.near_outside(worst)
        if trial_rows is not None:
            add |= self.violated_outside(trial_rows)
        return add if add.any() else None

    def add_working_rows(self, working_set: np.ndarray | None) -> None:
        """Add the rows of a warm ``working_set`` (|W₀|,) over [G; I; −I] to W."""
        if self.tau is None or working_set is None:
            return
        ws = np.asarray(working_set, dtype=np.int64).reshape(-1)
        self.kept[ws[(ws >= 0) & (ws < self.n_rows)]] = True

    def restrict(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(g_W (|W|,), g outside W (p − |W|,)) of rows g (p,)."""
        if self.tau is None:
            return rows, rows[:0]
        return rows[self.kept], rows[~self.kept]

    def to_qp(self, working_set: np.ndarray | None) -> np.ndarray | None:
        """``working_set`` (|W₀|,) over [G; I; −I] -> the same over [G_W; I; −I] (rows
        outside W dropped)."""
        if self.tau is None or working_set is None:
            return working_set
        ws = np.asarray(working_set, dtype=np.int64).reshape(-1)
        position = np.cumsum(self.kept) - 1
        rows = ws[(ws >= 0) & (ws < self.n_rows)]
        rows = position[rows[self.kept[rows]]]
        bounds = ws[ws >= self.n_rows] - self.n_rows + int(self.kept.sum())
        return np.concatenate([rows, bounds]).astype(np.int64)

    def from_qp(self, working_set: np.ndarray) -> np.ndarray:
        """A QP's ``working_set`` (|W₀|,) over [G_W; I; −I] -> the same over [G; I; −I]."""
        if self.tau is None:
            return working_set
        ws = np.asarray(working_set, dtype=np.int64).reshape(-1)
        index = np.flatnonzero(self.kept)
        rows = index[ws[ws < index.size]]
        bounds = ws[ws >= index.size] - index.size + self.n_rows
        return np.concatenate([rows, bounds]).astype(np.int64)
