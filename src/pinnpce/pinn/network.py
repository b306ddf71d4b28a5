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

Initial condition (``ic``): ``"soft"`` (the paper's penalty L_IC, eq. pinn_7)
leaves the MLP output N as the field; ``"hard"`` sets, for each component
constrained by the initial condition,

    w_c(x, t, ξ) = w_0,c(x; ξ) + φ(t) N_c(x, t, ξ),
    φ(t) = t/T (``ic_time: linear``)  or  1 − exp(−t/(s T)) (``ic_time: exp``),

with s = ``ic_time_scale`` and w_0 the Fourier/Chebyshev series of
:mod:`pinnpce.pinn.initial` (float64 tables, kept float64 when the network is
cast), so w(x, 0, ξ) = w_0 exactly.

Layout: ``inputs (N, n_space + 1 + M)`` with columns ``[x, (y), t, ξ_1..ξ_M]`` (M =
``n_xi`` uncertain parameters, 1 by default: ``[x, (y), t, ξ]``); outputs
``(N, n_outputs)`` in the case's ``components`` order. With M > 1 each ξ_k enters as
ξ_k/ξ_scale_k; the hard initial condition and the PCE-structured output are 1-D in ξ
and refuse M > 1.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn

__all__ = ["NetworkConfig", "ParametricMLP", "ACTIVATIONS", "NetworkConfigError"]

ACTIVATIONS = ("tanh", "silu", "sin")
BC_MODES = ("fourier", "penalty")
IC_MODES = ("soft", "hard")
IC_TIME = ("linear", "exp")


class NetworkConfigError(ValueError):
    """An invalid ``pinn`` network setting (the message names the key)."""


#: Largest number of weights a network may have (refused before any layer is allocated).
MAX_NETWORK_PARAMETERS = 10**8


def _is_int(value: Any) -> bool:
    """An integer (Python or numpy), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_positive_real(value: Any) -> bool:
    """A finite real number > 0 (Python or numpy), not a bool."""
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0)


def _check_field_types(cfg: Any) -> None:
    """Raise NetworkConfigError naming the first field of a :class:`NetworkConfig` of the
    wrong type (sizes not integers, lengths and scales not positive finite numbers, names
    not strings) or a network above :data:`MAX_NETWORK_PARAMETERS` weights."""
    lengths = cfg.lengths
    if (not isinstance(lengths, tuple | list) or not lengths
            or not all(_is_positive_real(v) for v in lengths)):
        raise NetworkConfigError(f"lengths must be positive box lengths, got {lengths!r:.40}")
    for name in ("T", "xi_scale", "pce_ratio"):
        if not _is_positive_real(getattr(cfg, name)):
            raise NetworkConfigError(f"{name} must be a positive number, got "
                                     f"{getattr(cfg, name)!r:.40}")
    for name, least in (("n_outputs", 1), ("n_xi", 1), ("fourier_modes", None),
                        ("pce_order", None)):
        value = getattr(cfg, name)
        if not _is_int(value) or (least is not None and value < least):
            bound = "" if least is None else f" >= {least}"
            raise NetworkConfigError(f"{name} must be an integer{bound}, got {value!r:.40}")
    for name in ("activation", "bc", "ic", "ic_time", "pce_family"):
        if not isinstance(getattr(cfg, name), str):
            raise NetworkConfigError(f"pinn.{name} must be a name, got {getattr(cfg, name)!r:.40}")
    for name in ("hidden", "ic_index", "ic_table_shape"):
        if not isinstance(getattr(cfg, name), tuple | list) or not all(
                _is_int(v) for v in getattr(cfg, name)):
            raise NetworkConfigError(f"{'pinn.' * (name == 'hidden')}{name} must be a list of "
                                     f"integers, got {getattr(cfg, name)!r:.40}")
    for name in ("output_scale", "xi_scales"):
        if not isinstance(getattr(cfg, name), tuple | list) or not all(
                _is_positive_real(v) for v in getattr(cfg, name)):
            raise NetworkConfigError(f"{name} must be positive numbers, got "
                                     f"{getattr(cfg, name)!r:.40}")
    widths = [2 * cfg.fourier_modes * len(lengths) + 1 + cfg.n_xi, *cfg.hidden,
              cfg.n_outputs * (cfg.pce_order + 1)]
    weights = sum((int(a) + 1) * int(b) for a, b in zip(widths[:-1], widths[1:], strict=True))
    if weights > MAX_NETWORK_PARAMETERS:
        raise NetworkConfigError(
            f"pinn.hidden {tuple(cfg.hidden)} gives {weights} weights, above the budget of "
            f"{MAX_NETWORK_PARAMETERS} (pinnpce.pinn.network.MAX_NETWORK_PARAMETERS)")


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
        ic: ``"soft"`` or ``"hard"`` (module docstring).
        ic_time: φ(t) of the hard constraint, ``"linear"`` or ``"exp"``.
        ic_time_scale: s in φ = 1 − exp(−t/(s T)).
        ic_index: output columns of the IC components (hard only).
        ic_table_shape: ``(n_modes, n_ic, Q)`` of the series tables (hard only; Q Chebyshev
            coefficients in ξ, a tensor interpolant with n_xi > 1: :mod:`pinnpce.pinn.initial`).
        pce_order: P of the PCE-structured output (0: off; :mod:`pinnpce.pinn.pce_output`).
        pce_ratio: r, coefficient k is scaled by output_scale · r^k.
        pce_family: the ``pinnpce.pce`` family name of ξ (``"legendre"``, ``"hermite"``,
            ``"jacobi(alpha=…,beta=…)"``, ``"laguerre(shape=…)"``), the ψ_k of the output.
        n_xi: M, the number of ξ columns (uncertain parameters).
        xi_scales: ξ_k is divided by xi_scales[k - 2] for k >= 2 (M > 1; ξ_1 by ``xi_scale``).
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
    ic: str = "soft"
    ic_time: str = "linear"
    ic_time_scale: float = 0.1
    ic_index: tuple[int, ...] = ()
    ic_table_shape: tuple[int, ...] = ()
    pce_order: int = 0
    pce_ratio: float = 1.0
    pce_family: str = "legendre"
    n_xi: int = 1
    xi_scales: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _check_field_types(self)
        if self.n_xi < 1 or len(self.xi_scales) != self.n_xi - 1:
            raise NetworkConfigError(
                f"n_xi = {self.n_xi} needs n_xi - 1 further xi scales, got {self.xi_scales}")
        if self.n_xi > 1 and self.pce_order:
            raise NetworkConfigError(
                f"pinn.pce_output is one-dimensional in xi; with M = {self.n_xi} uncertain "
                "parameters set pinn.pce_output: 0")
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
        if self.ic not in IC_MODES:
            raise NetworkConfigError(f"pinn.ic: {self.ic!r} is not one of {IC_MODES}")
        if self.ic_time not in IC_TIME:
            raise NetworkConfigError(f"pinn.ic_time: {self.ic_time!r} is not one of {IC_TIME}")
        if not self.ic_time_scale > 0:
            raise NetworkConfigError(f"pinn.ic_time_scale must be > 0, got {self.ic_time_scale}")
        if self.ic == "hard" and (len(self.ic_table_shape) != 3 or not self.ic_index
                                  or len(self.ic_index) != self.ic_table_shape[1]
                                  or not all(0 <= i < self.n_outputs for i in self.ic_index)):
            raise NetworkConfigError(
                f"ic: hard needs ic_index (output columns) and ic_table_shape (n_modes, n_ic, M) "
                f"that agree, got {self.ic_index} and {self.ic_table_shape}; build the network "
                "with pinnpce.pinn.training.make_network")
        if self.pce_order < 0 or not self.pce_ratio > 0:
            raise NetworkConfigError(
                f"pinn.pce_output must be >= 0 and its ratio > 0, got {self.pce_order}, "
                f"{self.pce_ratio}")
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
        # t, then one column per ξ_k (none with pce_output: ξ enters through ψ_k(ξ))
        return per_space * self.n_space + 1 + (0 if self.pce_order else self.n_xi)

    @property
    def n_raw_outputs(self) -> int:
        """Width of the last layer: n_outputs, or n_outputs·(P+1) coefficients (pce_output)."""
        return self.n_outputs * (self.pce_order + 1)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NetworkConfig:
        data = dict(data)
        data["lengths"] = tuple(float(v) for v in data["lengths"])
        data["hidden"] = tuple(int(v) for v in data["hidden"])
        data["output_scale"] = tuple(float(v) for v in data.get("output_scale", ()))
        data["ic_index"] = tuple(int(v) for v in data.get("ic_index", ()))
        data["ic_table_shape"] = tuple(int(v) for v in data.get("ic_table_shape", ()))
        data["xi_scales"] = tuple(float(v) for v in data.get("xi_scales", ()))
        return cls(**data)


class HardICTables(nn.Module):
    """Float64 buffers of the initial-condition series (:mod:`pinnpce.pinn.initial`).

    Casting the network (``.float()``, ``.to(dtype)``) moves these to the new
    device but keeps them float64, so the model file and a float64 evaluation
    hold the series to round-off; :meth:`tables` casts them per call.
    """

    def __init__(self, n_modes: int, n_ic: int, m: int, n_space: int, n_xi: int = 1) -> None:
        super().__init__()
        f64 = torch.float64
        self.register_buffer("wavevectors", torch.zeros(n_modes, n_space, dtype=f64))
        self.register_buffer("coef_re", torch.zeros(n_modes, n_ic, m, dtype=f64))
        self.register_buffer("coef_im", torch.zeros(n_modes, n_ic, m, dtype=f64))
        if n_xi == 1:
            self.register_buffer("xi_range", torch.tensor([-1.0, 1.0], dtype=f64))
        else:  # a tensor interpolant: the interval and the point count of each ξ_k
            self.register_buffer("xi_range", torch.zeros(n_xi, 2, dtype=f64))
            self.register_buffer("xi_points", torch.ones(n_xi, dtype=f64))
        self.register_buffer("lengths", torch.ones(n_space, dtype=f64))

    def _apply(self, fn: Any, recurse: bool = True) -> HardICTables:  # noqa: ARG002
        for key, buf in self._buffers.items():
            if buf is not None:
                self._buffers[key] = buf.to(device=fn(buf).device)
        return self

    def tables(self) -> dict[str, torch.Tensor]:
        return dict(self._buffers.items())  # type: ignore[arg-type]


class ParametricMLP(nn.Module):
    """w_θ(x[, y], t, ξ): embedding (see module docstring) → MLP → ``n_outputs`` fields.

    ``forward(inputs)``: inputs ``(N, n_space + 1 + M)`` → ``(N, n_outputs)``.
    The embedding and its derivatives are exposed to :mod:`pinnpce.pinn.derivatives`
    through :meth:`embed_with_derivatives`.
    """

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        widths = [config.n_features, *config.hidden, config.n_raw_outputs]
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
        # pce_output: s_c r^k for coefficient column c·(P+1) + k (pinnpce.pinn.pce_output eq. 1)
        scale = tuple(v * config.pce_ratio**k for v in scale for k in range(config.pce_order + 1))
        self.register_buffer("output_scale", torch.tensor(scale, dtype=torch.float64),
                             persistent=False)
        self.hard_ic: HardICTables | None = None
        if config.ic == "hard":
            n_modes, n_ic, m = config.ic_table_shape
            self.hard_ic = HardICTables(n_modes, n_ic, m, config.n_space, config.n_xi)

    @property
    def activation(self) -> str:
        return self.config.activation

    def embed_with_derivatives(
        self, inputs: torch.Tensor, orders: dict[int, int]
    ) -> tuple[torch.Tensor, dict[tuple[int, int], torch.Tensor]]:
        """Features φ and their derivatives ∂^k φ/∂(input column c)^k.

        Args:
            inputs: ``(N, n_space + 1 + M)`` raw coordinates ``[x, (y), t, ξ_1..ξ_M]``.
            orders: input column -> highest derivative order needed.

        Returns:
            ``(features (N, F), {(column, k): (N, F)})`` for k = 1..orders[column].
        """
        cfg = self.config
        n_space = cfg.n_space
        blocks: list[torch.Tensor] = []
        # derivative blocks per (column, k): list aligned with ``blocks``
        deriv_blocks: dict[tuple[int, int], list[torch.Tensor]] = {
            (c, k): [] for c, kmax in orders.items() for k in range(1, kmax + 1)
        }
        n = inputs.shape[0]
        self._append_space_features(inputs, blocks, deriv_blocks)
        t_col, xi_col = n_space, n_space + 1
        blocks.append(2.0 * inputs[:, t_col : t_col + 1] / cfg.T - 1.0)
        if not cfg.pce_order:  # with pce_output ξ enters through ψ_k(ξ) only
            blocks.append(inputs[:, xi_col : xi_col + 1] / cfg.xi_scale)
            for j, scale in enumerate(cfg.xi_scales, start=1):  # ξ_2..ξ_M (M > 1)
                blocks.append(inputs[:, xi_col + j : xi_col + j + 1] / scale)
        for (c, k), out in deriv_blocks.items():
            out.append(inputs.new_full((n, 1), 2.0 / cfg.T if (c == t_col and k == 1) else 0.0))
            if not cfg.pce_order:
                out.append(inputs.new_full((n, 1), 1.0 / cfg.xi_scale if (c == xi_col and k == 1)
                                           else 0.0))
                for j, scale in enumerate(cfg.xi_scales, start=1):
                    out.append(inputs.new_full((n, 1), 1.0 / scale
                                               if (c == xi_col + j and k == 1) else 0.0))
        features = torch.cat(blocks, dim=1)
        return features, {key: torch.cat(out, dim=1) for key, out in deriv_blocks.items()}

    def _append_space_features(
        self, inputs: torch.Tensor, blocks: list[torch.Tensor],
        deriv_blocks: dict[tuple[int, int], list[torch.Tensor]],
    ) -> None:
        """Append the space features of ``inputs`` (N, n_space + 1 + M) to ``blocks`` and their
        derivatives to ``deriv_blocks[(column, k)]`` (each block (N, F_s)): the periodic
        Fourier embedding with ``bc: fourier``, else the coordinate scaled to [-1, 1]."""
        cfg = self.config
        dtype = inputs.dtype
        n = inputs.shape[0]
        for s in range(cfg.n_space):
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

    def set_initial_condition(self, series: Any) -> None:
        """Fill the hard-IC tables from an :class:`pinnpce.pinn.initial.ICSeries`."""
        if self.hard_ic is None:
            raise NetworkConfigError("set_initial_condition needs a network built with ic: hard")
        from pinnpce.pinn.initial import series_tensors

        with torch.no_grad():
            for key, value in series_tensors(series).items():
                buf = getattr(self.hard_ic, key)
                if buf.shape != value.shape:
                    raise NetworkConfigError(
                        f"hard-IC table {key}: shape {tuple(value.shape)} != the network's "
                        f"{tuple(buf.shape)} (ic_table_shape {self.config.ic_table_shape})")
                buf.copy_(value.to(buf.device))

    def time_factor(self, t: torch.Tensor, order: int) -> list[torch.Tensor]:
        """[φ(t), φ'(t), ..., φ^(order)(t)] of the hard constraint (module docstring); t (N,)."""
        cfg = self.config
        if cfg.ic_time == "linear":
            jet = [t / cfg.T, torch.full_like(t, 1.0 / cfg.T)]
            jet += [torch.zeros_like(t)] * max(order - 1, 0)
            return jet[: order + 1]
        tau = cfg.ic_time_scale * cfg.T
        decay = torch.exp(-t / tau)
        # φ = 1 − e^{−t/τ}; φ^(i) = −(−1/τ)^i e^{−t/τ} for i ≥ 1.
        return [1.0 - decay] + [-((-1.0 / tau) ** i) * decay for i in range(1, order + 1)]

    def output_jet(self, inputs: torch.Tensor, stream: torch.Tensor,
                   keys: list[tuple[int, int]]) -> torch.Tensor:
        """Apply the IC transform to a jet of MLP outputs.

        Args:
            inputs: ``(N, n_space + 1 + M)``, columns (x[, y], t, ξ).
            stream: ``(S, N, n_raw_outputs)``, S = 1 + len(keys): slot 0 the value N,
                slot i the derivative ∂^k N/∂(column c)^k for ``keys[i - 1] = (c, k)``; with
                ``pce_order`` > 0 the scaled coefficient jets, first combined into N by
                eq. 1 of :mod:`pinnpce.pinn.pce_output` (ψ_k(ξ) does not depend on x, t).
            keys: the derivative slots, with every order 1..k of a column present.

        Returns:
            ``(S, N, n_outputs)``, the same layout for w (unchanged with ``ic: soft``):
            space slots ∂^k w = ∂^k w_0 + φ ∂^k N, time slots
            ∂_t^k w = Σ_i C(k, i) φ^(i) ∂_t^(k−i) N.
        """
        if self.config.pce_order:
            from pinnpce.pinn.pce_output import combine_coefficients, orthonormal_basis

            psi = orthonormal_basis(self.config.pce_family, inputs[:, -1], self.config.pce_order)
            stream = combine_coefficients(stream, psi, self.config.n_outputs)
        if self.hard_ic is None:
            return stream
        t_col = self.config.n_space
        orders: dict[int, int] = {}
        for c, k in keys:
            orders[c] = max(orders.get(c, 0), k)
        from pinnpce.pinn.initial import evaluate_series

        space_orders = {c: k for c, k in orders.items() if c < t_col}
        w0, dw0 = evaluate_series(self.hard_ic.tables(), inputs, space_orders)
        phi = self.time_factor(inputs[:, t_col], orders.get(t_col, 0))
        return self._hard_ic_rows(stream, keys, w0, dw0, phi)

    def _hard_ic_rows(self, stream: torch.Tensor, keys: list[tuple[int, int]],
                      w0: torch.Tensor, dw0: dict[tuple[int, int], torch.Tensor],
                      phi: list[torch.Tensor]) -> torch.Tensor:
        """The jet of w = w_0 + φ(t) N from the MLP jet ``stream`` (S, N, n_outputs) (layout of
        :meth:`output_jet`), w_0 ``(N, n_ic)`` and its space derivatives ``dw0`` (same keys),
        φ and its time derivatives ``phi`` (each (N,)); returns ``(S, N, n_outputs)``."""
        t_col = self.config.n_space
        idx = list(self.config.ic_index)
        slot = {key: i + 1 for i, key in enumerate(keys)}
        rows = []
        for i in range(stream.shape[0]):
            key = keys[i - 1] if i else None
            n_ic = stream[i][:, idx]
            if key is None:
                new = w0 + phi[0][:, None] * n_ic
            elif key[0] == t_col:
                k = key[1]
                new = sum(math.comb(k, j) * phi[j][:, None]
                          * (stream[slot[(t_col, k - j)] if k - j else 0][:, idx])
                          for j in range(k + 1))
            elif key[0] < t_col:
                new = dw0[key] + phi[0][:, None] * n_ic
            else:
                raise ValueError(f"derivative in input column {key[0]} (xi) is not supported")
            rows.append(self._scatter(stream[i], idx, new))
        return torch.stack(rows)

    @staticmethod
    def _scatter(full: torch.Tensor, idx: list[int], values: torch.Tensor) -> torch.Tensor:
        """``full (N, n_out)`` with columns ``idx`` replaced by ``values (N, len(idx))``."""
        cols = [full[:, c:c + 1] for c in range(full.shape[1])]
        for j, c in enumerate(idx):
            cols[c] = values[:, j:j + 1]
        return torch.cat(cols, dim=1)

    def mlp_outputs(self, inputs: torch.Tensor) -> torch.Tensor:
        """The scaled MLP outputs N before :meth:`output_jet`: ``inputs (N, n_space + 1 + M)`` →
        ``(N, n_raw_outputs)``. With ``pce_order`` > 0 they do not depend on the ξ column
        (ξ enters through ψ_k(ξ) in :meth:`output_jet` only)."""
        h, _ = self.embed_with_derivatives(inputs, {})
        act = _ACTIVATION_FUNCTIONS[self.config.activation]
        for layer in self.layers[:-1]:
            h = act(layer(h))
        return self.layers[-1](h) * self.output_scale.to(h.dtype)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """``inputs (N, n_space + 1 + M)`` → outputs ``(N, n_outputs)``."""
        return self.output_jet(inputs, self.mlp_outputs(inputs).unsqueeze(0), [])[0]


_ACTIVATION_FUNCTIONS = {"tanh": torch.tanh, "silu": torch.nn.functional.silu, "sin": torch.sin}
