"""The polynomial-chaos expansion of a field and its moments.

w_P(ξ) = Σ_α c_α Ψ_α(ξ) (eq. pinn_pce_surrogate) with orthonormal Ψ_α, so

* mean     μ = c_0                                   (eq. smpc_mean_dyn)
* variance σ² = Σ_{α≠0} c_α²
* covariance of the flattened field Σ = Σ_{α≠0} c_α c_αᵀ  (eq. smpc_cov_dyn)
* Sobol indices (Sudret 2008): S_i = Σ_{α ∈ A_i} c_α² / σ² with A_i the α
  whose only non-zero exponent is α_i; total S_i^T = Σ_{α_i > 0} c_α² / σ².

The object only evaluates and takes moments; the fitters live in
:mod:`pinnpce.pce.projection`.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from .basis import Basis
from .errors import PCEError
from .families import resolve_families
from .limits import check_bytes, check_points
from .validation import as_float64, as_generator, require_int

__all__ = ["ARTIFACT_KIND", "PolynomialChaos"]

#: Artifact kind written by :meth:`PolynomialChaos.save`.
ARTIFACT_KIND = "polynomial_chaos"

#: Largest covariance matrix :meth:`PolynomialChaos.cov` allocates by default (16 GiB).
COV_MAX_BYTES = 16 * 2**30

#: :meth:`PolynomialChaos.sobol` treats Var <= SOBOL_VARIANCE_FLOOR · max(c_0², tiny) as zero.
#: A field whose node values vary by less than ~1e-14 |c_0| (about 45 ulp) is constant to
#: the precision of its values: projecting a constant c leaves c_α ~ c·ε·sqrt(N_s)·|Ψ_α|
#: (ε = 2.2e-16), a variance of 1e-32..1e-29 c² for the rules in use, and the ratios of
#: such noise are not Sobol indices.
SOBOL_VARIANCE_FLOOR = 1e-28


class PolynomialChaos:
    """A field-valued PCE.

    Args:
        coefficients: ``(N_P, *field)`` c_α, rows in the order of ``basis.multi_indices``.
        basis: the :class:`~pinnpce.pce.basis.Basis` of the expansion.
    """

    def __init__(self, coefficients: np.ndarray, basis: Basis) -> None:
        if not isinstance(basis, Basis):
            raise PCEError(f"basis: expected a Basis (pce.total_degree or "
                           f"Basis.from_multi_indices); got {type(basis).__name__}")
        c = as_float64(coefficients, "coefficients", f"(N_P={len(basis)}, *field)")
        if c.ndim == 0 or c.shape[0] != len(basis):
            raise PCEError(
                f"coefficients: leading axis must have the basis' N_P={len(basis)} terms; "
                f"got shape {c.shape}"
            )
        if not np.isfinite(c).all():
            bad = int(c.size - np.count_nonzero(np.isfinite(c)))
            raise PCEError(
                f"coefficients: {bad} non-finite entr{'y' if bad == 1 else 'ies'} (NaN/inf); "
                f"an expansion needs finite coefficients: check the values it was fitted to"
            )
        self.coefficients = c
        self.basis = basis

    # -- shape -------------------------------------------------------------------------------
    @property
    def field_shape(self) -> tuple[int, ...]:
        """Shape of one realisation of the field."""
        return tuple(self.coefficients.shape[1:])

    @property
    def dimension(self) -> int:
        """Number of stochastic dimensions M."""
        return self.basis.dimension

    @property
    def families(self) -> tuple[str, ...]:
        """Family names, one per dimension."""
        return self.basis.family_names

    @property
    def multi_indices(self) -> np.ndarray:
        """``(N_P, M)`` exponents α."""
        return self.basis.multi_indices

    def __len__(self) -> int:
        return len(self.basis)

    def __repr__(self) -> str:
        return (
            f"PolynomialChaos(families={list(self.families)}, order={self.basis.order}, "
            f"N_P={len(self)}, field_shape={self.field_shape})"
        )

    def _flat(self) -> np.ndarray:
        return self.coefficients.reshape(len(self), -1)

    def _fluctuation_rows(self) -> np.ndarray:
        return np.flatnonzero(self.basis.multi_indices.sum(axis=1) > 0)

    # -- moments -----------------------------------------------------------------------------
    def mean(self) -> np.ndarray:
        """E[w_P] = c_0 (eq. smpc_mean_dyn); ``(*field,)``."""
        zero = self.basis.zero_index
        if zero is None:
            return np.zeros(self.field_shape)
        return self.coefficients[zero].copy()

    def var(self) -> np.ndarray:
        """Var[w_P] = Σ_{α≠0} c_α²; ``(*field,)``."""
        rows = self._fluctuation_rows()
        return np.einsum("a...,a...->...", self.coefficients[rows], self.coefficients[rows])

    def std(self) -> np.ndarray:
        """Standard deviation sqrt(Var[w_P]); ``(*field,)``."""
        return np.sqrt(self.var())

    def cov(self, max_bytes: float = COV_MAX_BYTES) -> np.ndarray:
        """Covariance of the flattened field Σ = Σ_{α≠0} c_α c_αᵀ (eq. smpc_cov_dyn).

        Args:
            max_bytes: refuse to allocate a matrix larger than this (8 F² bytes).

        Returns:
            ``(F, F)``, F = prod(field_shape), C-order flattening. Memory is F²
            doubles: use :meth:`cov_trace` or :meth:`var` for large fields.

        Raises:
            PCEError: 8 F² > ``max_bytes``; the message gives F and the size.
        """
        if (isinstance(max_bytes, bool) or not isinstance(max_bytes, int | float | np.integer
                                                           | np.floating)
                or not float(max_bytes) >= 0):
            raise PCEError(f"max_bytes: expected a number of bytes >= 0; got {max_bytes!r}")
        size = int(np.prod(self.field_shape))
        needed = 8.0 * size * size
        if needed > max_bytes:
            raise PCEError(
                f"cov: the covariance of F={size} field points needs {needed / 2**30:.3g}"
                f" GiB (> max_bytes={max_bytes / 2**30:.3g} GiB); use cov_trace() or var(), take "
                f"the expansion of a sub-field, or raise max_bytes"
            )
        fluct = self._flat()[self._fluctuation_rows()]
        return fluct.T @ fluct

    def cov_trace(self) -> float:
        """tr Σ = Σ_{α≠0} ||c_α||² without forming Σ; a float."""
        fluct = self._flat()[self._fluctuation_rows()]
        return float(np.einsum("ab,ab->", fluct, fluct))

    # -- evaluation --------------------------------------------------------------------------
    def __call__(self, xi: np.ndarray) -> np.ndarray:
        """w_P(ξ) = Σ_α c_α Ψ_α(ξ); ``xi (n, M)`` -> ``(n, *field)``."""
        psi = self.basis.evaluate(xi)
        return (psi @ self._flat()).reshape(psi.shape[0], *self.field_shape)

    def sample(
        self, n: int, rng: np.random.Generator | int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draw ξ from the families' measures and evaluate the expansion.

        Args:
            n: number of samples.
            rng: a ``numpy.random.Generator`` or a seed.

        Returns:
            ``xi (n, M)`` and ``values (n, *field)``.

        Raises:
            PCEError: ``n`` not an int >= 0 or above the size budget
                (:mod:`pinnpce.pce.limits`), or ``rng`` not a Generator, seed or None.
        """
        n = require_int(n, "n", 0, "number of samples")
        check_points(n, "n", "the sample")
        check_bytes(n * max(self.dimension, int(np.prod(self.field_shape))), "n",
                    "the (n, *field) values of the sample")
        generator = as_generator(rng)
        xi = np.stack(
            [fam.sampler(generator, (int(n),)) for fam in self.basis.families], axis=1
        ).reshape(int(n), self.dimension)
        return xi, self(xi)

    def sobol(self) -> dict[str, np.ndarray]:
        """First-order and total Sobol indices from the coefficients.

        Returns:
            ``{"first": (M, *field), "total": (M, *field)}``; NaN where the
            variance is zero to round-off, Var <= SOBOL_VARIANCE_FLOOR · max(c_0², tiny)
            = 1e-28 c_0² (the indices are undefined for a constant; a projected
            constant leaves a variance of order ε² c_0²).
        """
        alpha = self.basis.multi_indices
        active = alpha > 0                                       # (N_P, M)
        only = active & (active.sum(axis=1, keepdims=True) == 1)  # α with one non-zero exponent
        squares = self._flat() ** 2                              # (N_P, F)
        variance = squares[active.any(axis=1)].sum(axis=0)       # (F,)
        first_num = only.T.astype(np.float64) @ squares          # (M, F)
        total_num = active.T.astype(np.float64) @ squares
        shape = (self.dimension, *self.field_shape)
        mean_square = self.mean().reshape(-1) ** 2               # (F,)
        floor = SOBOL_VARIANCE_FLOOR * np.maximum(mean_square, np.finfo(np.float64).tiny)
        defined = variance > floor
        with np.errstate(divide="ignore", invalid="ignore"):
            first = np.where(defined, first_num / variance, np.nan)
            total = np.where(defined, total_num / variance, np.nan)
        return {"first": first.reshape(shape), "total": total.reshape(shape)}

    # -- persistence -------------------------------------------------------------------------
    def save(
        self,
        path: str | os.PathLike[str],
        attrs: dict[str, Any] | None = None,
        provenance: dict[str, Any] | None = None,
    ) -> None:
        """Write an HDF5 artifact of kind ``"polynomial_chaos"`` through ``pinnpce.io``.

        Datasets ``coefficients (N_P, *field)``, ``multi_indices (N_P, M)``;
        attrs ``families``, ``order`` and any extra ``attrs``.

        Raises:
            PCEError: ``path`` not a non-empty str / os.PathLike, or ``attrs`` /
                ``provenance`` not a dict (I/O failures raise ``pinnpce.io``'s errors).
        """
        from pinnpce.io import write_artifact

        _check_path(path)
        for key, value in (("attrs", attrs), ("provenance", provenance)):
            if value is not None and not isinstance(value, dict):
                raise PCEError(f"{key}: expected a dict or None; got {type(value).__name__}")

        meta = {"families": list(self.families), "order": self.basis.order, **(attrs or {})}
        write_artifact(
            path,
            ARTIFACT_KIND,
            {"coefficients": self.coefficients, "multi_indices": self.basis.multi_indices},
            attrs=meta,
            provenance=provenance,
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PolynomialChaos:
        """Read an expansion written by :meth:`save` (raises ``ArtifactError`` on a bad file,
        :class:`PCEError` when ``path`` is not a str / os.PathLike)."""
        from pinnpce.io import read_artifact

        _check_path(path)
        art = read_artifact(path, ARTIFACT_KIND, required=("coefficients", "multi_indices"))
        basis = Basis(
            multi_indices=art["multi_indices"], families=resolve_families(art.attrs["families"])
        )
        return cls(art["coefficients"], basis)


def _check_path(path: object) -> None:
    if isinstance(path, bool) or not isinstance(path, str | os.PathLike) or not os.fspath(path):
        raise PCEError(f"path: expected a non-empty file path (str or os.PathLike); got "
                       f"{type(path).__name__} {path!r}")
