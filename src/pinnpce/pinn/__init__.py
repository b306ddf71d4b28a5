"""Parametric PINN surrogates w_θ(x[, y], t, ξ) (PINA-style: problem → model → trainer → surrogate).

* :mod:`~pinnpce.pinn.network`: MLP with an exactly periodic Fourier embedding;
* :mod:`~pinnpce.pinn.derivatives`: forward-mode Taylor derivatives (autograd as reference);
* :mod:`~pinnpce.pinn.collocation`: Latin-hypercube pools over (x, t, ξ);
* :mod:`~pinnpce.pinn.training`: the loss eq. loss_terms, optimiser, checkpoints, NaN guard;
* :mod:`~pinnpce.pinn.surrogate`: the model file, ``load_surrogate`` and ``project_to_fields``.

May import only :mod:`pinnpce.pdes`, :mod:`pinnpce.pce`, :mod:`pinnpce.io` and, of the config
leaf, :mod:`pinnpce.config.settings` and :mod:`pinnpce.config.schema`.
"""

from __future__ import annotations

from pinnpce.pinn.config import PinnConfig, PinnConfigError, pinn_config_from_params
from pinnpce.pinn.surrogate import (
    ModelFileError,
    ParametricSurrogate,
    load_surrogate,
    project_to_fields,
    save_model,
)
from pinnpce.pinn.training import TrainingDivergedError, TrainResult, ValidationSet, train

__all__ = [
    "ModelFileError", "ParametricSurrogate", "PinnConfig", "PinnConfigError", "TrainResult",
    "TrainingDivergedError", "ValidationSet", "load_surrogate", "pinn_config_from_params",
    "project_to_fields", "save_model", "train",
]
