"""What the rest of the package sees of a trained PINN: the model file and its evaluation.

* :func:`save_model` writes one torch file holding everything needed to
  rebuild the network (state dict, network config including the input
  normalisation, case name and ``pde`` overrides, the ``pinn`` settings).
* :func:`load_surrogate` → :class:`ParametricSurrogate` with ``.case`` and
  ``.evaluate(grid, xi) -> (n, n_comp, nt, *space)`` (float64 numpy).
* :func:`project_to_fields` evaluates at the Gauss nodes on the output grid,
  projects with :mod:`pinnpce.pce` (eq. projection) and writes the
  ``pce_fields`` artifact.

Pressure gauge: a component named ``p`` enters the residual only through its
gradient, so the network fixes it up to a function of (t, ξ). ``evaluate``
removes it by subtracting the spatial mean of p over a fixed 32^d periodic
grid at each (t, ξ) (exact for trigonometric fields up to degree 31), which is
the gauge of the Taylor–Green reference (eq. NS_exact_p has zero mean).
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pinnpce import pce
from pinnpce.io import provenance_record, write_artifact, write_bytes
from pinnpce.pdes import get_case, periodic_grid
from pinnpce.pdes.base import PDECase
from pinnpce.pinn.network import NetworkConfig, ParametricMLP
from pinnpce.pinn.xi_rules import pce_basis, quadrature_rule, xi_families

__all__ = [
    "MODEL_FORMAT", "ModelFileError", "ParametricSurrogate", "save_model", "load_surrogate",
    "project_to_fields",
]

MODEL_FORMAT = 1
_GAUGE_POINTS = 32


class ModelFileError(RuntimeError):
    """A missing, foreign or incompatible model file (the message names the path and the fix)."""


def save_model(
    path: str | Path,
    model: ParametricMLP,
    case_name: str,
    pde_overrides: Mapping[str, Any],
    pinn_settings: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write the model file atomically (``torch.save`` of plain data; loads with weights_only)."""
    payload = {
        "format": MODEL_FORMAT,
        "kind": "pinnpce_parametric_pinn",
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "network": _plain(model.config.to_dict()),
        "case": case_name,
        "pde": _plain(dict(pde_overrides)),
        "pinn": _plain(dict(pinn_settings)),
        "extra": _plain(dict(extra or {})),
        # git commit/dirty, the running stage's config hash, versions (pinnpce.io)
        "provenance": provenance_record(),
    }
    # serialised in memory, then one atomic write: a full disk is a DiskFullError naming
    # the file (torch's own writer reports it as an opaque RuntimeError)
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    return write_bytes(Path(path), buffer.getbuffer())


