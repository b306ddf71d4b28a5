"""Values and partial derivatives of the network outputs that a PDE residual reads.

Names follow :mod:`pinnpce.pdes`: ``"u"`` is a value, ``"u_xx"`` is ∂²u/∂x²,
the letters after ``_`` being the differentiation variables (space names and
``t``).

Two implementations, equal to round-off (tests check 1e-12 in float64):

* :func:`taylor_derivatives` (default, ``pinn.derivatives: taylor``): forward-mode
  Taylor propagation through the MLP. For each differentiation variable s the
  univariate jet (h, h', h'', h''') is pushed through every layer in one pass:
  an affine layer maps every jet entry by W (the bias only enters h), an
  activation σ by Faà di Bruno,

      z = σ(a),  z' = σ'(a) a',  z'' = σ''(a) a'² + σ'(a) a'',
      z''' = σ'''(a) a'³ + 3 σ''(a) a' a'' + σ'(a) a''',

  so all derivatives cost about one forward pass with a wider batch. With
  ``pinn.ic: hard`` the output jet is mapped by
  :meth:`~pinnpce.pinn.network.ParametricMLP.output_jet` (exact series
  derivatives of w_0, Leibniz rule for φ(t) N). Mixed
  derivatives (``u_xy``) are not needed by any case and are refused.
* :func:`autograd_derivatives` (``pinn.derivatives: autograd``): nested
  ``torch.autograd.grad``, the reference.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from pinnpce.pinn.network import ParametricMLP

__all__ = ["parse_derivative", "taylor_derivatives", "autograd_derivatives", "compute_derivatives"]


def parse_derivative(
    name: str, components: Sequence[str], space_names: Sequence[str]
) -> tuple[int, tuple[int, ...]]:
    """``"u_xx"`` → (component index, input columns differentiated in order), e.g. (0, (0, 0)).

    Columns: space coordinates first, then ``t``, then ξ (not a derivative variable).
    """
    comp, _, variables = name.partition("_")
    if comp not in components:
        raise ValueError(
            f"derivative {name!r}: unknown component {comp!r}; have {tuple(components)}"
        )
    columns = {s: i for i, s in enumerate(space_names)} | {"t": len(space_names)}
    try:
        return components.index(comp), tuple(columns[v] for v in variables)
    except KeyError:
        raise ValueError(
            f"derivative {name!r}: variables must be among {sorted(columns)}"
        ) from None


def _activation_jet(kind: str, a: torch.Tensor, order: int) -> list[torch.Tensor]:
    """[σ(a), σ'(a), ..., σ^(order)(a)] for order ≤ 3."""
    if kind == "tanh":
        s = torch.tanh(a)
        d1 = 1.0 - s * s
        jet = [s, d1, -2.0 * s * d1, -2.0 * d1 * (d1 - 2.0 * s * s)]
    elif kind == "silu":
        g = torch.sigmoid(a)
        g1 = g * (1.0 - g)
        g2 = g1 * (1.0 - 2.0 * g)
        g3 = g2 * (1.0 - 2.0 * g) - 2.0 * g1 * g1
        jet = [a * g, g + a * g1, 2.0 * g1 + a * g2, 3.0 * g2 + a * g3]
    elif kind == "sin":
        s, c = torch.sin(a), torch.cos(a)
        jet = [s, c, -s, -c]
    else:
        raise ValueError(f"no derivative jet for activation {kind!r}")
    return jet[: order + 1]


def _column_orders(requests: dict[str, tuple[int, tuple[int, ...]]]) -> dict[int, int]:
    """Input column -> highest derivative order the parsed ``requests`` need (pure, order <= 3)."""
    orders: dict[int, int] = {}
    for name, (_, cols) in requests.items():
        if len(set(cols)) > 1:
            raise ValueError(f"derivative {name!r}: mixed derivatives need derivatives='autograd'")
        if len(cols) > 3:
            raise ValueError(f"derivative {name!r}: orders above 3 need derivatives='autograd'")
        if cols:
            orders[cols[0]] = max(orders.get(cols[0], 0), len(cols))
    return orders


def _activation_chain_rule(sig: list[torch.Tensor], a: torch.Tensor, orders: dict[int, int],
                           slot: dict[tuple[int, int], int]) -> torch.Tensor:
    """Jet of σ(a) by Faà di Bruno up to order 3: ``sig`` the σ^(i)(a_0) (each (N, width)),
    ``a`` the pre-activation jet (S, N, width); returns (S, N, width) in the same slots."""
    out = [sig[0]]
    for column, order in orders.items():
        a1 = a[slot[(column, 1)]]
        out.append(sig[1] * a1)
        if order >= 2:
            a2 = a[slot[(column, 2)]]
            out.append(sig[2] * a1 * a1 + sig[1] * a2)
        if order >= 3:
            a3 = a[slot[(column, 3)]]
            out.append(sig[3] * a1 * a1 * a1 + 3.0 * sig[2] * a1 * a2 + sig[1] * a3)
    return torch.stack(out)


def taylor_derivatives(
    model: ParametricMLP,
    inputs: torch.Tensor,
    names: Sequence[str],
    components: Sequence[str],
    space_names: Sequence[str],
    layer_streams: list[tuple[torch.Tensor, torch.Tensor]] | None = None,
) -> dict[str, torch.Tensor]:
    """Forward-mode Taylor propagation (module docstring). inputs ``(N, n_space + 2)``;
    returns name -> ``(N,)``.

    ``layer_streams``, when given, receives per layer ``(h (S, N, in), a (S, N, out))``: the
    jet entering the layer and a = h Wᵀ (the bias enters slot 0 after a), so
    ∂f/∂W = Σ_s (∂f/∂a_s)ᵀ h_s and ∂f/∂b = ∂f/∂a_0 for any f of the outputs
    (:mod:`pinnpce.pinn.residual_rows` builds per-point Jacobians from them)."""
    requests = {n: parse_derivative(n, components, space_names) for n in names}
    orders = _column_orders(requests)
    h, dh = model.embed_with_derivatives(inputs, orders)
    keys = list(dh)  # (column, k), k = 1..orders[column], grouped by column
    stream = torch.stack([h, *(dh[k] for k in keys)])  # (S, N, F)
    slot = {key: i + 1 for i, key in enumerate(keys)}
    max_order = max(orders.values(), default=0)
    layers = model.layers
    for index, layer in enumerate(layers):
        a = stream @ layer.weight.T  # (S, N, width)
        if layer_streams is not None:
            layer_streams.append((stream, a))
        value = a[0] + layer.bias
        if index == len(layers) - 1:
            stream = torch.cat([value.unsqueeze(0), a[1:]]) * model.output_scale.to(a.dtype)
            stream = model.output_jet(inputs, stream, keys)  # hard IC: w = w_0 + φ(t) N
            break
        sig = _activation_jet(model.activation, value, max_order)
        stream = _activation_chain_rule(sig, a, orders, slot)
    result: dict[str, torch.Tensor] = {}
    for name, (comp, cols) in requests.items():
        row = 0 if not cols else slot[(cols[0], len(cols))]
        result[name] = stream[row, :, comp]
    return result


def autograd_derivatives(
    model: ParametricMLP,
    inputs: torch.Tensor,
    names: Sequence[str],
    components: Sequence[str],
    space_names: Sequence[str],
) -> dict[str, torch.Tensor]:
    """Nested ``torch.autograd.grad`` (the reference). inputs ``(N, n_space + 2)``;
    returns name -> ``(N,)``. Keeps the graph (``create_graph=True``) for training."""
    requests = {n: parse_derivative(n, components, space_names) for n in names}
    x = inputs if inputs.requires_grad else inputs.detach().requires_grad_(True)
    out = model(x)
    cache: dict[tuple[int, tuple[int, ...]], torch.Tensor] = {}

    def get(comp: int, cols: tuple[int, ...]) -> torch.Tensor:
        key = (comp, cols)
        if key not in cache:
            if not cols:
                cache[key] = out[:, comp]
            else:
                lower = get(comp, cols[:-1])
                (grad,) = torch.autograd.grad(
                    lower, x, grad_outputs=torch.ones_like(lower), create_graph=True
                )
                cache[key] = grad[:, cols[-1]]
        return cache[key]

    return {name: get(comp, cols) for name, (comp, cols) in requests.items()}


def compute_derivatives(
    method: str,
    model: ParametricMLP,
    inputs: torch.Tensor,
    names: Sequence[str],
    components: Sequence[str],
    space_names: Sequence[str],
) -> dict[str, torch.Tensor]:
    """Dispatch on ``pinn.derivatives`` (``"taylor"`` or ``"autograd"``).

    ``inputs``: ``(N, n_space + 2)`` points, columns (x[, y], t, ξ). Returns name ->
    ``(N,)`` for every name in ``names`` (as :func:`taylor_derivatives`).
    """
    if method == "taylor":
        return taylor_derivatives(model, inputs, names, components, space_names)
    if method == "autograd":
        return autograd_derivatives(model, inputs, names, components, space_names)
    raise ValueError(f"pinn.derivatives: {method!r} is not one of ('taylor', 'autograd')")
