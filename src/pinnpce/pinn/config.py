"""The ``<case>.pinn`` config section as a typed object.

Keys, meanings and defaults are those of the section's schema, ``pinn.schema.yaml`` of the
packaged schemas (``workflow/schemas/sections/`` in a checkout): the one place every
default is written; the per-case values (the paper's architecture and collocation counts)
live in ``config/config.yaml``. :class:`PinnConfig` holds no default of its own: like every
stage's settings, it is built from the section filled with the schema's defaults
(:func:`pinnpce.config.fill_section`, then :meth:`PinnConfig.from_section`), which
:func:`pinn_config_from_params` does for a partial section.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from pinnpce.config.errors import ConfigError
from pinnpce.config.schema import fill_section
from pinnpce.config.settings import SectionSettings

__all__ = ["PinnConfig", "PinnConfigError", "pinn_config_from_params"]


class PinnConfigError(ValueError):
    """An invalid ``pinn`` setting (the message names the key and the fix)."""


@dataclass(frozen=True)
class PinnConfig(SectionSettings):
    """Network, collocation and optimiser settings of one case (see config/README.md).

    Every field is required (no default in code): build it with
    :func:`pinn_config_from_params` or ``PinnConfig.from_section(fill_section("pinn", ...))``.
    """

    SECTION: ClassVar[str] = "pinn"

    # network
    hidden: tuple[int, ...]
    activation: str
    fourier_modes: int
    bc: str
    derivatives: str
    dtype: str
    scale_outputs: bool
    ic: str
    ic_time: str
    ic_time_scale: float
    ic_xi_points: int
    pce_output: int
    pce_output_ratio: float
    pce_balance: float
    # collocation (per quadrature node, as in the paper)
    n_interior: int
    n_ic: int
    n_bc: int
    xi_sampling: str
    node_fraction: float
    batch_interior: int
    batch_ic: int
    batch_bc: int
    # loss (eq. loss_terms)
    lambda_pde: float
    lambda_ic: float
    lambda_bc: float
    causal_bins: int
    causal_eps: float
    # optimiser
    optimizer: str
    lr: float
    lr_min: float
    weight_decay: float
    schedule: str
    steps: int
    lbfgs_steps: int
    lbfgs_batch: int
    lbfgs_dtype: str
    lm_steps: int
    lm_batch: int
    lm_damping: float
    lm_dtype: str
    lm_average: float
    lm_val_every: int
    lm_checkpoint_every: int
    # bookkeeping
    log_every: int
    val_every: int
    val_nx: int
    val_nt: int
    patience: int
    checkpoint_every: int
    time_limit_seconds: float

    def __post_init__(self) -> None:
        choices = {
            "activation": ("tanh", "silu", "sin"), "bc": ("fourier", "penalty"),
            "derivatives": ("taylor", "autograd"), "dtype": ("float32", "float64"),
            "lbfgs_dtype": ("float32", "float64"), "lm_dtype": ("float32", "float64"),
            "xi_sampling": ("mixed", "nodes"), "optimizer": ("adam", "adamw"),
            "schedule": ("cosine", "constant"), "ic": ("soft", "hard"),
            "ic_time": ("linear", "exp"),
        }
        for key, value in self.as_dict().items():
            if isinstance(value, float) and not math.isfinite(value):
                raise PinnConfigError(f"pinn.{key} must be a finite number, got {value}")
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
        """JSON-ready (``hidden`` as a list), the section as ``from_section`` reads it."""
        return self.as_dict()


def pinn_config_from_params(params: Mapping[str, Any] | None, where: str = "pinn"
                            ) -> PinnConfig:
    """A :class:`PinnConfig` from a ``pinn`` section: the keys it leaves out take the
    schema's defaults (:func:`pinnpce.config.fill_section`), then ``from_section``.

    Args:
        params: the section as given (``None`` = empty); sequences may be tuples.
        where: the key path of messages, e.g. ``"burgers.pinn"``.

    Raises:
        PinnConfigError: every schema problem (unknown key with the closest accepted one,
            wrong type, out of range) in one line, each with its key path.
    """
    section = {key: list(value) if isinstance(value, tuple) else value
               for key, value in dict(params or {}).items()}
    try:
        filled = fill_section("pinn", section, where=where)
    except ConfigError as err:
        raise PinnConfigError("; ".join(err.problems)) from None
    return PinnConfig.from_section(filled, where)
