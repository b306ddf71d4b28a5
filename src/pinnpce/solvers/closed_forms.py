"""Closed-form solutions the numerical solvers and surrogates are checked against.

- :func:`cole_hopf_solution`: eq. burgers_analytical (re-exported from pdes.burgers);
- :func:`taylor_green_fields`, :func:`taylor_green_amplitude`: eqs. ns_u, ns_v,
  NS_exact_p (re-exported from pdes.navier_stokes);
- :func:`amplitude_coefficients`, :func:`amplitude_step`, :func:`amplitude_trajectory`:
  the forced Taylor–Green amplitude ODE A' = −2νA + a(t) (eq. NS_amplitude) integrated
  exactly for an input a held constant over each step (the one place that step is
  written: the SMPC's amplitude map and plant use it).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from pinnpce.pdes.burgers import cole_hopf_solution
from pinnpce.pdes.navier_stokes import taylor_green_amplitude, taylor_green_fields
from pinnpce.solvers.arguments import SolverInputError, finite_array, shown

__all__ = [
    "cole_hopf_solution",
    "taylor_green_fields",
    "taylor_green_amplitude",
    "amplitude_coefficients",
    "amplitude_step",
    "amplitude_trajectory",
]


def _decay_integral(nu: np.ndarray, dt: float) -> np.ndarray:
    """(1 − e^{−2νΔt})/(2ν), computed without cancellation (→ Δt as ν → 0)."""
    return np.where(
        np.abs(2.0 * nu * dt) > 1e-8,
        -np.expm1(-2.0 * nu * dt) / np.where(nu == 0, 1.0, 2.0 * nu),
        dt * (1.0 - nu * dt),
    )


def amplitude_coefficients(nu: Any, dt: float, scheme: str = "exact"
                           ) -> tuple[np.ndarray, np.ndarray]:
    """(φ, γ) of the one-step amplitude update A⁺ = φ A + γ a, each of the shape of ``nu``.

    ``exact`` (a constant over the step): φ = e^{−2νΔt}, γ = (1 − e^{−2νΔt})/(2ν);
    ``euler`` (forward Euler, the paper's KdV text): φ = 1 − 2νΔt, γ = Δt.
    """
    nu = np.asarray(nu, dtype=np.float64)
    if scheme == "exact":
        return np.exp(-2.0 * nu * dt), _decay_integral(nu, dt)
    if scheme == "euler":
        return 1.0 - 2.0 * nu * dt, np.full_like(nu, dt)
    raise ValueError(f"scheme must be 'exact' or 'euler', got {scheme!r}")


def _step_size(dt: Any) -> float:
    """``dt`` as a finite float >= 0; SolverInputError naming it otherwise."""
    if (isinstance(dt, bool) or not isinstance(dt, numbers.Real)
            or not (math.isfinite(float(dt)) and float(dt) >= 0)):
        raise SolverInputError(f"dt must be a finite number >= 0, got {shown(dt)}")
    return float(dt)


def amplitude_step(A: Any, nu: Any, a: Any, dt: float) -> np.ndarray:
    """Exact step of eq. NS_amplitude, A' = −2νA + a, with a constant over [t, t + Δt]:

        A(t + Δt) = A e^{−2νΔt} + a (1 − e^{−2νΔt})/(2ν).

    Args:
        A, nu, a: numpy-broadcastable (e.g. A (B,), nu (B,), a scalar or (B,)).
        dt: step Δt (≥ 0).

    Returns:
        A(t + Δt), float64, ``(*broadcast)`` the broadcast shape of A, nu, a (e.g. ``(B,)``).
    """
    dt = _step_size(dt)
    A, nu, a = (finite_array(v, name) for v, name in ((A, "A"), (nu, "nu"), (a, "a")))
    try:
        np.broadcast_shapes(A.shape, nu.shape, a.shape)
    except ValueError:
        raise SolverInputError(f"A, nu, a of shapes {A.shape}, {nu.shape}, {a.shape} do not "
                               "broadcast") from None
    decay, gain = amplitude_coefficients(nu, dt)
    return A * decay + a * gain


def amplitude_trajectory(A0: Any, nu: Any, a_seq: Any, dt: float) -> np.ndarray:
    """Amplitudes at t_k = kΔt, k = 0..K, for inputs a_k held on [t_k, t_{k+1}).

    Args:
        A0: (B,) or scalar initial amplitude.
        nu: (B,) or scalar viscosity.
        a_seq: (K,) inputs shared by the batch, or (B, K) per sample.
        dt: step Δt.

    Returns:
        (B, K + 1) amplitudes, A[:, 0] = A0 (B = 1 for scalar A0 and nu with (K,) input).

    The recursion A_{k+1} = e^{−2νΔt} A_k + a_k (1 − e^{−2νΔt})/(2ν) runs over time
    (K steps), vectorised over the batch.
    """
    dt = _step_size(dt)
    A0 = np.atleast_1d(finite_array(A0, "A0"))
    nu = np.atleast_1d(finite_array(nu, "nu"))
    a = finite_array(a_seq, "a_seq")
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2:
        raise SolverInputError(f"a_seq must be (K,) or (B, K) (amplitude_trajectory), got "
                               f"{a.shape}")
    if A0.ndim != 1 or nu.ndim != 1:
        raise SolverInputError(f"A0 and nu must be scalars or (B,), got {A0.shape}, {nu.shape}")
    try:
        batch = np.broadcast_shapes(A0.shape, nu.shape, a.shape[:1])[0]
    except ValueError:
        raise SolverInputError(f"A0, nu and a_seq have batch sizes {A0.shape[0]}, "
                               f"{nu.shape[0]}, {a.shape[0]} that do not broadcast") from None
    A0, nu = np.broadcast_to(A0, (batch,)), np.broadcast_to(nu, (batch,))
    a = np.broadcast_to(a, (batch, a.shape[1]))
    K = a.shape[1]
    out = np.empty((batch, K + 1))
    out[:, 0] = A0
    decay, gain = amplitude_coefficients(nu, dt)
    A = A0.copy()
    for k in range(K):
        A = A * decay + gain * a[:, k]
        out[:, k + 1] = A
    return out
