"""The ``<case>.pinn`` config section as a typed object.

Schema: workflow/schemas/sections/pinn.schema.yaml.

Defaults here are generic; the per-case values (the paper's architecture and
collocation counts) live in ``config/config.yaml``. The Levenberg-Marquardt keys
(``lm_*``) take their defaults from the schema itself (:func:`_schema_default`), the one
place they are written.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from functools import cache
from pathlib import Path
from typing import Any

import yaml

__all__ = ["PinnConfig", "PinnConfigError", "pinn_config_from_params"]


class PinnConfigError(ValueError):
    """An invalid ``pinn`` setting (the message names the key and the fix)."""


#: The section's schema in the source tree this module lives in (as pinnpce.config finds
#: the top-level schema; this package may not import pinnpce.config).
SCHEMA_PATH = (Path(__file__).resolve().parents[3] / "workflow" / "schemas" / "sections"
               / "pinn.schema.yaml")


@cache
def _schema_defaults() -> dict[str, Any]:
    """``{key: default}`` of every key of the pinn section schema that has one."""
    schema = yaml.safe_load(SCHEMA_PATH.read_text())
    return {key: spec["default"] for key, spec in schema["properties"].items()
            if isinstance(spec, dict) and "default" in spec}


def _schema_default(key: str) -> Any:
    """The schema's default of ``pinn.<key>`` (a KeyError names a key the schema lacks)."""
    return _schema_defaults()[key]


@dataclass(frozen=True)
class PinnConfig:
    """Network, collocation and optimiser settings of one case (see config/README.md)."""

    # network
    hidden: tuple[int, ...] = (60, 60, 40)
    activation: str = "tanh"
    fourier_modes: int = 8
    bc: str = "fourier"
    derivatives: str = "taylor"
    dtype: str = "float32"
    scale_outputs: bool = True
    ic: str = "hard"
    ic_time: str = "linear"
    ic_time_scale: float = 0.1
    ic_xi_points: int = 24
    pce_output: int = 0
    pce_output_ratio: float = 0.0
    pce_balance: float = 1.5
    # collocation (per quadrature node, as in the paper)
    n_interior: int = 8000
    n_ic: int = 120
    n_bc: int = 120
    xi_sampling: str = "mixed"
    node_fraction: float = 0.5
    batch_interior: int = 2048
    batch_ic: int = 512
    batch_bc: int = 256
    # loss (eq. loss_terms)
    lambda_pde: float = 1.0
    lambda_ic: float = 1.0
    lambda_bc: float = 1.0
    causal_bins: int = 0
    causal_eps: float = 1.0
    # optimiser
    optimizer: str = "adamw"
    lr: float = 1e-3
    lr_min: float = 1e-5
    weight_decay: float = 0.0
    schedule: str = "cosine"
    steps: int = 3000
    lbfgs_steps: int = 0
    lbfgs_batch: int = 8192
    lbfgs_dtype: str = "float32"
    lm_steps: int = _schema_default("lm_steps")
    lm_batch: int = _schema_default("lm_batch")
    lm_damping: float = _schema_default("lm_damping")
    lm_dtype: str = _schema_default("lm_dtype")
    lm_average: float = _schema_default("lm_average")
    lm_val_every: int = _schema_default("lm_val_every")
    lm_checkpoint_every: int = _schema_default("lm_checkpoint_every")
    # bookkeeping
    log_every: int = 50
    val_every: int = 250
    val_nx: int = 64
    val_nt: int = 21
    patience: int = 0
    checkpoint_every: int = 500
    time_limit_seconds: float = 0.0

    def __post_init__(self) -> None:
        choices = {
            "activation": ("tanh", "silu", "sin"), "bc": ("fourier", "penalty"),
            "derivatives": ("taylor", "autograd"), "dtype": ("float32", "float64"),
            "lbfgs_dtype": ("float32", "float64"), "lm_dtype": ("float32", "float64"),
            "xi_sampling": ("mixed", "nodes"), "optimizer": ("adam", "adamw"),
            "schedule": ("cosine", "constant"), "ic": ("soft", "hard"),
            "ic_time": ("linear", "exp"),
        }
        for key, allowed in choices.items():
            if getattr(self, key) not in allowed:
                raise PinnConfigError(
                    f"pinn.{key}: {getattr(self, key)!r} is not one of {allowed}"
                )
        positive = ("n_interior", "n_ic", "batch_interior", "batch_ic", "steps", "log_every",
                    "val_every", "checkpoint_every", "lbfgs_batch", "ic_xi_points", "lm_batch",
                    "lm_val_every", "lm_checkpoint_every")
        for key in positive:
            if int(getattr(self, key)) < 1:
                raise PinnConfigError(f"pinn.{key} must be >= 1, got {getattr(self, key)}")
        for key in ("val_nx", "val_nt"):
            if int(getattr(self, key)) < 2:
                raise PinnConfigError(f"pinn.{key} must be >= 2, got {getattr(self, key)}")
        for key in ("lr", "lr_min", "weight_decay", "lambda_pde", "lambda_ic", "lambda_bc",
                    "time_limit_seconds", "n_bc", "lbfgs_steps", "patience", "batch_bc",
                    "causal_bins", "causal_eps", "pce_output", "pce_output_ratio",
                    "pce_balance", "lm_steps"):
            if getattr(self, key) < 0:
                raise PinnConfigError(f"pinn.{key} must be >= 0, got {getattr(self, key)}")
        if self.ic_time_scale <= 0:
            raise PinnConfigError(f"pinn.ic_time_scale must be > 0, got {self.ic_time_scale}")
        if self.lr <= 0:
            raise PinnConfigError(f"pinn.lr must be > 0, got {self.lr}")
        if not 0.0 <= self.node_fraction <= 1.0:
            raise PinnConfigError(f"pinn.node_fraction must be in [0, 1], got {self.node_fraction}")
        if self.pce_output and self.causal_bins:
            raise PinnConfigError("pinn.pce_output and pinn.causal_bins cannot be combined "
                                  "(the projected loss has no causal weights); set one to 0")
        if self.pce_output != int(self.pce_output):
            raise PinnConfigError(f"pinn.pce_output must be an integer, got {self.pce_output}")
        if not 0.0 <= self.lm_average < 1.0:
            raise PinnConfigError(f"pinn.lm_average must be in [0, 1), got {self.lm_average}")
        if self.lm_damping <= 0:
            raise PinnConfigError(f"pinn.lm_damping must be > 0, got {self.lm_damping}")
        if self.bc == "penalty" and (self.n_bc < 1 or self.batch_bc < 1):
            raise PinnConfigError("pinn.bc: penalty needs pinn.n_bc >= 1 and pinn.batch_bc >= 1")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["hidden"] = list(self.hidden)
        return out


def pinn_config_from_params(params: Mapping[str, Any] | None) -> PinnConfig:
    """A :class:`PinnConfig` from the ``pinn`` config section; unknown keys are refused."""
    params = dict(params or {})
    known = {f.name for f in fields(PinnConfig)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise PinnConfigError(f"pinn: unknown key(s) {unknown}; accepted: {sorted(known)}")
    if "hidden" in params:
        params["hidden"] = tuple(int(w) for w in params["hidden"])
    return PinnConfig(**params)
