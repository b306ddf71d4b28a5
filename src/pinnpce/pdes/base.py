"""The `PDECase` protocol: everything the rest of the package needs to know about a benchmark.

A case is a stochastic PDE of the form (eq. pde_general)

    L(w(x, t, ξ)) = f(x, t, ξ),  w(x, 0, ξ) = w_0(x, ξ),  periodic in x,

with one uncertain physical parameter given as a map of a *standard* random
variable ξ (ξ ~ U[-1, 1] for the Legendre family, ξ ~ N(0, 1) for Hermite; Jacobi,
Laguerre and log-normal parameters in :class:`UncertainParameter`).
Cases here are periodic boxes; a user adds a PDE by writing one module that
satisfies :class:`PDECase` and sets ``CASE = <its dataclass>`` (:mod:`pinnpce.pdes`
discovers it).

Beyond :class:`PDECase` a case declares what else it can do by implementing
capability Protocols (all runtime-checkable, bottom of this module): a closed
form (:class:`ClosedForm`), the spectral model of a 1D semilinear equation
(:class:`SpectralModel`), the Galilean shift of a uniform input
(:class:`GalileanShift`), actuator shapes for a field state
(:class:`ActuatorShapes`), a controlled mode amplitude (:class:`AmplitudeMode`),
the 2D Navier–Stokes form (:class:`ForcedNavierStokes2D`), the paper's
finite-difference form (:class:`UpwindBurgersForm`), an invariant
(:class:`ConservedQuantity`), a parameter bound (:class:`ParameterLowerBound`)
and a reference resolution (:class:`ReferenceResolution`). Solvers, the SMPC
and the stages ask ``isinstance(case, <capability>)``, never for a name;
:func:`require` turns a missing one into an error naming the case and what it
must provide.

Residuals are written with arithmetic only, so the same function serves numpy
arrays (tests, solvers) and torch tensors (PINN training).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "PARAMETER_FAMILIES", "PDECase", "UncertainParameter", "PDEConfigError", "periodic_grid",
    "uncertain_parameter", "uncertain_parameters", "parameter_values", "MultiParameterCase",
    "CapabilityError", "require", "ClosedForm", "exact_fields", "SpectralModel", "GalileanShift",
    "ActuatorShapes", "periodic_actuator_shapes", "FluxForm1D", "AmplitudeMode",
    "ForcedNavierStokes2D", "UpwindBurgersForm", "ConservedQuantity", "ParameterLowerBound",
    "ReferenceResolution",
]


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
        key_prefix: what the config keys of its family and shape are prefixed with: ``""``
            for the case's first parameter (``pde.family``, ``pde.jacobi_alpha``), ``"a_"``
            for a further one (``pde.a_family``, ``pde.a_jacobi_alpha``;
            :func:`uncertain_parameters`); only the error messages read it.
    """

    name: str
    low: float
    high: float
    family: str = "legendre"
    jacobi_alpha: float | None = None
    jacobi_beta: float | None = None
    laguerre_shape: float | None = None
    key_prefix: str = field(default="", compare=False, repr=False)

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
                f"pde.{self.key_prefix}family must be one of {list(PARAMETER_FAMILIES)}, got "
                f"{self.family!r}")
        needed = PARAMETER_FAMILIES[self.family]
        for key in _SHAPE_KEYS:
            value = getattr(self, key)
            if key in needed and value is None:
                raise PDEConfigError(
                    f"pde.{self.key_prefix}{key} is required for family {self.family} (set "
                    f"{' and '.join('pde.' + self.key_prefix + k for k in needed)})")
            if key not in needed and value is not None:
                raise PDEConfigError(
                    f"pde.{self.key_prefix}{key} applies only to family {key.partition('_')[0]}; "
                    f"pde.{self.key_prefix}family is "
                    f"{self.family!r}: remove the key or change the family")
            if value is not None and (isinstance(value, bool) or not isinstance(
                    value, int | float | np.integer | np.floating) or not np.isfinite(value)):
                raise PDEConfigError(
                    f"pde.{self.key_prefix}{key} must be a finite number, got {value!r}")
        for key in ("jacobi_alpha", "jacobi_beta"):
            if key in needed and getattr(self, key) <= -1:
                raise PDEConfigError(
                    f"pde.{self.key_prefix}{key} must be > -1 (the density (1-xi)^alpha "
                    f"(1+xi)^beta must be integrable), got {getattr(self, key)}")
        if self.family == "laguerre" and self.laguerre_shape <= 0:  # type: ignore[operator]
            raise PDEConfigError(
                f"pde.{self.key_prefix}laguerre_shape (the Gamma shape k) must be > 0, got "
                f"{self.laguerre_shape}")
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


