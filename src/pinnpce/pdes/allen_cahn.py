"""Allen–Cahn equation with an uncertain interface coefficient (an extra case, not in the paper).

    u_t = ε(ξ) u_xx + u − u³ + Σ_k b_k(x) v_k(t),   x ∈ [0, 2) periodic,  t ∈ [0, 5],
    ε(ξ) = 0.004 + 0.002 ξ,  ξ ~ U[-1, 1]  (ε ~ U[0.002, 0.006]),
    u(x, 0) = (x − 1)² cos(π(x − 1)).

Where the set-up comes from: the standard Allen–Cahn PINN benchmark (Raissi, Perdikaris
& Karniadakis 2019, J. Comput. Phys. 378, the discrete-time example; Wight & Zhao 2020,
"Solving Allen–Cahn and Cahn–Hilliard equations using the adaptive physics informed
neural networks", Commun. Comput. Phys. 29) is u_t = 10⁻⁴ u_xx + 5(u − u³) on x ∈ [-1, 1]
periodic, t ∈ [0, 1], u₀ = x² cos(πx). Two changes adapt it to this package:

* time is rescaled by the reaction rate (τ = 5t), so the reaction is u − u³ and the
  benchmark's horizon t = 1 is T = 5; space is shifted by one (x ∈ [0, 2), the package's
  periodic boxes start at 0), so u₀ = (x − 1)² cos(π(x − 1));
* the diffusion coefficient is uncertain and larger, ε ~ U[0.002, 0.006] (the benchmark's
  10⁻⁴/5 = 2·10⁻⁵ after the rescaling): fronts of width ~√(2ε) ≈ 0.06–0.11, which a
  small PINN can resolve, and ε matters over the whole horizon.

Uncontrolled (ETDRK4, nx 256; tests/core/test_allen_cahn.py checks these): the negative
region around x = 0 ≡ 2 saturates to −1 by t ≈ 2; the two small positive lumps of u₀
(max 0.056 at x ≈ 1 ± 0.35) grow by the reaction and merge over the benchmark's well at
x = 1 (u₀ = (x−1)² ≈ 0 there, u_t = 2ε at its bottom, so it fills at a rate ∝ ε):
u(1, 3) = 0.20, 0.31, 0.36 and max_x u(·, 5) = 0.97, 0.95, 0.94 for ε = 0.002, 0.004,
0.006, with the positive phase covering x ∈ (0.56, 1.44) for ε = 0.002 and (0.66, 1.34)
for ε = 0.006 at t = 5 (diffusion erodes the weak lumps more for larger ε). The
Legendre coefficients of u(·, 5) in ξ fall ~7x per degree (order 3 leaves ~5e-4 of the
mean).
u₀ is continuous and periodic but its slope jumps at x = 0 (u₀' = ∓2 on either side), as
in the benchmark; diffusion smooths it (modes k ≳ 1/√(ε t) are damped), and it makes the
spectral reference second order in nx at early times. The PINN therefore uses the soft
initial-condition penalty (``pinn.ic: soft`` in the config; the hard IC needs an exact
Fourier series of a smooth periodic u₀).

The control enters as Σ_k b_k(x) v_k(t) with the case's actuator shapes (``fourier``: the
first real Fourier modes of [0, 2)); the SMPC tracks

    u_ref(x, t) = −0.6 cos(πx) (0.9 + 0.1 cos(2πt/5)),

a sinusoidal profile of amplitude ≈ 0.6 with the same sign pattern as the uncontrolled
state, which the reaction would drive to ±1: the control must hold it off saturation.

Capabilities (:mod:`pinnpce.pdes.base`): SpectralModel (𝓛_ε = ε ∂²_x + 1 with symbol
1 − εk², 𝓜 = 1, g(u) = −u³), ActuatorShapes (:func:`periodic_actuator_shapes`),
ParameterLowerBound (ε > 0), ReferenceResolution. No closed form: the reference is the
ETDRK4 pseudo-spectral solver (:class:`pinnpce.solvers.SpectralSolver1D`), checked against a
refined solution in tests/core/test_allen_cahn.py. Not a paper case: config/paper_values.yaml
has no values for it, so the tables' paper comparison leaves it out.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from pinnpce.pdes.base import UncertainParameter, periodic_actuator_shapes, uncertain_parameter

__all__ = ["AllenCahn", "benchmark_initial_condition"]


def benchmark_initial_condition(x: Any) -> np.ndarray:
    """u₀(x) = (x − 1)² cos(π(x − 1)) on [0, 2): the benchmark's x² cos(πx) shifted by one.

    ``x``: ``(*shape)`` points; returns ``(*shape)``.
    """
    s = np.asarray(x, dtype=np.float64) - 1.0
    return s**2 * np.cos(np.pi * s)


@dataclass(frozen=True)
class AllenCahn:
    """The Allen–Cahn extra case (defaults: the set-up of the module docstring)."""

    eps_range: tuple[float, float] = (0.002, 0.006)
    L: float = 2.0
    T: float = 5.0
    family: str = "legendre"
    jacobi_alpha: float | None = None
    jacobi_beta: float | None = None
    laguerre_shape: float | None = None
    name: str = "allen_cahn"
    components: tuple[str, ...] = ("u",)
    ic_components: tuple[str, ...] = ("u",)
    space_names: tuple[str, ...] = ("x",)
    derivatives_needed: tuple[str, ...] = ("u", "u_t", "u_xx")
    default_grid: Mapping[str, int] = field(default_factory=lambda: {"nx": 256, "nt": 251})

    #: ParameterLowerBound: the diffusion coefficient must be positive
    parameter_lower_bound: ClassVar[float] = 0.0
    #: The largest final validation relative L2 error of its quick-config (smoke) model
    #: (tests/pinn/test_pinn_quick_config.py; a case without it gets the generic 0.3): 400
    #: AdamW steps, soft IC, no L-BFGS (it is in the quick run to take a fourth case through
    #: every stage, not for accuracy) measured 0.65; it must beat the zero prediction (1).
    smoke_val_rel_l2_limit: ClassVar[float] = 1.0
    #: ReferenceResolution: ETDRK4 is 4th order in dt (time error ~1e-11 at dt 5e-3); the
    #: space error against nx 2048 is 4.7e-5 at t = 0.2 (second order in nx: the slope jump
    #: of u₀, smoothed by diffusion), 4e-8 at t = 5 (tests/core/test_allen_cahn.py)
    reference_resolution: ClassVar[Mapping[str, float]] = MappingProxyType(
        {"nx": 512, "dt": 5e-3})

    @property
    def lengths(self) -> tuple[float, ...]:
        return (self.L,)

    @property
    def parameter(self) -> UncertainParameter:
        return uncertain_parameter(self, "eps")

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Symbol of 𝓛_ε = ε ∂²_x + 1: 1 − ε k², complex (B, n_modes) for k (n_modes,),
        nu = ε (B, 1).

        ``k_odd``: ``(n_modes,)`` (unused: ∂²_x is even).
        """
        return 1.0 - nu * k**2 + 0j

    def nonlinear_multiplier(self, k: np.ndarray, k_odd: np.ndarray) -> np.ndarray:
        """𝓜 = 1 (the reaction is pointwise): ones (n_modes,) complex.

        ``k``, ``k_odd``: ``(n_modes,)`` rfft wave numbers (``k_odd`` unused).
        """
        return np.ones_like(k, dtype=np.complex128)

    def nonlinearity(self, u: Any) -> Any:
        """g(u) = −u³ (numpy or torch)."""
        return -(u * u * u)

    def nonlinearity_derivative(self, u: Any) -> Any:
        """g'(u) = −3u²."""
        return -3.0 * u * u

    def actuator_shapes(self, kind: str, count: int, x: np.ndarray,
                        width: float | None = None) -> np.ndarray:
        """b_k(x) (m, nx) on [0, L) (:func:`periodic_actuator_shapes`)."""
        return periodic_actuator_shapes(kind, count, x, self.L, width)

    def initial_condition(self, *coords: np.ndarray, nu: Any = None) -> dict[str, np.ndarray]:
        """u(x, 0) = (x − 1)² cos(π(x − 1)) (independent of ε).

        ``coords == (x,)``; returns ``{"u": (*x.shape)}``, e.g. ``(nx,)``.
        """
        (x,) = coords
        return {"u": benchmark_initial_condition(x)}

    def residual(self, d: Mapping[str, Any], nu: Any, forcing: Any = 0.0) -> tuple[Any, ...]:
        """u_t − ε u_xx − u + u³ − f (``nu`` = ε)."""
        u = d["u"]
        return (d["u_t"] - nu * d["u_xx"] - u + u * u * u - forcing,)

    def reference_trajectory(self, t: np.ndarray, *coords: np.ndarray) -> np.ndarray:
        """u_ref = −0.6 cos(πx) (0.9 + 0.1 cos(2πt/5)) (module docstring).

        ``t`` and x (``coords == (x,)``) broadcast, e.g. t ``(K, 1)``, x ``(1, nx)``;
        returns ``(*broadcast)``, e.g. ``(K, nx)``.
        """
        (x,) = coords
        t = np.asarray(t, dtype=np.float64)
        return -0.6 * np.cos(np.pi * np.asarray(x, dtype=np.float64)) * (
            0.9 + 0.1 * np.cos(2 * np.pi * t / 5.0))


#: The case this module registers (pinnpce.pdes discovers it).
CASE = AllenCahn