def _plain(value: Any) -> Any:
    """Tuples → lists, numpy scalars → Python (so ``weights_only`` loading accepts it)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


class ParametricSurrogate:
    """A trained PINN w_θ(x[, y], t, ξ) evaluated in float64 on CPU.

    Attributes:
        case: the :class:`PDECase` it was trained for.
        model: the network (float64).
        pde_overrides: the ``pde`` config it was trained with.
        pinn_settings: the ``pinn`` config it was trained with.
    """

    def __init__(self, model: ParametricMLP, case: PDECase, pde_overrides: Mapping[str, Any],
                 pinn_settings: Mapping[str, Any] | None = None, chunk: int = 65536) -> None:
        self.model = model.double().cpu().eval()
        self.case = case
        self.pde_overrides = dict(pde_overrides)
        self.pinn_settings = dict(pinn_settings or {})
        self.chunk = int(chunk)

    def evaluate_points(self, inputs: np.ndarray) -> np.ndarray:
        """Raw outputs at ``inputs (N, n_space + 2)`` → ``(N, n_comp)`` (pressure not gauged)."""
        inputs = np.asarray(inputs, dtype=np.float64)
        with torch.no_grad():
            parts = [self.model(torch.from_numpy(inputs[i : i + self.chunk])).numpy()
                     for i in range(0, len(inputs), self.chunk)]
        return np.concatenate(parts) if parts else np.zeros((0, len(self.case.components)))

    def _grid_inputs(self, t: np.ndarray, space: list[np.ndarray], xi: np.ndarray) -> np.ndarray:
        """Tensor-product points ``(n·nt·Πn_s, n_space + 1 + M)`` in C order (ξ, t, x[, y]).

        ``xi``: ``(n,)`` (M = 1) or ``(n, M)`` rows ξ = (ξ_1..ξ_M).
        """
        if xi.ndim == 1:
            mesh = np.meshgrid(xi, t, *space, indexing="ij")
            coords = [mesh[2 + s] for s in range(len(space))] + [mesh[1], mesh[0]]
            return np.stack([c.reshape(-1) for c in coords], axis=1)
        mesh = np.meshgrid(np.arange(len(xi)), t, *space, indexing="ij")
        rows = mesh[0].reshape(-1)
        coords = [mesh[2 + s].reshape(-1) for s in range(len(space))] + [mesh[1].reshape(-1)]
        return np.column_stack([*coords, xi[rows]])

    def _grid_values(self, t: np.ndarray, space: list[np.ndarray], xi: np.ndarray
                     ) -> np.ndarray:
        """Raw outputs ``(n·nt·Πn_s, n_comp)`` at the tensor-product points of
        :meth:`_grid_inputs` (C order (ξ, t, x[, y])).

        With ``pce_output`` (``pce_order`` > 0) the MLP does not see ξ: its outputs are
        computed once on the (t, x[, y]) grid and only :meth:`ParametricMLP.output_jet`
        (ψ_k(ξ), the initial-condition transform) runs per ξ; otherwise every point goes
        through the network (:meth:`evaluate_points`). The two agree to rounding.
        """
        if not self.model.config.pce_order:
            return self.evaluate_points(self._grid_inputs(t, space, xi))
        base = self._grid_inputs(t, space, np.zeros(1))  # (G, n_space + 2), ξ column 0
        with torch.no_grad():
            raw = torch.cat([self.model.mlp_outputs(torch.from_numpy(base[i : i + self.chunk]))
                             for i in range(0, len(base), self.chunk)])
            parts = []
            for value in xi:
                inputs = base.copy()
                inputs[:, -1] = value
                parts.append(self.model.output_jet(torch.from_numpy(inputs), raw.unsqueeze(0),
                                                   [])[0].numpy())
        return np.concatenate(parts) if parts else np.zeros((0, len(self.case.components)))

    def evaluate(self, grid: Mapping[str, np.ndarray], xi: np.ndarray) -> np.ndarray:
        """Fields on ``grid`` (from :func:`pinnpce.pdes.output_grid`) at standard ``xi``.

        Args:
            grid: ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}``.
            xi: ``(n, M)`` standard variables (M = the network's ``n_xi``), or ``(n,)``
                for M = 1.

        Returns:
            ``(n, n_comp, nt, *space)`` float64, components in ``case.components`` order
            (pressure in the zero-mean gauge, module docstring).
        """
        case = self.case
        xi = np.asarray(xi, dtype=np.float64)
        m = self.model.config.n_xi
        if xi.ndim == 2 and xi.shape[1] != m:
            raise ValueError(f"xi must have shape (n, {m}) for case {case.name!r}, got "
                             f"{xi.shape}")
        if xi.ndim not in (1, 2) or (xi.ndim == 1 and m > 1):
            raise ValueError(f"xi must have shape (n, {m})" + (" or (n,)" if m == 1 else "")
                             + f", got {xi.shape}")
        xi = xi.reshape(-1) if m == 1 else xi
        if not np.all(np.isfinite(xi)):
            raise ValueError("xi contains non-finite values")
        missing = [k for k in ("t", *case.space_names) if k not in grid]
        if missing:
            raise ValueError(f"grid lacks {missing}; build it with pinnpce.pdes.output_grid")
        t = np.asarray(grid["t"], dtype=np.float64)
        space = [np.asarray(grid[s], dtype=np.float64) for s in case.space_names]
        shape = (len(xi), len(t), *(len(s) for s in space))
        values = self._grid_values(t, space, xi)
        fields = values.reshape(*shape, -1)
        fields = np.moveaxis(fields, -1, 1)  # (n, n_comp, nt, *space)
        if "p" in case.components:
            fields[:, case.components.index("p")] -= self._pressure_mean(t, xi)
        return np.ascontiguousarray(fields)

    def _pressure_mean(self, t: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """Spatial mean of p over a fixed 32^d grid at each (ξ, t): ``(n, nt, 1, ...)``."""
        case = self.case
        space = [periodic_grid(length, _GAUGE_POINTS) for length in case.lengths]
        values = self._grid_values(t, space, xi)
        p = values[:, case.components.index("p")].reshape(len(xi), len(t), -1)
        return p.mean(axis=2).reshape(len(xi), len(t), *([1] * len(space)))


def load_surrogate(model_path: str | Path) -> ParametricSurrogate:
    """Rebuild the trained network from its model file (see :func:`save_model`).

    Raises:
        ModelFileError: missing, unreadable or foreign file; names the path and the rule to run.
    """
    p = Path(model_path)
    hint = "run the train stage (snakemake results/<case>/pinn/model.pt)"
    if not p.exists():
        raise ModelFileError(f"{p}: missing model file; {hint}")
    try:
        payload = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for truncated/foreign files
        raise ModelFileError(f"{p}: unreadable model file ({exc}); delete it and {hint}") from exc
    if not isinstance(payload, dict) or payload.get("kind") != "pinnpce_parametric_pinn":
        raise ModelFileError(f"{p}: not a pinnpce model file; {hint}")
    if payload.get("format") != MODEL_FORMAT:
        raise ModelFileError(
            f"{p}: model format {payload.get('format')} != {MODEL_FORMAT}; retrain: {hint}"
        )
    case = get_case(payload["case"], **payload["pde"])
    model = ParametricMLP(NetworkConfig.from_dict(payload["network"]))
    model.load_state_dict(payload["state_dict"])
    return ParametricSurrogate(model.double(), case, payload["pde"], payload["pinn"])


def project_to_fields(
    surrogate: ParametricSurrogate,
    pce_params: Mapping[str, Any],
    grid: Mapping[str, np.ndarray],
    path: str | Path,
    provenance: Mapping[str, Any] | None = None,
) -> dict[str, np.ndarray]:
    """Evaluate at the N_s Gauss nodes on ``grid``, project (eq. projection), write ``pce_fields``.

    Args:
        surrogate: the trained PINN.
        pce_params: ``{"order": P, "family": ..., "n_nodes": N_s}``.
        grid: output grid ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}``.
        path: destination ``fields.h5``.

    Returns:
        The datasets written: ``nodes (N_s, 1)``, ``weights (N_s,)``,
        ``multi_indices (N_P, 1)``, ``node_fields (N_s, n_comp, nt, *space)``,
        ``coefficients (N_P, n_comp, nt, *space)``, ``mean``, ``std`` ``(n_comp, nt, *space)``
        and the grid arrays.
    """
    case = surrogate.case
    for key in ("order", "family", "n_nodes"):
        if key not in pce_params:
            raise ValueError(f"pce params lack {key!r}: expected {{order, family, n_nodes}}")
    family = str(pce_params["family"])
    if family != case.parameter.family:
        raise ValueError(
            f"pce.family {family!r} does not match the case's parameter family "
            f"{case.parameter.family!r} (set quadrature.family: {case.parameter.family})"
        )
    xi_family = xi_families(case)  # e.g. ["jacobi(alpha=1.0,beta=2.0)"]; ["legendre"] * M
    rule = quadrature_rule(case, pce_params, where="quadrature")
    basis = pce_basis(case, pce_params)
    node_fields = surrogate.evaluate(grid, rule.nodes)
    pc = pce.project(node_fields, rule, basis)
    datasets = {
        **{k: np.asarray(grid[k], dtype=np.float64) for k in ("t", *case.space_names)},
        "nodes": np.asarray(rule.nodes, dtype=np.float64),
        "weights": np.asarray(rule.weights, dtype=np.float64),
        "multi_indices": np.asarray(basis.multi_indices),
        "node_fields": node_fields,
        "coefficients": np.asarray(pc.coefficients, dtype=np.float64),
        "mean": np.asarray(pc.mean(), dtype=np.float64),
        "std": np.asarray(pc.std(), dtype=np.float64),
    }
    attrs = {"case": case.name, "components": list(case.components), "families": xi_family,
             "order": int(pce_params["order"]), "n_nodes": int(pce_params["n_nodes"])}
    write_artifact(path, "pce_fields", datasets, attrs=attrs, provenance=provenance)
    return datasets
