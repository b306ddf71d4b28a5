"""The tracking cost of eq. smpc_cost, defined once: its value, gradient and Gauss–Newton pieces.

Over a horizon of N steps from t_k (inputs v_0..v_{N−1}, predicted moments at t_{k+1..k+N})

    J = Σ_{i=1}^{N} w_i [ (μ_i − r_i)ᵀ Q (μ_i − r_i) + ρ' tr(Q Σ_i) ] + Σ_{i=0}^{N−1} v_iᵀ R v_i,

w_i = 1 for i < N and w_N = p (the terminal factor), Q (n,) and R (m,) diagonal, ρ' the
covariance weight (``variance_weight``; the module docstring of
:mod:`pinnpce.smpc.control.problem` relates it to the paper's ρ), with move blocking
v = B θ where a controller blocks moves. With Σ_i = Σ_α d_{α,i} d_{α,i}ᵀ (the PCE
deviations) J = ‖r(θ)‖² for the residual r = [√W ⊙ (μ − r); √(ρ'W) ⊙ d; R½ B θ],
W_i = w_i Q (:meth:`TrackingCost.state_weights`, :meth:`TrackingCost.residual_scales`,
:meth:`TrackingCost.input_residual`): the Gauss–Newton form every solver condenses.
Every solver and metric of :mod:`pinnpce.smpc` evaluates J from here (the maps' fused
and spectral forms take their weights from these methods).

A leaf of :mod:`pinnpce.smpc` (imports only :mod:`pinnpce.smpc.array_checks`), so the
prediction maps may use it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinnpce.smpc.array_checks import real_array

__all__ = ["TrackingCost", "brief", "finite_at_least", "horizon_steps"]


def finite_at_least(value: object, argument: str, expected: str, minimum: float = 0.0,
                     allow_inf: bool = False) -> np.ndarray:
    """``value`` -> (*shape) float64 (``value``'s own shape, ``expected`` names it in words):
    :func:`~pinnpce.smpc.array_checks.real_array` that is also finite (``allow_inf``: not
    NaN) and >= ``minimum``."""
    array = real_array(value, argument, expected)
    bad = np.isnan(array) if allow_inf else ~np.isfinite(array)
    if np.any(bad) or np.any(array < minimum):
        raise ValueError(f"{argument}: expected {'non-NaN' if allow_inf else 'finite'} values "
                         f">= {minimum:g} of shape {expected}; got {brief(array)}")
    return array


def brief(value: object) -> str:
    """A one-line repr of ``value`` for an error message (at most 80 characters)."""
    text = " ".join((np.array2string(value, threshold=8) if isinstance(value, np.ndarray)
                     else repr(value)).split())
    return text if len(text) <= 80 else text[:77] + "..."


def horizon_steps(n_steps: object, argument: str = "n_steps") -> int:
    """``n_steps`` as the horizon N (an int >= 1), or a one-line ValueError naming ``argument``."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1:
        raise ValueError(f"{argument}: the horizon N must be an int >= 1; got {brief(n_steps)}")
    return int(n_steps)


@dataclass(frozen=True)
class TrackingCost:
    """Weights of eq. smpc_cost (tracking form): Q diag (n,), R diag (m,), ρ, terminal factor p."""

    state_weight: np.ndarray
    input_weight: np.ndarray
    variance_weight: float = 1.0
    terminal_factor: float = 1.0

    def __post_init__(self) -> None:
        for key in ("state_weight", "input_weight"):  # diagonals Q (n,), R (m,)
            weights = finite_at_least(getattr(self, key), key, "(n,)" if key[0] == "s" else "(m,)")
            if weights.ndim > 1 or weights.size < 1:
                raise ValueError(f"{key}: expected the diagonal of the weight matrix, a (k >= 1,) "
                                 f"vector (or one number); got shape {weights.shape}")
        for key in ("variance_weight", "terminal_factor"):
            if finite_at_least(getattr(self, key), key, "()").ndim != 0:
                raise ValueError(f"{key}: expected one number >= 0; got "
                                 f"{brief(getattr(self, key))}")

    def time_weights(self, n_steps: int) -> np.ndarray:
        """w_i (N,), N = ``n_steps``: 1, and the terminal factor p at the last step."""
        w = np.ones(horizon_steps(n_steps))
        w[-1] = self.terminal_factor
        return w

    def evaluate(
        self, mean: np.ndarray, deviations: np.ndarray, reference: np.ndarray, v: np.ndarray
    ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """J and its gradients.

        Args:
            mean: (N, n) μ_i; deviations: (N, n_dev, n); reference: (N, n) r_i; v: (N, m).

        Returns:
            (J, ∂J/∂μ (N, n), ∂J/∂d (N, n_dev, n), ∂J/∂v (N, m)).
        """
        w = self.time_weights(mean.shape[0])[:, None]
        q = self.state_weight
        err = mean - reference
        qe = w * q * err
        qd = (self.variance_weight * w)[:, :, None] * q * deviations
        value = float(
            np.sum(qe * err) + np.sum(qd * deviations) + np.sum(self.input_weight * v * v)
        )
        return value, 2.0 * qe, 2.0 * qd, 2.0 * self.input_weight * v

    def parts(
        self, mean: np.ndarray, deviations: np.ndarray, reference: np.ndarray, v: np.ndarray
    ) -> dict[str, float]:
        """The three sums of J separately: tracking, variance, input.

        ``mean`` (N, n), ``deviations`` (N, n_dev, n), ``reference`` (N, n), ``v`` (N, m), as
        :meth:`evaluate`.
        """
        w = self.time_weights(mean.shape[0])[:, None]
        err = mean - reference
        return {
            "tracking": float(np.sum(w * self.state_weight * err * err)),
            "variance": float(
                self.variance_weight * np.sum(w[:, :, None] * self.state_weight * deviations**2)
            ),
            "input": float(np.sum(self.input_weight * v * v)),
        }

    # -- the Gauss–Newton pieces (module docstring) ------------------------------------------
    def state_weights(self, n_steps: int, n: int) -> np.ndarray:
        """W_i = w_i Q (N, n): the weight of the squared mean error of each step and state."""
        return (np.asarray(self.time_weights(n_steps), dtype=np.float64)[:, None]
                * np.broadcast_to(np.asarray(self.state_weight, dtype=np.float64), (n,)))

    def residual_scales(self, n_steps: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(√W (N, n), √ρ' √W (N, n)): the row scales of the mean and deviation residuals."""
        scale_mean = np.sqrt(self.state_weights(n_steps, n))
        return scale_mean, np.sqrt(self.variance_weight) * scale_mean

    def input_weights(self, m: int) -> np.ndarray:
        """R (m,): the input penalty's diagonal, one weight per channel."""
        return np.broadcast_to(np.asarray(self.input_weight, dtype=np.float64), (m,))

    def input_residual(self, n_steps: int, m: int, blocking: np.ndarray) -> np.ndarray:
        """R½ B (N·m, K) with Σ_i v_iᵀ R v_i = ‖R½ B θ‖², v = B θ; ``blocking`` B (N·m, K)."""
        return np.sqrt(np.tile(self.input_weights(m), n_steps))[:, None] * blocking

    def uniform_weights(self) -> tuple[float, float]:
        """(q, r) of a uniform state weight Q = q·I and a scalar R (the maps' fused forms)."""
        return (float(np.asarray(self.state_weight, dtype=np.float64).reshape(-1)[0]),
                float(np.asarray(self.input_weight).reshape(-1)[0]))

    def is_uniform(self) -> bool:
        """Whether Q = q·I and R is one number (:meth:`uniform_weights` applies)."""
        q = np.asarray(self.state_weight, dtype=np.float64).reshape(-1)
        return bool(np.all(q == q[0]) and np.asarray(self.input_weight).size == 1)

    def coefficient_weights(self, n_coefficients: int, zero_index: int) -> np.ndarray:
        """D (N_P,): 1 at the mean coefficient, ρ' at the others (J's state part is
        Σ_i Σ_α D_α W_i c_{α,i}², the PCE coefficients c of eq. smpc_coeff_dyn)."""
        d = np.full(int(n_coefficients), float(self.variance_weight))
        d[int(zero_index)] = 1.0
        return d

    def run_value(self, mean: np.ndarray, deviations: np.ndarray, reference: np.ndarray,
                  inputs: np.ndarray) -> float:
        """J over a whole run with the terminal factor 1 at every step (a closed loop's cost).

        ``mean`` (K, n) μ_1..μ_K, ``deviations`` (K, n_dev, n), ``reference`` (K, n),
        ``inputs`` (K, m) v_0..v_{K−1}.
        """
        err = mean - reference
        q = np.asarray(self.state_weight)
        value = np.sum(q * err**2) + self.variance_weight * np.sum(q * deviations**2)
        value += np.sum(np.asarray(self.input_weight) * np.asarray(inputs) ** 2)
        return float(value)
