"""The loss of eq. loss_terms as a sum of squares, J(θ) = ‖r(θ)‖², and the Jacobian ∂r/∂θ.

Second-order training (:mod:`pinnpce.pinn.second_order`) needs the residual vector r
whose squared norm is the weighted loss of :func:`pinnpce.pinn.training.loss_terms`
on one batch, λ_PDE L_PDE + λ_IC L_IC + λ_BC L_BC, and its Jacobian. Rows of r:

* PDE, plain (eq. pinn_6): √(λ_PDE / B) R_e(x_b) for each point b and equation e;
* PDE, causal (``causal_bins`` > 0, :func:`~pinnpce.pinn.training._causal_residual_loss`):
  √(λ_PDE w_i / (n_b |bin i|)) R_e(x_b), i the time bin of x_b, with the causal weights
  w_i = exp(−ε Σ_{k<i} L_k) of the current θ held fixed (they are not differentiated in
  the loss either);
* PDE, PCE-projected (``pce_output`` = P > 0,
  :func:`~pinnpce.pinn.pce_output.projected_residual_loss`): with
  R_k = Σ_q w_q R(ξ_q) ψ_k(ξ_q) and the Gauss rule's discrete orthonormality
  (Σ_q w_q ψ_j ψ_k = δ_jk for j + k ≤ 2P ≤ 2Q − 1), eq. (3) there is

      Σ_k β_k R_k² + Σ_q w_q (R(ξ_q) − Σ_k R_k ψ_k(ξ_q))²,

  so the rows of a point are √(λ_PDE β_k / B) R_k (k = 0..P) and
  √(λ_PDE w_q / B) (R(ξ_q) − Σ_k R_k ψ_k(ξ_q)) (q = 1..Q), per equation;
* IC (``ic: soft``, eq. pinn_7): √(λ_IC / B_IC) (w_c(x_b, 0) − w_0,c(x_b)) per IC
  component; with ``ic: hard`` L_IC ≡ 0 by construction and there are no IC rows;
* BC (``bc: penalty``, eq. pinn_8): √(λ_BC / B_BC) (∂^k w(low) − ∂^k w(high)) per matched
  derivative of the pair's face (:func:`~pinnpce.pinn.loss_parts.periodic_face_derivatives`).

The Jacobian is built per point from the point's raw residuals (each depends on its own
point only) and then mapped by the same linear row map as r, so J = ∂r/∂θ exactly (with
the causal weights held fixed): for the PDE rows by one backward pass per equation
through the Taylor jets (:meth:`_InteriorResidual.point_jacobian`), for IC/BC rows (and
as the reference, ``reference_jacobian=True``) by ``torch.func.vmap(jacrev(...))``.
The residual is always evaluated with Taylor jets (nested ``torch.autograd.grad`` does
not run under vmap): with ``pinn.derivatives: autograd`` only the first-order and L-BFGS
phases use nested autograd (the two agree to round-off, tests/pinn/test_pinn_derivatives).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import torch
from torch import nn
from torch.func import functional_call, jacrev, vmap

from pinnpce.pdes.base import PDECase
from pinnpce.pinn.config import PinnConfig
from pinnpce.pinn.derivatives import compute_derivatives, taylor_derivatives
from pinnpce.pinn.loss_parts import periodic_face_derivatives, projected_loss_quadrature
from pinnpce.pinn.network import ParametricMLP
from pinnpce.pinn.pce_output import expand_to_nodes
from pinnpce.pinn.xi_rules import residual_at_points

__all__ = ["ResidualSystem", "residual_system", "flat_parameters"]

#: Points per vmap chunk of the Jacobian (bounds the temporary memory, not the result).
JACOBIAN_CHUNK = 256
#: Points per chunk of the per-point interior Jacobian (:meth:`_InteriorResidual.point_jacobian`).
POINT_JACOBIAN_CHUNK = 512


class _InteriorResidual(nn.Module):
    """``forward(x (n, d)) -> (n, n_eq)``: the raw PDE residuals R_e at each point."""

    def __init__(self, model: ParametricMLP, case: PDECase, cfg: PinnConfig) -> None:
        super().__init__()
        self.model, self.case, self.method = model, case, cfg.derivatives

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        case = self.case
        d = compute_derivatives(self.method, self.model, x, case.derivatives_needed,
                                case.components, case.space_names)
        return torch.stack(list(residual_at_points(case, d, x)), dim=-1)

    def point_jacobian(self, x: torch.Tensor) -> torch.Tensor | None:
        """∂R_e(x_n)/∂θ ``(n, n_eq, P)`` from one backward pass per equation (None when the
        trainable parameters are not exactly the layers' weights and biases).

        Each R_e(x_n) depends on point n only, so the gradient of Σ_n R_e(x_n) with respect
        to the pre-activation jets a_l (S, n, out) of :func:`taylor_derivatives` holds every
        point's δ_l = ∂R_e(x_n)/∂a_l, and ∂R_e(x_n)/∂W_l = Σ_s δ_{l,s,n} h_{l,s,n}ᵀ,
        ∂R_e(x_n)/∂b_l = δ_{l,0,n} (h_l the jet entering layer l).
        """
        model, case = self.model, self.case
        expected = [f"layers.{i}.{kind}" for i in range(len(model.layers))
                    for kind in ("weight", "bias")]
        if [name for name, _ in flat_parameters(model)] != expected:
            return None
        streams: list[tuple[torch.Tensor, torch.Tensor]] = []
        with torch.enable_grad():
            d = taylor_derivatives(model, x, case.derivatives_needed, case.components,
                                   case.space_names, layer_streams=streams)
            residuals = residual_at_points(case, d, x)
            per_equation = []
            for e, r in enumerate(residuals):
                grads = torch.autograd.grad(r.sum(), [a for _, a in streams],
                                            retain_graph=e < len(residuals) - 1)
                with torch.no_grad():
                    blocks = []
                    for (h, _), g in zip(streams, grads, strict=True):
                        blocks += [torch.einsum("sno,sni->noi", g, h).reshape(len(x), -1),
                                   g[0]]
                    per_equation.append(torch.cat(blocks, dim=1))
        return torch.stack(per_equation, dim=1)


class _InitialMisfit(nn.Module):
    """``forward(x (n, d), target (n, n_ic)) -> (n, n_ic)``: w(x, 0) − w_0(x) (soft IC)."""

    def __init__(self, model: ParametricMLP, index: Sequence[int]) -> None:
        super().__init__()
        self.model, self.index = model, list(index)

    def forward(self, x: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return self.model(x)[:, self.index] - target


class _BoundaryMismatch(nn.Module):
    """``forward(low (n, d), high (n, d)) -> (n, len(names))``: ∂^k w(low) − ∂^k w(high)."""

    def __init__(self, model: ParametricMLP, case: PDECase, cfg: PinnConfig,
                 names: Sequence[str]) -> None:
        super().__init__()
        self.model, self.case, self.method, self.names = model, case, cfg.derivatives, names

    def forward(self, low: torch.Tensor, high: torch.Tensor) -> torch.Tensor:
        case = self.case
        both = compute_derivatives(self.method, self.model, torch.cat([low, high]),
                                   self.names, case.components, case.space_names)
        n = low.shape[0]
        return torch.stack([both[k][:n] - both[k][n:] for k in self.names], dim=-1)


RowMap = Callable[[torch.Tensor], torch.Tensor]


@dataclass
class _Group:
    """One block of rows: ``rows(module(*args))`` with ``rows`` linear in its argument.

    ``module(*args) -> (n, k)``; ``rows`` maps ``(n, k, *trailing) -> (m_g, *trailing)``.
    """

    module: nn.Module
    args: tuple[torch.Tensor, ...]
    rows: RowMap
    term: str  # "loss_pde", "loss_ic" or "loss_bc"
    weight: float  # its λ (the unweighted term is ‖rows‖² / λ)


def flat_parameters(model: nn.Module) -> list[tuple[str, torch.Tensor]]:
    """The trainable parameters in the order of the columns of the Jacobian.

    Returns:
        ``[(name, p)]``, each ``p`` a tensor ``(*shape)`` of its own shape.
    """
    return [(name, p) for name, p in model.named_parameters() if p.requires_grad]


class ResidualSystem:
    """r(θ) and ∂r/∂θ of one batch (module docstring).

    Attributes:
        residual: ``(m,)`` r at the θ it was built for (detached).
        terms: the unweighted loss terms ``loss_pde``, ``loss_ic``, ``loss_bc`` at that θ
            (‖rows of the term‖² / λ; 0 for a term without rows).
        n_parameters: P, the number of columns of the Jacobian.
    """

    def __init__(self, groups: list[_Group], model: nn.Module,
                 reference_jacobian: bool = False) -> None:
        self._groups = groups
        self.reference_jacobian = reference_jacobian
        self._model = model
        self._names = [name for name, _ in flat_parameters(model)]
        self.n_parameters = sum(p.numel() for _, p in flat_parameters(model))
        with torch.no_grad():
            parts = self._parts()
        self.residual = torch.cat(parts)
        self.terms = {"loss_pde": 0.0, "loss_ic": 0.0, "loss_bc": 0.0}
        for group, part in zip(groups, parts, strict=True):
            if group.weight > 0:
                self.terms[group.term] += float(part.double().square().sum()) / group.weight

    def _parts(self) -> list[torch.Tensor]:
        return [g.rows(g.module(*g.args)).reshape(-1) for g in self._groups]

    def _evaluate(self) -> torch.Tensor:
        return torch.cat(self._parts())

    def residual_at_current(self) -> torch.Tensor:
        """r at the model's current parameters with the row weights of this system ``(m,)``."""
        with torch.no_grad():
            return self._evaluate()

    def jacobian(self) -> torch.Tensor:
        """∂r/∂θ ``(m, P)`` at the model's current parameters (columns: :func:`flat_parameters`)."""
        blocks = [self._group_jacobian(g) for g in self._groups]
        return torch.cat(blocks)

    def _group_jacobian(self, group: _Group) -> torch.Tensor:
        module = group.module
        if isinstance(module, _InteriorResidual) and not self.reference_jacobian:
            chunks = [module.point_jacobian(x.detach())
                      for x in torch.split(group.args[0], POINT_JACOBIAN_CHUNK)]
            if all(c is not None for c in chunks):
                return group.rows(torch.cat(chunks)).reshape(-1, self.n_parameters)
        prefix = _prefix_of(module, self._model)
        params = {prefix + name: p.detach() for name, p in flat_parameters(self._model)}

        def one(theta: Mapping[str, torch.Tensor], *point: torch.Tensor) -> torch.Tensor:
            return functional_call(module, dict(theta), tuple(a.unsqueeze(0) for a in point))[0]

        jac = vmap(jacrev(one), in_dims=(None, *([0] * len(group.args))),
                   chunk_size=JACOBIAN_CHUNK)(params, *group.args)
        n, k = group.args[0].shape[0], jac[prefix + self._names[0]].shape[1]
        full = torch.cat([jac[prefix + name].reshape(n, k, -1) for name in self._names], dim=2)
        return group.rows(full).reshape(-1, self.n_parameters)


def _prefix_of(module: nn.Module, model: nn.Module) -> str:
    for name, child in module.named_children():
        if child is model:
            return name + "."
    raise ValueError("residual group module does not hold the model")


def residual_system(model: ParametricMLP, case: PDECase, cfg: PinnConfig,
                    batch: Mapping[str, torch.Tensor], reference_jacobian: bool = False
                    ) -> ResidualSystem:
    """The :class:`ResidualSystem` of ``batch`` (the keys of ``training._batch``) at the
    model's current parameters; ‖r‖² equals the weighted loss of ``loss_terms`` on it
    (``reference_jacobian``: every block by vmap/jacrev, module docstring).

    ``batch``: ``{"interior": (B_q, d), "ic": (B_ic, d), "ic_targets": (B_ic, n_ic_comp)[,
    "bc_low", "bc_high": (B_bc, d), "bc_face": (B_bc,)]}``.
    """
    cfg = replace(cfg, derivatives="taylor")  # vmap needs the jets (module docstring)
    groups = [_interior_group(model, case, cfg, batch["interior"])]
    if cfg.ic == "soft" and cfg.lambda_ic > 0:
        ic = batch["ic"]
        scale = (cfg.lambda_ic / len(ic)) ** 0.5
        index = [case.components.index(c) for c in case.ic_components]
        groups.append(_Group(_InitialMisfit(model, index), (ic, batch["ic_targets"]),
                             lambda v, s=scale: s * v, "loss_ic", cfg.lambda_ic))
    if cfg.bc == "penalty" and cfg.lambda_bc > 0 and batch.get("bc_low") is not None:
        low, high, face = batch["bc_low"], batch["bc_high"], batch["bc_face"]
        scale = (cfg.lambda_bc / max(len(low), 1)) ** 0.5
        for s, names in periodic_face_derivatives(case).items():
            mask = face == s
            if bool(mask.any()):
                groups.append(_Group(_BoundaryMismatch(model, case, cfg, names),
                                     (low[mask], high[mask]), lambda v, s=scale: s * v,
                                     "loss_bc", cfg.lambda_bc))
    return ResidualSystem(groups, model, reference_jacobian)


def _interior_group(model: ParametricMLP, case: PDECase, cfg: PinnConfig,
                    interior: torch.Tensor) -> _Group:
    module = _InteriorResidual(model, case, cfg)
    lam = cfg.lambda_pde
    if cfg.pce_output:
        nodes, psi, weights, beta = projected_loss_quadrature(case, cfg, interior,
                                                               model.config.pce_ratio)
        q = len(nodes)
        points = interior[: max(1, len(interior) // q)]
        expanded = expand_to_nodes(points, nodes)
        scale = (lam / len(points)) ** 0.5
        return _Group(module, (expanded,), _projected_rows(psi, weights, beta, q, scale),
                      "loss_pde", lam)
    if cfg.causal_bins:
        with torch.no_grad():
            r2 = module(interior).square().sum(dim=1)
        row_scale = _causal_row_scale(r2, interior[:, len(case.lengths)], float(case.T),
                                      cfg.causal_bins, cfg.causal_eps) * lam ** 0.5
        return _Group(module, (interior,), lambda v: _scale_rows(v, row_scale), "loss_pde", lam)
    scale = (lam / len(interior)) ** 0.5
    return _Group(module, (interior,), lambda v: scale * v, "loss_pde", lam)


def _scale_rows(values: torch.Tensor, row_scale: torch.Tensor) -> torch.Tensor:
    """``values (n, k, *trailing)`` times ``row_scale (n,)`` along the first axis."""
    return values * row_scale.reshape(-1, *([1] * (values.ndim - 1))).to(values.dtype)


def _causal_row_scale(r2: torch.Tensor, t: torch.Tensor, T: float, bins: int, eps: float
                      ) -> torch.Tensor:
    """√(w_i / (n_b |bin i|)) per point ``(B,)`` (weights of ``_causal_residual_loss``)."""
    idx = torch.clamp((t * (bins / T)).long(), 0, bins - 1)
    total = r2.new_zeros(bins).index_add(0, idx, r2)
    count = torch.bincount(idx, minlength=bins).to(r2.dtype)
    per_bin = total / torch.clamp(count, min=1.0)
    weights = torch.exp(-eps * (torch.cumsum(per_bin, 0) - per_bin))
    return torch.sqrt(weights[idx] / (bins * torch.clamp(count[idx], min=1.0)))


def _projected_rows(psi: torch.Tensor, weights: torch.Tensor, beta: torch.Tensor, q: int,
                    scale: float) -> RowMap:
    """Row map of the projected loss: ``(B·Q, n_eq, *trailing) -> (B·n_eq·(P+1+Q), *trailing)``.

    psi ``(Q, P+1)``, weights ``(Q,)``, beta ``(P+1,)`` (module docstring).
    """
    sqrt_w, sqrt_beta = weights.sqrt(), beta.sqrt()

    def rows(values: torch.Tensor) -> torch.Tensor:
        trailing = values.shape[2:]
        v = values.reshape(-1, q, values.shape[1], *trailing)  # (B, Q, n_eq, ...)
        p, w, sw, sb = (a.to(v.dtype) for a in (psi, weights, sqrt_w, sqrt_beta))
        shape = (1, q, 1, *([1] * len(trailing)))
        rk = torch.einsum("bqe...,qk->bke...", v * w.reshape(shape), p)  # (B, P+1, n_eq, ...)
        rest = v - torch.einsum("bke...,qk->bqe...", rk, p)
        out = torch.cat([rk * sb.reshape(1, -1, *([1] * (rk.ndim - 2))),
                         rest * sw.reshape(shape)], dim=1)
        return scale * out.reshape(-1, *trailing)

    return rows
