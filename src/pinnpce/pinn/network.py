"""The parametric PINN model: an MLP on (x[, y], t, ξ) with an exactly periodic input embedding.

Input features (``bc="fourier"``, the default): for each periodic space
coordinate s with box length L,

    φ_k(s) = cos(2πks/L), sin(2πks/L),   k = 1..K   (K = ``fourier_modes``),

so the network and every one of its derivatives is exactly L-periodic and the
boundary loss of eq. pinn_8 vanishes identically. With ``bc="penalty"`` (the
paper's choice) the raw coordinate enters, normalised to [-1, 1], and
periodicity is taught by the penalty loss. Time enters as τ = 2t/T − 1 and the
standard variable as ξ/ξ_scale (ξ_scale = 1 for Legendre ξ ∈ [-1, 1], 3 for
Hermite).

Layout: ``inputs (N, n_space + 2)`` with columns ``[x, (y), t, ξ]``;
outputs ``(N, n_outputs)`` in the case's ``components`` order.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn

__all__ = ["NetworkConfig", "ParametricMLP", "ACTIVATIONS", "NetworkConfigError"]

ACTIVATIONS = ("tanh", "silu", "sin")
BC_MODES = ("fourier", "penalty")


class NetworkConfigError(ValueError):
    """An invalid ``pinn`` network setting (the message names the key)."""


@dataclass(frozen=True)
class NetworkConfig:
    """Everything needed to rebuild the network (stored in the model file).

    Attributes:
        lengths: periodic box length per space dimension, e.g. ``(4.0,)``.
        T: final time (t ∈ [0, T]).
        n_outputs: number of output fields (``len(case.components)``).
        hidden: hidden-layer widths, e.g. ``(60, 60, 40)``.
        activation: one of :data:`ACTIVATIONS`.
        fourier_modes: K, modes per space dimension in the periodic embedding.
        bc: ``"fourier"`` (exact periodicity) or ``"penalty"`` (raw x, penalty loss).
        xi_scale: ξ is divided by this before entering the network.
        output_scale: per-output factor s_c applied to the last layer,
            w_c = s_c · (W h + b)_c (empty: all 1), so that an O(1) network
            output is a field of the size of the initial condition.
    """

    lengths: tuple[float, ...]
    T: float
    n_outputs: int
    hidden: tuple[int, ...] = (60, 60, 40)
    activation: str = "tanh"
    fourier_modes: int = 8
    bc: str = "fourier"
    xi_scale: float = 1.0
    output_scale: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.activation not in ACTIVATIONS:
            raise NetworkConfigError(
                f"pinn.activation: {self.activation!r} is not supported; use one of {ACTIVATIONS}"
            )
        if self.bc not in BC_MODES:
            raise NetworkConfigError(f"pinn.bc: {self.bc!r} is not one of {BC_MODES}")
        if not self.hidden or any(int(w) < 1 for w in self.hidden):
            raise NetworkConfigError(f"pinn.hidden: need >= 1 positive widths, got {self.hidden}")
        if self.bc == "fourier" and self.fourier_modes < 1:
            raise NetworkConfigError(
                f"pinn.fourier_modes must be >= 1 with bc: fourier, got {self.fourier_modes}"
            )
        if self.output_scale and (len(self.output_scale) != self.n_outputs
                                  or not all(v > 0 for v in self.output_scale)):
            raise NetworkConfigError(
                f"output_scale needs {self.n_outputs} positive values, got {self.output_scale}"
            )

    @property
    def n_space(self) -> int:
        return len(self.lengths)

    @property
    def n_features(self) -> int:
        per_space = 2 * self.fourier_modes if self.bc == "fourier" else 1
        return per_space * self.n_space + 2

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NetworkConfig:
        data = dict(data)
        data["lengths"] = tuple(float(v) for v in data["lengths"])
        data["hidden"] = tuple(int(v) for v in data["hidden"])
        data["output_scale"] = tuple(float(v) for v in data.get("output_scale", ()))
        return cls(**data)


class ParametricMLP(nn.Module):
    """w_θ(x[, y], t, ξ): embedding (see module docstring) → MLP → ``n_outputs`` fields.

    ``forward(inputs)``: inputs ``(N, n_space + 2)`` → ``(N, n_outputs)``.
    The embedding and its derivatives are exposed to :mod:`pinnpce.pinn.derivatives`
    through :meth:`embed_with_derivatives`.
    """

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        widths = [config.n_features, *config.hidden, config.n_outputs]
        self.layers = nn.ModuleList(
            nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:], strict=True)
        )
        for layer in self.layers:
            nn.init.xavier_normal_(layer.weight)
            nn.init.zeros_(layer.bias)
        k = torch.arange(1, config.fourier_modes + 1, dtype=torch.float64)
        self.register_buffer(
            "wavenumbers",
            torch.stack([2.0 * math.pi * k / length for length in config.lengths])
            if config.bc == "fourier" else torch.zeros(config.n_space, 0, dtype=torch.float64),
            persistent=False,
        )
        scale = config.output_scale or (1.0,) * config.n_outputs
        self.register_buffer("output_scale", torch.tensor(scale, dtype=torch.float64),
                             persistent=False)

    @property
    def activation(self) -> str:
        return self.config.activation

    def embed_with_derivatives(
        self, inputs: torch.Tensor, orders: dict[int, int]
    ) -> tuple[torch.Tensor, dict[tuple[int, int], torch.Tensor]]:
        """Features φ and their derivatives ∂^k φ/∂(input column c)^k.

        Args:
            inputs: ``(N, n_space + 2)`` raw coordinates ``[x, (y), t, ξ]``.
            orders: input column -> highest derivative order needed.

        Returns:
            ``(features (N, F), {(column, k): (N, F)})`` for k = 1..orders[column].
        """
        cfg = self.config
        n_space = cfg.n_space
        dtype = inputs.dtype
        blocks: list[torch.Tensor] = []
        # derivative blocks per (column, k): list aligned with ``blocks``
        deriv_blocks: dict[tuple[int, int], list[torch.Tensor]] = {
            (c, k): [] for c, kmax in orders.items() for k in range(1, kmax + 1)
        }
        n = inputs.shape[0]
        for s in range(n_space):
            coord = inputs[:, s : s + 1]
            if cfg.bc == "fourier":
                omega = self.wavenumbers[s].to(dtype)
                phase = coord * omega
                blocks.append(torch.cat([torch.cos(phase), torch.sin(phase)], dim=1))
                for (c, k), out in deriv_blocks.items():
                    if c == s:
                        # d^k/ds^k cos(ωs) = ω^k cos(ωs + kπ/2); same for sin.
                        shifted = phase + k * math.pi / 2
                        scale = torch.cat([omega, omega]) ** k
                        out.append(torch.cat([torch.cos(shifted), torch.sin(shifted)], 1) * scale)
                    else:
                        out.append(inputs.new_zeros(n, 2 * cfg.fourier_modes))
            else:
                blocks.append(2.0 * coord / cfg.lengths[s] - 1.0)
                for (c, k), out in deriv_blocks.items():
                    value = 2.0 / cfg.lengths[s] if (c == s and k == 1) else 0.0
                    out.append(inputs.new_full((n, 1), value))
        t_col, xi_col = n_space, n_space + 1
        blocks.append(2.0 * inputs[:, t_col : t_col + 1] / cfg.T - 1.0)
        blocks.append(inputs[:, xi_col : xi_col + 1] / cfg.xi_scale)
        for (c, k), out in deriv_blocks.items():
            out.append(inputs.new_full((n, 1), 2.0 / cfg.T if (c == t_col and k == 1) else 0.0))
            out.append(inputs.new_full((n, 1), 1.0 / cfg.xi_scale if (c == xi_col and k == 1)
                                       else 0.0))
        features = torch.cat(blocks, dim=1)
        return features, {key: torch.cat(out, dim=1) for key, out in deriv_blocks.items()}

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """``inputs (N, n_space + 2)`` → outputs ``(N, n_outputs)``."""
        h, _ = self.embed_with_derivatives(inputs, {})
        act = _ACTIVATION_FUNCTIONS[self.config.activation]
        for layer in self.layers[:-1]:
            h = act(layer(h))
        return self.layers[-1](h) * self.output_scale.to(h.dtype)


_ACTIVATION_FUNCTIONS = {"tanh": torch.tanh, "silu": torch.nn.functional.silu, "sin": torch.sin}
