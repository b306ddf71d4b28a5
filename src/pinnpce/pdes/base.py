"""The `PDECase` protocol: everything the rest of the package needs to know about a benchmark.

A case is a stochastic PDE of the form (eq. pde_general)

    L(w(x, t, ξ)) = f(x, t, ξ),  w(x, 0, ξ) = w_0(x, ξ),  periodic in x,

with one uncertain physical parameter given as a map of a *standard* random
variable ξ (ξ ~ U[-1, 1] for the Legendre family, ξ ~ N(0, 1) for Hermite; Jacobi,
Laguerre and log-normal parameters in :class:`UncertainParameter`).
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

__all__ = ["PARAMETER_FAMILIES", "PDECase", "UncertainParameter", "PDEConfigError",
           "periodic_grid", "uncertain_parameter"]


class PDEConfigError(ValueError):
    """A case constructed with an invalid setting (the message names the key)."""


#: Distributions of the uncertain parameter (``pde.family``) and the shape keys each reads.
PARAMETER_FAMILIES: dict[str, tuple[str, ...]] = {
    "legendre": (),
    "jacobi": ("jacobi_alpha", "jacobi_beta"),
    "hermite": (),
    "laguerre": ("laguerre_shape",),
    "lognormal": (),
}
_SHAPE_KEYS = ("jacobi_alpha", "jacobi_beta", "laguerre_shape")


@dataclass(frozen=True)
class UncertainParameter:
    """A physical parameter ν as a map of one standard variable ξ.

    What ``low, high`` mean depends on ``family``: for the bounded families they are
    the support of ν, for the unbounded ones its mean ∓ one standard deviation
    (c = (low + high)/2, h = (high − low)/2):

    ============  ====================================  ===============================
    family        ξ (polynomial family)                 ν(ξ)
    ============  ====================================  ===============================
    legendre      U[-1, 1] (Legendre)                   c + h ξ: ν ~ U[low, high]
    jacobi        density ∝ (1-ξ)^α (1+ξ)^β on [-1, 1]  c + h ξ: (ν - low)/(high - low)
                  (Jacobi α = jacobi_alpha,             ~ Beta(β+1, α+1) on [low, high]
                  β = jacobi_beta, both > -1)
    hermite       N(0, 1) (Hermite)                     c + h ξ: ν ~ N(c, h²)
    laguerre      Gamma(k, 1), k = laguerre_shape > 0   s + θ ξ, θ = h/√k, s = c - √k h:
                  (Laguerre)                            a Gamma(k, θ) shifted to [s, ∞)
                                                        with mean c and std h
    lognormal     N(0, 1) (Hermite)                     exp(μ + σ ξ), σ² = ln(1 + h²/c²),
                                                        μ = ln c - σ²/2: mean c, std h
                                                        (needs c > 0)
    ============  ====================================  ===============================

    Attributes:
        name: symbol of the physical parameter (``"nu"``).
        low, high: support (bounded families) or mean ∓ std (unbounded ones), low < high.
        family: one of :data:`PARAMETER_FAMILIES`.
        jacobi_alpha, jacobi_beta: the Jacobi exponents (family ``jacobi`` only).
        laguerre_shape: the Gamma shape k (family ``laguerre`` only).
    """

    name: str
    low: float
    high: float
    family: str = "legendre"
    jacobi_alpha: float | None = None
    jacobi_beta: float | None = None
    laguerre_shape: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.low) and np.isfinite(self.high)):
            raise PDEConfigError(
                f"pde.{self.name}_range must be finite, got [{self.low}, {self.high}]"
            )
        if not self.low < self.high:
            raise PDEConfigError(
                f"pde.{self.name}_range must satisfy low < high, got [{self.low}, {self.high}]"
            )
        if self.family not in PARAMETER_FAMILIES:
            raise PDEConfigError(
                f"pde.family must be one of {list(PARAMETER_FAMILIES)}, got {self.family!r}"
            )
        needed = PARAMETER_FAMILIES[self.family]
        for key in _SHAPE_KEYS:
            value = getattr(self, key)
            if key in needed and value is None:
                raise PDEConfigError(
                    f"pde.{key} is required for family {self.family} (set "
                    f"{' and '.join('pde.' + k for k in needed)})")
            if key not in needed and value is not None:
                raise PDEConfigError(
                    f"pde.{key} applies only to family {key.partition('_')[0]}; pde.family is "
                    f"{self.family!r}: remove the key or change the family")
            if value is not None and (isinstance(value, bool) or not isinstance(
                    value, int | float | np.integer | np.floating) or not np.isfinite(value)):
                raise PDEConfigError(f"pde.{key} must be a finite number, got {value!r}")
        for key in ("jacobi_alpha", "jacobi_beta"):
            if key in needed and getattr(self, key) <= -1:
                raise PDEConfigError(
                    f"pde.{key} must be > -1 (the density (1-xi)^alpha (1+xi)^beta must be "
                    f"integrable), got {getattr(self, key)}")
        if self.family == "laguerre" and self.laguerre_shape <= 0:  # type: ignore[operator]
            raise PDEConfigError(
                f"pde.laguerre_shape (the Gamma shape k) must be > 0, got {self.laguerre_shape}")
        if self.family == "lognormal" and self.centre <= 0:
            raise PDEConfigError(
                f"pde.{self.name}_range = [{self.low}, {self.high}] is the mean -+ std of a "
                f"log-normal {self.name}, whose mean (low + high)/2 must be > 0")

    @property
    def centre(self) -> float:
        return 0.5 * (self.low + self.high)

    @property
    def half_width(self) -> float:
        return 0.5 * (self.high - self.low)

    @property
    def bounded(self) -> bool:
        """Whether ν (and ξ) have a bounded support (legendre, jacobi)."""
        return self.family in ("legendre", "jacobi")

    @property
    def pce_family(self) -> str:
        """The ``pinnpce.pce`` family name of ξ, e.g. ``"jacobi(alpha=1.0,beta=2.0)"``.

        ``lognormal`` is ``"hermite"`` (ξ ~ N(0, 1)); shape values are written as float
        reprs, the canonical spelling of ``pinnpce.pce.family_key``.
        """
        if self.family == "jacobi":
            return (f"jacobi(alpha={float(self.jacobi_alpha) + 0.0!r},"  # type: ignore[arg-type]
                    f"beta={float(self.jacobi_beta) + 0.0!r})")  # type: ignore[arg-type]
        if self.family == "laguerre":
            return f"laguerre(shape={float(self.laguerre_shape) + 0.0!r})"  # type: ignore
        return "hermite" if self.family == "lognormal" else self.family

    @property
    def standard_support(self) -> tuple[float, float]:
        """Support of ξ: (-1, 1), (0, ∞) for laguerre, (-∞, ∞) for hermite/lognormal."""
        if self.bounded:
            return (-1.0, 1.0)
        return (0.0, np.inf) if self.family == "laguerre" else (-np.inf, np.inf)

    @property
    def standard_std(self) -> float:
        """Standard deviation of ξ (1/√3 uniform, the Beta formula, 1, √k)."""
        if self.family == "legendre":
            return float(1.0 / np.sqrt(3.0))
        if self.family == "jacobi":
            a, b = float(self.jacobi_alpha), float(self.jacobi_beta)  # type: ignore[arg-type]
            return float(np.sqrt(4.0 * (a + 1) * (b + 1) / ((a + b + 2) ** 2 * (a + b + 3))))
        if self.family == "laguerre":
            return float(np.sqrt(self.laguerre_shape))  # type: ignore[arg-type]
        return 1.0

    @property
    def support(self) -> tuple[float, float]:
        """Support of the physical parameter ν."""
        if self.bounded:
            return (self.low, self.high)
        if self.family == "laguerre":
            return (self._gamma_map()[0], np.inf)
        return (0.0, np.inf) if self.family == "lognormal" else (-np.inf, np.inf)

    def _gamma_map(self) -> tuple[float, float]:
        """(shift s, scale θ) of the laguerre map ν = s + θ ξ."""
        root = float(np.sqrt(self.laguerre_shape))  # type: ignore[arg-type]
        return self.centre - root * self.half_width, self.half_width / root

    def _lognormal_map(self) -> tuple[float, float]:
        """(μ, σ) of the lognormal map ν = exp(μ + σ ξ)."""
        sigma2 = float(np.log1p((self.half_width / self.centre) ** 2))
        return float(np.log(self.centre)) - 0.5 * sigma2, float(np.sqrt(sigma2))

    def from_standard(self, xi: Any) -> Any:
        """Physical parameter ν(ξ) (class docstring) for numpy or torch ξ of any shape."""
        if self.family == "laguerre":
            shift, scale = self._gamma_map()
            return shift + scale * xi
        if self.family == "lognormal":
            mu, sigma = self._lognormal_map()
            z = mu + sigma * xi
            return z.exp() if hasattr(z, "exp") else np.exp(z)
        return self.centre + self.half_width * xi

    def to_standard(self, value: Any) -> Any:
        """ξ from the physical parameter (inverse of :meth:`from_standard`)."""
        if self.family == "laguerre":
            shift, scale = self._gamma_map()
            return (value - shift) / scale
        if self.family == "lognormal":
            mu, sigma = self._lognormal_map()
            log = value.log() if hasattr(value, "log") else np.log(value)
            return (log - mu) / sigma
        return (value - self.centre) / self.half_width


def uncertain_parameter(case: Any, name: str = "nu") -> UncertainParameter:
    """The :class:`UncertainParameter` of a case dataclass: its ``<name>_range``, ``family``
    and shape fields (``jacobi_alpha``, ``jacobi_beta``, ``laguerre_shape``; None if absent).
    """
    return UncertainParameter(name, *getattr(case, f"{name}_range"), family=case.family,
                              **{key: getattr(case, key, None) for key in _SHAPE_KEYS})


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
