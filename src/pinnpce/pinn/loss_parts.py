"""The parts of eq. loss_terms that both optimisers evaluate, computed in one place.

The first-order loss (:func:`pinnpce.pinn.training.loss_terms`, AdamW and L-BFGS) and the
residual rows of the Levenberg-Marquardt phase (:mod:`pinnpce.pinn.residual_rows`) need
the same two things of a case:

* :func:`periodic_face_derivatives`: per face coordinate, the names matched across the
  two faces by the penalty boundary loss (``pinn.bc: penalty``; the paper's periodic BC);
* :func:`projected_loss_quadrature`: the Gauss rule in ξ, the orthonormal ψ_k at its nodes
  and the weights β_k of the projected PDE loss (``pinn.pce_output``,
  :func:`pinnpce.pinn.pce_output.projected_residual_loss`).
"""

from __future__ import annotations

import torch

from pinnpce.pdes.base import PDECase
from pinnpce.pinn.config import PinnConfig
from pinnpce.pinn.pce_output import gauss_rule, n_loss_nodes, orthonormal_basis

__all__ = ["periodic_face_derivatives", "projected_loss_quadrature"]


def periodic_face_derivatives(case: PDECase) -> dict[int, list[str]]:
    """Per face coordinate s: names matched across the faces (value, ∂_s^k for k < max order).

    The max order of a component is the highest order of a pure ``s``-derivative among
    ``case.derivatives_needed`` (1 if none), e.g. KdV's ``u_xxx`` gives
    ``{0: ["u", "u_x", "u_xx"]}``.
    """
    space = case.space_names
    out: dict[int, list[str]] = {}
    for s, sname in enumerate(space):
        names: list[str] = []
        for comp in case.components:
            orders = [
                len(n.partition("_")[2]) for n in case.derivatives_needed
                if n.startswith(comp + "_") and set(n.partition("_")[2]) <= set(space)
            ]
            top = max(orders, default=1)
            names += [comp] + [f"{comp}_{sname * k}" for k in range(1, top)]
        out[s] = names
    return out


def projected_loss_quadrature(case: PDECase, cfg: PinnConfig, like: torch.Tensor, ratio: float
                              ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Gauss nodes (Q,), ψ_k(nodes) (Q, P+1), weights (Q,) and β_k = r^(−b k) (P+1,) of
    :func:`pinnpce.pinn.pce_output.projected_residual_loss` (eq. (2)-(3) there).

    Args:
        case: the PDE case (its parameter's PCE family).
        cfg: the pinn settings (``pce_output`` = P, ``pce_balance`` = b).
        like: ``(*any)``, a tensor whose dtype and device the results take.
        ratio: r, the network's coefficient ratio (``model.config.pce_ratio``).
    """
    order = int(cfg.pce_output)
    nodes, weights = gauss_rule(case.parameter.pce_family, n_loss_nodes(order))
    opts = {"dtype": like.dtype, "device": like.device}
    x = torch.as_tensor(nodes, **opts)
    psi = orthonormal_basis(case.parameter.pce_family, x, order)
    beta = torch.as_tensor([ratio ** (-cfg.pce_balance * k) for k in range(order + 1)], **opts)
    return x, psi, torch.as_tensor(weights, **opts), beta