@runtime_checkable
class MultiParameterCase(Protocol):
    """A case with fields that may be uncertain beside its first parameter (xi in R^M).

    ``uncertain_fields`` names them in xi order, the first parameter first (Burgers:
    ``("nu", "a")``). A field p listed there is a scalar dataclass field ``p`` (the
    fixed value) with ``p_range`` (None: fixed), ``p_family`` and the shape fields
    ``p_jacobi_alpha``, ``p_jacobi_beta``, ``p_laguerre_shape``; setting ``p_range`` makes
    it one more dimension of xi (:func:`uncertain_parameters`). The case's methods that
    depend on p (``initial_condition``, ``residual``, ``exact_solution``) take it as a
    keyword argument of the point arrays' shape, None meaning the fixed field.

    Attributes:
        uncertain_fields: the parameters that may be uncertain, in xi order.
    """

    uncertain_fields: tuple[str, ...]


def uncertain_parameters(case: Any) -> tuple[UncertainParameter, ...]:
    """The M uncertain parameters of a case in xi order: ``case.parameter`` first, then each
    further field p of ``uncertain_fields`` whose ``p_range`` is set
    (:class:`MultiParameterCase`); ``(case.parameter,)`` for a case without them (M = 1).

    Raises:
        PDEConfigError: a family or shape key of a further parameter set while its range is
            not (``pde.a_family`` without ``pde.a_range``), or an invalid family/shape.
    """
    primary = case.parameter
    extra: list[UncertainParameter] = []
    for name in getattr(case, "uncertain_fields", ()):
        if name == primary.name:
            continue
        value_range = getattr(case, f"{name}_range", None)
        shape = {key: getattr(case, f"{name}_{key}", None) for key in _SHAPE_KEYS}
        family = getattr(case, f"{name}_family", "legendre")
        if value_range is None:
            stray = [f"pde.{name}_{k}" for k, v in shape.items() if v is not None]
            stray += [f"pde.{name}_family"] if family != "legendre" else []
            if stray:
                raise PDEConfigError(
                    f"{', '.join(stray)} describe(s) an uncertain {name}, but pde.{name}_range is "
                    f"not set ({name} is fixed at pde.{name} = {getattr(case, name)!r}): set "
                    f"pde.{name}_range or remove the key(s)")
            continue
        extra.append(UncertainParameter(name, *value_range, family=family,
                                        key_prefix=f"{name}_", **shape))
    return (primary, *extra)


def parameter_values(parameters: tuple[UncertainParameter, ...], xi: Any
                     ) -> tuple[Any, dict[str, Any]]:
    """Physical parameters from standard xi: ``xi (..., M)`` (numpy or torch, M =
    len(parameters)) -> (first parameter ``(...)``, {further name: ``(...)``}); the dict is
    empty for M = 1 (the keyword arguments of a :class:`MultiParameterCase`'s methods).
    """
    first = parameters[0].from_standard(xi[..., 0])
    return first, {p.name: p.from_standard(xi[..., k])
                   for k, p in enumerate(parameters[1:], start=1)}


def periodic_grid(length: float, n: int) -> np.ndarray:
    """``n`` uniform points on the periodic interval [0, length), endpoint excluded. Shape (n,)."""
    if n < 2:
        raise PDEConfigError(f"grid size must be >= 2, got {n}")
    return np.arange(n, dtype=np.float64) * (length / n)


