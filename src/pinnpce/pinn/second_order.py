"""Levenberg–Marquardt (damped Gauss–Newton) training phase on the residual vector.

The weighted loss of eq. loss_terms on a batch is J(θ) = ‖r(θ)‖²
(:mod:`pinnpce.pinn.residual_rows`, r ∈ R^m, Jacobian A = ∂r/∂θ ∈ R^{m×P}). One step
minimises the damped Gauss–Newton model of J,

    δ = argmin ‖r + A δ‖² + μ ‖δ‖² = −(AᵀA + μ I)⁻¹ Aᵀ r = −Aᵀ (A Aᵀ + μ I)⁻¹ r,

by a Cholesky factorisation of the smaller Gram matrix (the m×m kernel A Aᵀ when m ≤ P,
the P×P normal matrix AᵀA otherwise), formed once per step in the network's dtype and
factorised in float64 (a μ below its rounding fails the factorisation and is raised
tenfold). The step is accepted when J decreases
on the same batch (row weights of the causal loss held fixed within the step); the
damping follows Nielsen's rule with the gain ratio ρ = (J(θ) − J(θ+δ)) / (J(θ) − ‖r + Aδ‖²):
accepted: μ ← μ · max(1/3, 1 − (2ρ − 1)³), ν ← 2; rejected: μ ← μ ν, ν ← 2ν, and the step
is retried (at most ``MAX_TRIALS`` times, then the parameters stay). μ starts at
``damping`` × mean diag(Gram) of the first step and never falls below
``MIN_RELATIVE_DAMPING`` × mean diag(Gram) (keeps the factorisation positive definite).
A fresh batch is drawn from the pool every step (stochastic Gauss–Newton).

Each step fits its own batch almost exactly, so the iterates θ_k fluctuate about the
minimiser of the full loss (measured on Burgers: the validation error of consecutive
iterates varies by up to 2×). With ``average`` = β > 0 the phase also keeps the
exponential moving average (Polyak–Ruppert)

    θ̄_k = β θ̄_{k−1} + (1 − β) θ_k,   θ̄_0 = θ_0 (float64),

and the model the phase hands on is θ̄ (:meth:`LevenbergMarquardt.finish`); the steps
themselves are taken from θ_k.

:class:`LevenbergMarquardt` holds the state (μ, ν, steps done, θ̄); ``state_dict`` /
``load_state_dict`` make a resumed run continue bitwise where it stopped (CPU, fixed
thread count).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from pinnpce.pinn.residual_rows import ResidualSystem, flat_parameters

__all__ = ["DampedGaussNewton", "LMSettings", "LevenbergMarquardt", "LMStepFailed",
           "damped_gauss_newton_step", "run_lm_phase"]

#: Retries (with more damping) of a step that did not decrease the batch loss.
MAX_TRIALS = 8
#: Lower bound of μ relative to the mean diagonal of the Gram matrix.
MIN_RELATIVE_DAMPING = 1e-10
#: Upper bound of μ relative to the mean diagonal (the step is then ≈ a tiny gradient step).
MAX_RELATIVE_DAMPING = 1e8


class LMStepFailed(FloatingPointError):
    """The batch loss is NaN/Inf before a step (the message names the step and the fix)."""


@dataclass(frozen=True)
class LMSettings:
    """Settings of the phase (``pinn.lm_*`` in config/README.md).

    Attributes:
        steps: LM steps (one fresh batch each).
        damping: initial μ relative to the mean diagonal of the first Gram matrix.
        average: β of the iterate average (0: the phase ends on its last iterate).
    """

    steps: int
    damping: float = 1e-3
    average: float = 0.0


class DampedGaussNewton:
    """The damped Gauss–Newton subproblem of one batch, factorised per damping μ.

    ``jac`` A ``(m, P)`` and ``residual`` r ``(m,)``; the Gram matrix (A Aᵀ for m ≤ P, else
    AᵀA) is formed once, in A's dtype, and each :meth:`solve` factorises Gram + μI in
    float64. ``scale`` is its mean diagonal (the unit μ is measured in).
    """

    def __init__(self, jac: torch.Tensor, residual: torch.Tensor) -> None:
        self.jac = jac
        self.residual = residual.double()
        m, p = jac.shape
        self.kernel_form = m <= p
        gram = jac @ jac.T if self.kernel_form else jac.T @ jac
        self.gram = gram.double()
        self.rhs = None if self.kernel_form else (jac.T @ residual.to(jac.dtype)).double()
        self.scale = float(self.gram.diagonal().mean())

    def solve(self, mu: float) -> tuple[torch.Tensor, float]:
        """δ = −(AᵀA + μI)⁻¹ Aᵀ r ``(P,)`` float64 and the model value ‖r + Aδ‖².

        Raises ``torch.linalg.LinAlgError`` when Gram + μI is not numerically positive
        definite (μ below the rounding of the Gram matrix).
        """
        system = self.gram.clone()
        system.diagonal().add_(mu)
        factor = torch.linalg.cholesky(system)
        if self.kernel_form:
            coef = torch.cholesky_solve(self.residual[:, None], factor)[:, 0]
            step = -(self.jac.T @ coef.to(self.jac.dtype)).double()
            # r + Aδ = r − AAᵀ(AAᵀ + μ)⁻¹ r = μ (AAᵀ + μ)⁻¹ r
            return step, mu * mu * float(coef @ coef)
        step = -torch.cholesky_solve(self.rhs[:, None], factor)[:, 0]
        model = (self.residual + (self.jac @ step.to(self.jac.dtype)).double()).square().sum()
        return step, float(model)


def damped_gauss_newton_step(jac: torch.Tensor, residual: torch.Tensor, mu: float
                             ) -> tuple[torch.Tensor, float]:
    """δ = −(AᵀA + μI)⁻¹ Aᵀ r and ‖r + Aδ‖² (:class:`DampedGaussNewton` for one μ).

    ``jac`` A ``(m, P)``, ``residual`` r ``(m,)``; returns δ ``(P,)`` float64 and the model
    value.
    """
    return DampedGaussNewton(jac, residual).solve(mu)


class LevenbergMarquardt:
    """The LM iteration of the module docstring on an ``nn.Module``'s trainable parameters.

    ``step(system)`` takes the :class:`~pinnpce.pinn.residual_rows.ResidualSystem` of one
    batch at the current parameters and returns the log values of that step:
    ``loss`` (J before), ``loss_after``, ``damping`` (μ used), ``gain`` (ρ), ``accepted``
    (1/0), ``trials``.
    """

    def __init__(self, model: nn.Module, settings: LMSettings) -> None:
        self.model = model
        self.settings = settings
        self.mu: float | None = None
        self.nu = 2.0
        self.steps_done = 0
        self.averaged: list[torch.Tensor] | None = None

    def state_dict(self) -> dict[str, Any]:
        return {"mu": self.mu, "nu": self.nu, "steps_done": self.steps_done,
                "averaged": self.averaged}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.mu, self.nu = state["mu"], float(state["nu"])
        self.steps_done = int(state["steps_done"])
        self.averaged = state["averaged"]

    def _update_average(self) -> None:
        beta = self.settings.average
        if not beta:
            return
        current = [p.detach().to(torch.float64, copy=True)
                   for _, p in flat_parameters(self.model)]
        if self.averaged is None:
            self.averaged = current
        else:
            self.averaged = [beta * a + (1.0 - beta) * c
                             for a, c in zip(self.averaged, current, strict=True)]

    @contextmanager
    def averaged_parameters(self) -> Iterator[None]:
        """Within the block the model holds θ̄ (when averaging), then θ_k again."""
        if self.averaged is None:
            yield
            return
        current = [p.detach().clone() for _, p in flat_parameters(self.model)]
        self._set(self.averaged, None)
        try:
            yield
        finally:
            self._set(current, None)

    def finish(self) -> None:
        """End of the phase: the model takes θ̄ (no-op without averaging)."""
        if self.averaged is not None:
            self._set(self.averaged, None)

    def _set(self, start: list[torch.Tensor], step: torch.Tensor | None) -> None:
        """Parameters ← ``start`` (+ ``step`` (P,) float64, added in float64 then cast)."""
        with torch.no_grad():
            offset = 0
            for (_, p), p0 in zip(flat_parameters(self.model), start, strict=True):
                if step is None:
                    p.copy_(p0)  # casts a float64 average to the parameter's dtype
                    continue
                n = p.numel()
                p.copy_(p0.double() + step[offset:offset + n].reshape(p.shape))
                offset += n

    def step(self, system: ResidualSystem,
             check: Callable[[float], None] | None = None) -> dict[str, float]:
        """One LM step (module docstring); ``check(loss)`` may raise on a bad loss."""
        r = system.residual
        loss = float(r.double().square().sum())
        if check is not None:
            check(loss)
        if not math.isfinite(loss):
            raise LMStepFailed(f"LM step {self.steps_done + 1}: batch loss is {loss}")
        subproblem = DampedGaussNewton(system.jacobian(), r)
        scale = subproblem.scale
        if self.mu is None:
            self.mu = self.settings.damping * scale
        mu = min(max(self.mu, MIN_RELATIVE_DAMPING * scale), MAX_RELATIVE_DAMPING * scale)
        out = {"loss": loss, "loss_after": loss, "damping": mu, "gain": float("nan"),
               "accepted": 0.0, "trials": 0.0}
        start = [p.detach().clone() for _, p in flat_parameters(self.model)]
        for trial in range(1, MAX_TRIALS + 1):
            try:
                delta, predicted = subproblem.solve(mu)
            except torch.linalg.LinAlgError:  # μ below the Gram matrix's rounding
                mu *= 10.0
                continue
            self._set(start, delta)
            new = float(system.residual_at_current().double().square().sum())
            gain = (loss - new) / max(loss - predicted, 1e-300)
            out |= {"damping": mu, "gain": gain, "trials": float(trial)}
            if math.isfinite(new) and new < loss:
                mu *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
                self.nu = 2.0
                out |= {"loss_after": new, "accepted": 1.0}
                break
            self._set(start, None)
            mu *= self.nu
            self.nu *= 2.0
            if mu > MAX_RELATIVE_DAMPING * scale:
                break
        self.mu = mu
        self.steps_done += 1
        self._update_average()
        return out


def run_lm_phase(optimizer: LevenbergMarquardt, next_system: Callable[[], ResidualSystem],
                 check: Callable[[Mapping[str, float]], None],
                 on_step: Callable[[dict[str, float]], None]) -> None:
    """Run ``optimizer`` until it has done ``settings.steps`` steps (resumable: it starts at
    ``optimizer.steps_done``).

    Args:
        next_system: the residual system of a fresh batch at the current parameters.
        check: called with the batch's unweighted loss terms before each step; raises on
            a NaN/Inf term (the NaN guard).
        on_step: called after each step with its log values (those of
            :meth:`LevenbergMarquardt.step` plus ``loss_pde``, ``loss_ic``, ``loss_bc`` of
            the batch before the step); the validation inside it may use
            :meth:`LevenbergMarquardt.averaged_parameters`.

    Ends with :meth:`LevenbergMarquardt.finish` (the model takes the iterate average).
    """
    while optimizer.steps_done < optimizer.settings.steps:
        system = next_system()
        check(system.terms)
        values = optimizer.step(system)
        on_step(values | system.terms)
    optimizer.finish()
