"""Multivariate orthonormal polynomial bases Ψ_α(ξ) = Π_i ψ^{(i)}_{α_i}(ξ_i).

With independent standard variables and orthonormal univariate families,
E[Ψ_α Ψ_β] = δ_αβ (the basis of eq. pce).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import PCEError
from .families import OrthonormalFamily, resolve_families
from .multi_index import check_q, hyperbolic_indices, total_degree_indices
from .validation import as_float64

__all__ = ["Basis", "check_xi", "total_degree"]


@dataclass(frozen=True)
class Basis:
    """A set of multivariate orthonormal polynomials.

    Attributes:
        multi_indices: ``(N_P, M)`` int64 exponents α, one row per term.
        families: the M univariate families.
    """

    multi_indices: np.ndarray
    families: tuple[OrthonormalFamily, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "families", resolve_families(self.families))
        try:
            alpha = np.asarray(self.multi_indices)
        except (TypeError, ValueError):
            raise PCEError(
                f"multi_indices: expected a rectangular integer array (N_P, M={len(self.families)}"
                f"); got ragged nested sequences (rows of unequal length): give every row M "
                f"exponents"
            ) from None
        if alpha.ndim != 2 or alpha.shape[0] < 1 or alpha.shape[1] != len(self.families):
            raise PCEError(
                f"multi_indices: expected shape (N_P >= 1, M={len(self.families)}), one column "
                f"per family; got {alpha.shape}"
            )
        if not np.issubdtype(alpha.dtype, np.integer) or np.any(alpha < 0):
            raise PCEError("multi_indices: exponents must be non-negative integers")
        object.__setattr__(self, "multi_indices", alpha.astype(np.int64))

    @classmethod
    def from_multi_indices(
        cls, families: str | Sequence[str | OrthonormalFamily], multi_indices: np.ndarray
    ) -> Basis:
        """Basis of the given families and exponents ``multi_indices (N_P, M)``.

        Raises:
            PCEError: unknown families, or exponents that are not a rectangular array of
                non-negative integers with one column per family.
        """
        return cls(multi_indices=multi_indices, families=resolve_families(families))

    def __len__(self) -> int:
        return int(self.multi_indices.shape[0])

    @property
    def dimension(self) -> int:
        """Number of stochastic dimensions M."""
        return int(self.multi_indices.shape[1])

    @property
    def order(self) -> int:
        """Largest total degree max_α |α|."""
        return int(self.multi_indices.sum(axis=1).max())

    @property
    def family_names(self) -> tuple[str, ...]:
        """The family names, one per dimension."""
        return tuple(f.name for f in self.families)

    @property
    def zero_index(self) -> int | None:
        """Row of α = 0 (whose coefficient is the mean), or ``None`` if absent."""
        rows = np.flatnonzero(self.multi_indices.sum(axis=1) == 0)
        return int(rows[0]) if rows.size else None

    def evaluate(self, xi: np.ndarray) -> np.ndarray:
        """All Ψ_α at a batch of standard variables.

        Args:
            xi: ``(n, M)`` points (``(n,)`` is accepted when M = 1).

        Returns:
            ``(n, N_P)`` float64, entry [j, a] = Ψ_{α_a}(ξ_j).

        Raises:
            PCEError: wrong shape, non-finite ξ, ξ outside a family's support, or
                Ψ_α overflowing float64 (|ξ| astronomically large for a Hermite family).
        """
        points = check_xi(xi, self.families)
        psi = np.ones((points.shape[0], len(self)), dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore"):
            for dim, fam in enumerate(self.families):
                exponents = self.multi_indices[:, dim]
                table = fam.evaluate(points[:, dim], int(exponents.max()))
                psi *= table[:, exponents]
        if not np.isfinite(psi).all():
            rows = ~np.isfinite(psi).all(axis=1)
            raise PCEError(
                f"xi: Ψ_α overflows float64 at {int(rows.sum())} point(s) (largest |xi| = "
                f"{float(np.abs(points[rows]).max()):.6g}) for order {self.order}; such ξ have "
                f"negligible probability: clip or drop them"
            )
        return psi


def check_xi(xi: np.ndarray, families: Sequence[OrthonormalFamily], argument: str = "xi"
             ) -> np.ndarray:
    """Validate standard variables ``xi (n, M)`` against the families' supports; return float64."""
    dimension = len(families)
    points = as_float64(xi, argument, f"(n, M={dimension})")
    if points.ndim == 1 and dimension == 1:
        points = points[:, None]
    if points.ndim != 2 or points.shape[1] != dimension:
        raise PCEError(
            f"{argument}: expected shape (n, M={dimension}), one column per family "
            f"{[f.name for f in families]}; got {points.shape}"
        )
    for dim, fam in enumerate(families):
        fam.check_support(points[:, dim], argument=argument, dimension=dim)
    return points


def total_degree(
    families: str | Sequence[str | OrthonormalFamily], order: int, q: float = 1.0
) -> Basis:
    """Total-degree basis A_{M,P} (eq. number_of_terms: N_P = C(M+P, P)), or hyperbolic if q < 1.

    Args:
        families: one family name per dimension, e.g. ``["legendre"]``.
        order: highest total degree P.
        q: q-norm of the hyperbolic truncation, 0 < q <= 1.

    Raises:
        PCEError: unknown families, a bad order or q, or C(M+P, P) terms above the size
            budget (:mod:`pinnpce.pce.limits`), refused before any term is built.
    """
    fams = resolve_families(families)
    q = check_q(q)
    if q == 1.0:
        alpha = total_degree_indices(len(fams), order)
    else:
        alpha = hyperbolic_indices(len(fams), order, q)
    return Basis(multi_indices=alpha, families=fams)
