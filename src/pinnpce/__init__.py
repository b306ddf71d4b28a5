"""pinnpce: PINN surrogates with polynomial-chaos uncertainty propagation for stochastic MPC.

The short public API; submodules are imported lazily so that ``import pinnpce``
does not pay for torch when only the PCE engine is needed.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_SUBMODULES = (
    "pce", "io", "config", "pdes", "solvers", "pinn", "smpc", "analysis", "plotting",
    "stages", "reporting",
)

__all__ = ["__version__", *_SUBMODULES]


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f"pinnpce.{name}")
    raise AttributeError(f"module 'pinnpce' has no attribute {name!r}")
