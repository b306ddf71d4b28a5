"""Pipeline stages: one module per Snakemake rule, each exposing the same function.

Every stage module ``pinnpce.stages.<stage>`` (``train``, ``reference``,
``project``, ``decay``, ``validate``, ``smpc``, ``baseline``, ``figures``,
``tables``) defines::

    def run(case: str, params: dict, inputs: dict[str, Path], outputs: dict[str, Path],
            threads: int = 1, log: Path | None = None) -> dict[str, float]

It reads ``inputs`` through :mod:`pinnpce.io`, calls the library, writes every
path in ``outputs`` atomically (``outputs["metrics"]`` is the flat metrics JSON)
and returns the metrics. ``params`` is exactly
``pinnpce.config.stage_params(config, case, stage)``; each stage fills the
sections it reads with the schema's defaults (:func:`pinnpce.config.fill_section`)
and builds its frozen settings object from them. Modules are imported lazily by
:func:`load_stage`, and neither ``pinnpce.smpc`` nor the ``smpc``/``baseline`` stages
import torch: ``pinnpce run smpc`` with a torch-free map (the amplitude map of
Taylor–Green) never loads it (tests/smpc/test_torch_free.py). Torch comes in only
with the ``discretized`` map (``smpc.map: discretized``, a torch float64 graph) and,
where it is installed, as the FFT backend of large batches of the 1D spectral plant
(:mod:`pinnpce.solvers.fft`).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from pinnpce.config import STAGES

__all__ = ["STAGES", "StageNotFoundError", "load_stage"]


class StageNotFoundError(LookupError):
    """An unknown stage name, or a stage whose module (or its ``run``) is missing."""


def load_stage(stage: str) -> ModuleType:
    """Import ``pinnpce.stages.<stage>`` and check it has ``run``.

    Raises:
        StageNotFoundError: unknown stage (lists the known ones), a module not
            written yet, or a module without a ``run`` function. An import error
            *inside* the module (a missing dependency) is re-raised as is.
    """
    if stage not in STAGES:
        raise StageNotFoundError(f"unknown stage {stage!r}; stages: {', '.join(STAGES)}")
    name = f"{__name__}.{stage}"
    try:
        module = importlib.import_module(name)
    except ModuleNotFoundError as err:
        if err.name != name:
            raise
        raise StageNotFoundError(
            f"stage {stage!r} has no module {name} (src/pinnpce/stages/{stage}.py is missing)"
        ) from None
    if not callable(getattr(module, "run", None)):
        raise StageNotFoundError(
            f"{name} has no function run(case, params, inputs, outputs, threads, log)"
        )
    return module