@runtime_checkable
class PDECase(Protocol):
    """What every benchmark provides (what it MAY provide: the capability Protocols below).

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
        """The SMPC tracking target at times ``t``, broadcast with ``coords``.

        Args:
            t: times ``(*shape)`` that broadcast with the coords (the SMPC builder
                passes ``(K, 1)`` step times with x ``(1, nx)``).
            coords: one array per space axis (``space_names``), broadcastable with ``t``.

        Returns:
            ``(*broadcast)`` the target (e.g. ``(K, nx)``) for one component; a case with
            several components stacks them first, ``(n_comp, *broadcast)``.
        """
        ...


# --------------------------------------------------------------------------- capabilities
# What a case MAY provide beyond PDECase. The rest of the package asks for a capability
# with ``isinstance(case, <Protocol>)`` (or :func:`require`), never for a case name.


class CapabilityError(PDEConfigError):
    """A case lacks a capability a solver, the SMPC or a stage needs (names case and Protocol)."""


def require(case: Any, capability: type, purpose: str) -> Any:
    """``case`` if it implements ``capability`` (a runtime-checkable Protocol of this module).

    Raises:
        CapabilityError: naming the case, the Protocol, the members it must provide and
            ``purpose`` (what needed it), e.g. ``"case 'no_such_case' has no ClosedForm (needed by
            reference.method: closed_form): provide exact_solution(...) in its module"``.
    """
    if isinstance(case, capability):
        return case
    members = _protocol_members(capability)
    raise CapabilityError(
        f"case {getattr(case, 'name', case)!r} has no {capability.__name__} "
        f"(needed by {purpose}): its module in pinnpce/pdes must provide "
        f"{', '.join(members)} (pinnpce.pdes.base.{capability.__name__})")


def _protocol_members(capability: type) -> list[str]:
    names: set[str] = set()
    for klass in capability.__mro__:
        if klass in (Protocol, object) or not getattr(klass, "_is_protocol", False):
            continue
        names |= {n for n in vars(klass) if not n.startswith("_")}
        names |= set(getattr(klass, "__annotations__", {}))
    return sorted(names)


@runtime_checkable
class ClosedForm(Protocol):
    """An exact uncontrolled solution: ``reference.method: closed_form`` (the default ``auto``
    where a case has one) and the SMPC's verification run (``smpc.verification``) use it.
    """

    def exact_solution(self, *args: Any) -> Any:
        """``exact_solution(*space, t, nu)``: numpy-broadcast point arrays (one per space name,
        then t, then the physical parameter) -> the field of a one-component case, or a tuple
        with one array per component (in ``components`` order)."""
        ...


def exact_fields(case: ClosedForm, grid: Mapping[str, Any], nu: Any,
                 **extra: Any) -> np.ndarray:
    """The closed form on an output grid: nu (B,), grid ``{"t": (nt,), <space>: (n,)...}`` ->
    (B, n_comp, nt, *space) float64 (components in the case's order).

    ``extra``: further uncertain parameters of a :class:`MultiParameterCase`, name -> (B,)
    values paired with ``nu`` (none: the case's fixed fields).
    """
    space = [np.asarray(grid[s], dtype=np.float64) for s in case.space_names]  # type: ignore[attr-defined]
    mesh = np.meshgrid(np.asarray(nu, dtype=np.float64), np.asarray(grid["t"], dtype=np.float64),
                       *space, indexing="ij")
    paired = {name: np.asarray(v, dtype=np.float64).reshape(-1, *([1] * (len(mesh) - 1)))
              for name, v in extra.items()}
    fields = case.exact_solution(*mesh[2:], mesh[1], mesh[0], **paired)
    fields = fields if isinstance(fields, tuple) else (fields,)
    return np.stack(fields, axis=1)


@runtime_checkable
class SpectralModel(Protocol):
    """A 1D periodic semilinear case u_t = 𝓛_ν u + 𝓜 g(u) + f: what the Fourier
    pseudo-spectral solver (:class:`pinnpce.solvers.SpectralSolver1D`, the plant of the SMPC)
    and the ``discretized`` SMPC map step. 𝓛_ν is linear (its Fourier symbol), 𝓜 a Fourier
    multiplier and g a pointwise function: Burgers/KdV have −c u u_x = 𝓜 g(u) with
    𝓜 = −(c/2) ∂_x, g(u) = u²; a reaction term (Allen–Cahn u − u³) has 𝓜 = 1 (or the linear
    part in 𝓛_ν). The solvers apply the 2/3 rule to u before g and to 𝓜 g(u) after it
    (exact dealiasing for a quadratic g).
    """

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Fourier symbol of 𝓛_ν: k (n_modes,) wave numbers, ``k_odd`` the same with the
        Nyquist mode set to 0 (odd derivatives), nu (B, 1) -> complex (B, n_modes)."""
        ...

    def nonlinear_multiplier(self, k: np.ndarray, k_odd: np.ndarray) -> np.ndarray:
        """Fourier multiplier of 𝓜: (n_modes,) complex for k, k_odd (n_modes,)."""
        ...

    def nonlinearity(self, u: Any) -> Any:
        """g(u) pointwise (numpy or torch arrays, any shape)."""
        ...

    def nonlinearity_derivative(self, u: Any) -> Any:
        """g'(u) pointwise (the exact tangents and adjoints of the discretized map)."""
        ...


@runtime_checkable
class GalileanShift(Protocol):
    """A spatially uniform input U(t) enters as u_t + c u u_x = 𝓛_ν u + U with 𝓛_ν linear
    with constant coefficients, so u = s(t) + ũ(x − X(t), t), s' = U, X' = c s exactly
    (docs/ARCHITECTURE.md, "Controls"): the SMPC's ``surrogate`` map for the uniform actuator
    (:class:`pinnpce.smpc.GalileanShiftMap`) needs it.

    Attributes:
        galilean_speed: c.
    """

    galilean_speed: float


@runtime_checkable
class ActuatorShapes(Protocol):
    """The control enters the equation of ``components[0]`` as Σ_k v_k b_k(x) and the SMPC
    state is that component on the output x grid (Burgers, KdV; eq.
    controlled_discrete_dynamics)."""

    def actuator_shapes(self, kind: str, count: int, x: np.ndarray,
                        width: float | None = None) -> np.ndarray:
        """b_k on the grid ``x (nx,)``: ``(m, nx)`` (``smpc.actuators``: kind, count, width)."""
        ...


def periodic_actuator_shapes(kind: str, count: int, x: np.ndarray, length: float,
                             width: float | None = None) -> np.ndarray:
    """Shape functions b_k(x) on a periodic interval [0, length): (m, nx).

    ``uniform``: b = 1 (m = 1, the paper's U(t)); ``fourier``: 1, cos(2πx/L), sin(2πx/L),
    cos(4πx/L), … (the first ``count`` real Fourier modes); ``bumps``: periodic Gaussians
    exp(−d(x, x_k)²/(2w²)) centred at x_k = (k + 1/2) L/m, w = ``width`` (default L/(2m)),
    d the periodic distance. A 1D case's :meth:`ActuatorShapes.actuator_shapes` can return this.
    """
    x = np.asarray(x, dtype=np.float64)
    if kind == "uniform":
        return np.ones((1, x.size))
    if int(count) < 1:
        raise ValueError(f"smpc.actuators.count must be >= 1, got {count}")
    if kind == "fourier":
        rows = [np.ones_like(x)]
        mode = 1
        while len(rows) < count:
            rows.append(np.cos(2 * np.pi * mode * x / length))
            if len(rows) < count:
                rows.append(np.sin(2 * np.pi * mode * x / length))
            mode += 1
        return np.asarray(rows)
    if kind == "bumps":
        w = width if width is not None else length / (2 * count)
        centres = (np.arange(count) + 0.5) * length / count
        d = np.abs(x[None, :] - centres[:, None])
        d = np.minimum(d, length - d)
        return np.exp(-0.5 * (d / w) ** 2)
    raise ValueError(f"smpc.actuators.kind must be uniform, fourier or bumps, got {kind!r}")


class FluxForm1D:
    """What a 1D case u_t + c u u_x = 𝓛_ν u + Σ_k v_k b_k(x) on [0, L) shares (Burgers, KdV):
    the nonlinear part of its :class:`SpectralModel` (𝓜 g(u) = −c u u_x with
    𝓜 = −(c/2) ∂_x, g = u²; needs ``flux_coefficient``) and its :class:`ActuatorShapes`
    (:func:`periodic_actuator_shapes` on [0, ``lengths[0]``)). A case mixes it in and adds
    its own ``linear_symbol``.
    """

    flux_coefficient: float
    lengths: tuple[float, ...]

    def nonlinear_multiplier(self, k: np.ndarray, k_odd: np.ndarray) -> np.ndarray:
        """𝓜 = −(c/2) ∂_x: −(c/2) i k (Nyquist mode 0), so 𝓜 g(u) = −c u u_x with g = u².

        ``k``, ``k_odd``: ``(n_modes,)`` rfft wave numbers, ``k_odd`` with the Nyquist mode
        0 (``k`` is unused: ∂_x is odd). Returns ``(n_modes,)`` complex.
        """
        return -0.5 * self.flux_coefficient * 1j * k_odd

    def nonlinearity(self, u: Any) -> Any:
        """g(u) = u² (numpy or torch)."""
        return u * u

    def nonlinearity_derivative(self, u: Any) -> Any:
        """g'(u) = 2u."""
        return 2.0 * u

    def actuator_shapes(self, kind: str, count: int, x: np.ndarray,
                        width: float | None = None) -> np.ndarray:
        """b_k(x) (m, nx) on [0, L) (:func:`periodic_actuator_shapes`)."""
        return periodic_actuator_shapes(kind, count, x, self.lengths[0], width)


@runtime_checkable
class AmplitudeMode(Protocol):
    """The controlled state is the amplitude A(t) of one fixed spatial mode φ of the
    ``mode_components`` (Taylor–Green, eqs. NS_fx–NS_amplitude): the forcing a(t) φ keeps
    the shape and A' = −2νA + a (eq. NS_amplitude, :func:`pinnpce.solvers.amplitude_step`),
    so the SMPC is the convex QP of :class:`pinnpce.smpc.TaylorGreenAmplitudeMap` and
    tracking A is tracking the field (eq. NS_spatial_amp_equiv).

    Attributes:
        mode_components: the components φ has, e.g. ``("u", "v")``.
    """

    mode_components: tuple[str, ...]

    def mode_amplitude(self, fields: np.ndarray, grid: Mapping[str, np.ndarray]) -> np.ndarray:
        """Least-squares amplitude of ``fields (..., n_mode_components, nt, *space)`` (the
        ``mode_components`` in order) on the mode over the periodic ``grid``: (..., nt)."""
        ...

    def reference_amplitude(self, t: Any) -> np.ndarray:
        """A_ref(t), the SMPC target: t ``(*shape)`` any shape -> ``(*shape)`` float64."""
        ...


@runtime_checkable
class ForcedNavierStokes2D(Protocol):
    """2D incompressible Navier–Stokes on a square periodic box with viscosity ν and the
    forcing a(t)·g(x, y): the pseudo-spectral vorticity solver
    (:class:`pinnpce.solvers.SpectralNS2D`) integrates it."""

    def forcing_shape(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """(g_x, g_y) at broadcast point arrays x, y."""
        ...


@runtime_checkable
class UpwindBurgersForm(Protocol):
    """u_t + u u_x = μ u_xx + f with μ = ``viscosity(ν)``: the paper's upwind + implicit-Euler
    finite differences (:class:`pinnpce.solvers.UpwindImplicitBurgers`) discretise it; they
    are ``reference.method: fd`` and the per-sample solver of the Monte Carlo SMPC
    baseline's variant (a) (the paper's solver), where a case has this form."""

    def viscosity(self, nu: Any) -> Any:
        """μ of the diffusion term from the physical parameter (same shape)."""
        ...


@runtime_checkable
class ConservedQuantity(Protocol):
    """A quantity the uncontrolled equation conserves; the reference stage reports its drift
    (``<case>.reference.invariant_drift``) as a check of a numerical reference.

    Attributes:
        invariant_name: what it is, e.g. ``"sum of u^2 over the grid"``.
    """

    invariant_name: str

    def invariant(self, fields: np.ndarray) -> np.ndarray:
        """fields (B, n_comp, nt, *space) on an output grid -> the quantity (B, nt)."""
        ...


@runtime_checkable
class ParameterLowerBound(Protocol):
    """The physical parameter must exceed ``parameter_lower_bound`` (a viscosity > 0); the
    solvers refuse other values (e.g. a Hermite ξ mapped to an unbounded ν) and the config
    check (``pinnpce validate-config``) refuses a ``<case>.pde.<p>_range`` whose lower end is
    not above it (the class attribute of the case dataclass is read)."""

    parameter_lower_bound: float


@runtime_checkable
class ReferenceResolution(Protocol):
    """The numerical reference solver's default resolution, where ``<case>.reference.nx`` /
    ``dt`` are null: ``{"nx": int, "dt": float}``, chosen so that its error is far below any
    PINN error (tests/solvers measure it)."""

    reference_resolution: Mapping[str, float]
