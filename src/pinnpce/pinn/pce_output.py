"""PCE-structured network output and the Gauss-projected (stochastic-Galerkin) PDE loss.

Opt-in with ``pinn.pce_output: P`` (P ≥ 1; 0 = off, the plain network of
:mod:`pinnpce.pinn.network`). The MLP then sees (x[, y], t) only and outputs
coefficient fields c_{c,k}(x, t), k = 0..P, per component c, and

    N_c(x, t, ξ) = Σ_{k=0}^{P} s_c r^k c_{c,k}(x, t) ψ_k(ξ),                 (1)

with ψ_k the orthonormal polynomial of the parameter's family (Legendre for
ξ ~ U[-1, 1], probabilists' Hermite for ξ ~ N(0, 1); E[ψ_j ψ_k] = δ_jk),
s_c the per-component output scale (RMS of the initial condition) and r the
ratio of consecutive coefficient sizes (``pinn.pce_output_ratio``; 0 = the
estimate of :func:`estimate_ratio`). ψ_k does not depend on x or t, so every
space/time derivative of N is the same sum over the c_{c,k} jets (the Taylor
path and autograd differentiate the same expression). The ξ-dependence is
exactly polynomial, so the PCE std of the surrogate is carried by the k ≥ 1
heads alone, not by the ξ-variation of the mean head's error.

Loss: each interior point (x, t) is evaluated at the Q-point Gauss rule
(ξ_q, w_q) of the family, Q = ⌈(3P + 2)/2⌉ (exact for the degree-3P products
of the projected quadratic residuals), and the residual R of each equation
is projected,

    R_k(x, t) = Σ_q w_q R(x, t, ξ_q) ψ_k(ξ_q),   k = 0..P,                 (2)

    L_PDE = mean_x [ Σ_k β_k R_k² + (Σ_q w_q R_q² − Σ_k R_k²) ],  β_k = r^(−b k),   (3)

b = ``pinn.pce_balance`` (default 1.5). With b = 0 this is the Gauss quadrature of the plain
E_ξ[R²]; with b = 2 each Galerkin component R_k counts relative to its own
size r^k, so the ξ-dependent residual (≈ r × the mean one) is resolved as
well as the mean. The remainder (degrees above P, truncation of the chaos)
keeps weight 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

__all__ = [
    "orthonormal_basis", "gauss_rule", "n_loss_nodes", "estimate_ratio", "expand_to_nodes",
    "combine_coefficients", "projected_residual_loss",
]

FAMILIES = ("legendre", "hermite")


def orthonormal_basis(family: str, xi: torch.Tensor, order: int) -> torch.Tensor:
    """ψ_0..ψ_P at ``xi (N,)`` → ``(N, P + 1)``, orthonormal under the family's measure.

    Legendre: ψ_k = √(2k+1) L_k(ξ), (k+1) L_{k+1} = (2k+1) ξ L_k − k L_{k−1};
    Hermite: ψ_k = He_k(ξ)/√(k!), He_{k+1} = ξ He_k − k He_{k−1}; any other
    ``pinnpce.pce`` family (``jacobi(...)``, ``laguerre(...)``): its orthonormal
    recurrence √b_{k+1} ψ_{k+1} = (ξ − a_k) ψ_k − √b_k ψ_{k−1}.
    """
    if family not in FAMILIES:
        return _recurrence_basis(_pce_family(family), xi, order)
    cols = [torch.ones_like(xi), xi]
    for k in range(1, order):
        if family == "legendre":
            cols.append(((2 * k + 1) * xi * cols[k] - k * cols[k - 1]) / (k + 1))
        else:
            cols.append(xi * cols[k] - k * cols[k - 1])
    cols = cols[: order + 1]
    norms = [math.sqrt(2 * k + 1) if family == "legendre" else 1.0 / math.sqrt(math.factorial(k))
             for k in range(order + 1)]
    return torch.stack([c * n for c, n in zip(cols, norms, strict=True)], dim=1)


def n_loss_nodes(order: int) -> int:
    """Q = ⌈(3P + 2)/2⌉ Gauss nodes for the projection (2) (module docstring)."""
    return (3 * order + 3) // 2


def gauss_rule(family: str, q: int) -> tuple[np.ndarray, np.ndarray]:
    """Q-point Gauss rule ``(nodes (Q,), weights (Q,))`` of the family's probability measure
    (weights sum to 1)."""
    if family == "legendre":
        x, w = np.polynomial.legendre.leggauss(q)
        return x, w / 2.0
    if family == "hermite":
        x, w = np.polynomial.hermite_e.hermegauss(q)
        return x, w / math.sqrt(2.0 * math.pi)
    from pinnpce import pce

    return pce.gauss_rule_1d(_pce_family(family), q)


def _pce_family(family: str) -> Any:
    """The ``pinnpce.pce`` family named ``family`` (ValueError naming it if unknown)."""
    from pinnpce import pce

    try:
        return pce.get_family(family)
    except pce.PCEError as exc:
        raise ValueError(f"pce_output: parameter family {family!r}: {exc}") from None


def _recurrence_basis(fam: Any, xi: torch.Tensor, order: int) -> torch.Tensor:
    """ψ_0..ψ_P of a ``pinnpce.pce`` family at ``xi (N,)`` by its three-term recurrence."""
    a, b = fam.recurrence_coefficients(order + 1)
    sqrt_b = np.sqrt(b)
    cols = [torch.ones_like(xi)]
    if order >= 1:
        cols.append((xi - float(a[0])) / float(sqrt_b[1]))
    for k in range(1, order):
        cols.append(((xi - float(a[k])) * cols[k] - float(sqrt_b[k]) * cols[k - 1])
                    / float(sqrt_b[k + 1]))
    return torch.stack(cols, dim=1)


def estimate_ratio(case: Any, n: int = 64) -> float:
    """r of eq. (1): the first-order sensitivity of a diffusion-dominated field to ξ,

        r = min(1, |ν(1) − ν(0)| · T · κ²),   κ² = RMS(Δw_0) / RMS(w_0),

    w_0 the initial condition at ξ = 0 on an ``n``^d periodic grid (Δ spectral);
    for Taylor–Green u ∝ exp(−2νt): r = δν T · 2, the size of ∂u/∂ξ at t = T
    relative to u.
    """
    from pinnpce.pdes.base import periodic_grid

    grids = np.meshgrid(*(periodic_grid(length, n) for length in case.lengths), indexing="ij")
    nu0 = float(case.parameter.from_standard(0.0))
    w0 = case.initial_condition(*grids, nu=nu0)
    k2 = sum(np.meshgrid(*((2 * np.pi * np.fft.fftfreq(n, d=length / n)) ** 2
                           for length in case.lengths), indexing="ij"))
    num = den = 0.0
    for c in case.ic_components:
        field = np.asarray(w0[c], dtype=np.float64)
        lap = np.real(np.fft.ifftn(-k2 * np.fft.fftn(field)))
        num += float(np.mean(lap**2))
        den += float(np.mean(field**2))
    if not den > 0:
        raise ValueError(f"case {case.name!r}: zero initial condition; set pinn.pce_output_ratio")
    dnu = abs(float(case.parameter.from_standard(1.0)) - nu0)
    return float(min(1.0, dnu * float(case.T) * math.sqrt(num / den)))


def expand_to_nodes(points: torch.Tensor, nodes: torch.Tensor) -> torch.Tensor:
    """``points (B, d)`` → ``(B·Q, d)``, row b·Q + q = point b with ξ (last column) = nodes[q]."""
    q = nodes.shape[0]
    out = points.repeat_interleave(q, dim=0).clone()
    out[:, -1] = nodes.to(points.dtype).repeat(points.shape[0])
    return out


def combine_coefficients(stream: torch.Tensor, psi: torch.Tensor, n_outputs: int
                         ) -> torch.Tensor:
    """Eq. (1) on a jet: ``stream (S, N, n_outputs·(P+1))`` (scaled coefficients, column
    c·(P+1) + k), ``psi (N, P+1)`` → ``(S, N, n_outputs)``."""
    s, n, width = stream.shape
    coef = stream.reshape(s, n, n_outputs, width // n_outputs)
    return (coef * psi[None, :, None, :].to(stream.dtype)).sum(dim=-1)


def projected_residual_loss(residuals: Sequence[torch.Tensor], psi_nodes: torch.Tensor,
                            weights: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """Eq. (3). residuals: per equation ``(B·Q,)`` in :func:`expand_to_nodes` order;
    psi_nodes ``(Q, P+1)`` = ψ_k(ξ_q); weights ``(Q,)`` (sum 1); beta ``(P+1,)``."""
    q = weights.shape[0]
    total = residuals[0].new_zeros(())
    for r in residuals:
        rq = r.reshape(-1, q)  # (B, Q)
        rk = (rq * weights) @ psi_nodes  # (B, P+1), eq. (2)
        full = (rq.square() * weights).sum(dim=1)
        proj = rk.square().sum(dim=1)
        total = total + ((rk.square() * beta).sum(dim=1) + (full - proj)).mean()
    return total
