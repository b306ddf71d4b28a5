"""The `PDECase` protocol: everything the rest of the package needs to know about a benchmark.

A case is a stochastic PDE of the form (eq. pde_general)

    L(w(x, t, ξ)) = f(x, t, ξ),  w(x, 0, ξ) = w_0(x, ξ),  periodic in x,

with one uncertain physical parameter given as a map of a *standard* random
variable ξ (ξ ~ U[-1, 1] for the Legendre family, ξ ~ N(0, 1) for Hermite).
Cases here are periodic boxes; a user adds a PDE by writing one module that
satisfies :class:`PDECase` and registering it in :mod:`pinnpce.pdes`.

Residuals are written with arithmetic only, so the same function serves numpy
arrays (tests, solvers) and torch tensors (PINN training).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["PDECase", "UncertainParameter", "PDEConfigError", "periodic_grid"]


class PDEConfigError(ValueError):
    """A case constructed with an invalid setting (the message names the key)."""


@dataclass(frozen=True)
class UncertainParameter:
    """A physical parameter as an affine map of one standard variable ξ.

    For ``family="legendre"`` (ξ ~ U[-1, 1]) the parameter is uniform on
    ``[low, high]``: value = centre + half_width · ξ. For ``family="hermite"``
    (ξ ~ N(0, 1)) ``low``/``high`` are read as mean ∓ one standard deviation.

    Attributes:
        name: symbol of the physical parameter (``"nu"``).
        low, high: support of the uniform parameter (or mean ∓ std for Hermite).
        family: the standard variable's polynomial family.
    """

    name: str
    low: float
    high: float
    family: str = "legendre"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.low) and np.isfinite(self.high)):
            raise PDEConfigError(
                f"pde.{self.name}_range must be finite, got [{self.low}, {self.high}]"
            )
        if not self.low < self.high:
            raise PDEConfigError(
                f"pde.{self.name}_range must satisfy low < high, got [{self.low}, {self.high}]"
            )
        if self.family not in ("legendre", "hermite"):
            raise PDEConfigError(
                f"pde.family must be 'legendre' or 'hermite', got {self.family!r}"
            )

    @property
    def centre(self) -> float:
        return 0.5 * (self.low + self.high)

    @property
    def half_width(self) -> float:
        return 0.5 * (self.high - self.low)

    def from_standard(self, xi: Any) -> Any:
        """Physical parameter from ξ (numpy or torch, any shape)."""
        return self.centre + self.half_width * xi

    def to_standard(self, value: Any) -> Any:
        """ξ from the physical parameter (inverse of :meth:`from_standard`)."""
        return (value - self.centre) / self.half_width


def periodic_grid(length: float, n: int) -> np.ndarray:
    """``n`` uniform points on the periodic interval [0, length), endpoint excluded. Shape (n,)."""
    if n < 2:
        raise PDEConfigError(f"grid size must be >= 2, got {n}")
    return np.arange(n, dtype=np.float64) * (length / n)


@runtime_checkable
class PDECase(Protocol):
    """What a benchmark provides.

    Attributes:
        name: registry key (``"burgers"``).
        components: PINN output fields in order, e.g. ``("u",)`` or ``("u", "v", "p")``.
        ic_components: components constrained by the initial condition.
        space_names: ``("x",)`` or ``("x", "y")``.
        lengths: periodic box lengths, one per space dimension.
        T: final time; t ∈ [0, T].
        parameter: the uncertain parameter as a map of standard ξ.
        derivatives_needed: names of the derivatives the residual reads,
            e.g. ``("u", "u_t", "u_x", "u_xx")``; the letters after ``_`` are
            the differentiation variables.
        control: how the scalar input enters: ``"uniform"`` (a spatially
            uniform source U(t) added to the equation of the first component)
            or ``"taylor_green_amplitude"`` (the forcing of eqs. NS_fx–NS_fy).
        galilean_speed: c in X'(t) = c·s(t) for the uniform-control identity
            u = s(t) + ũ(x − X(t), t) (DESIGN.md); ``None`` where it does not hold.
        default_grid: paper output grid, e.g. ``{"nx": 256, "nt": 251}``.
    """

    name: str
    components: tuple[str, ...]
    ic_components: tuple[str, ...]
    space_names: tuple[str, ...]
    lengths: tuple[float, ...]
    T: float
    parameter: UncertainParameter
    derivatives_needed: tuple[str, ...]
    control: str
    galilean_speed: float | None
    default_grid: Mapping[str, int]

    def initial_condition(self, *coords: np.ndarray, nu: Any = None) -> dict[str, np.ndarray]:
        """w_0 at points: coords broadcastable arrays (x[, y]); returns component -> array."""
        ...

    def residual(
        self, d: Mapping[str, Any], nu: Any, forcing: Any = 0.0
    ) -> tuple[Any, ...]:
        """PDE residuals L(w) − f from derivative values ``d`` (numpy or torch).

        ``nu`` is the physical parameter broadcastable to the point arrays;
        ``forcing`` is the control input at the points (0 for the uncontrolled
        problem the PINN learns).
        """
        ...

    def reference_trajectory(self, t: np.ndarray, *coords: np.ndarray) -> np.ndarray:
        """The SMPC tracking target at times ``t`` (broadcast with coords)."""
        ...
