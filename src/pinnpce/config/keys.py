"""The names of the configuration: top-level keys and the sub-sections of a case section.

``config/config.yaml`` has the global keys :data:`GLOBAL_KEYS` and one section per case
(``burgers``, ``kdv``, ``ns`` or a case you add), each with the sub-sections
:data:`SECTIONS`; each sub-section has its schema
``workflow/schemas/sections/<name>.schema.yaml``. A stage declares which of these it reads
(:data:`pinnpce.config.registry.STAGE_SPECS`).
"""

from __future__ import annotations

__all__ = ["GLOBAL_KEYS", "SECTIONS"]

#: Top-level keys that are not case sections.
GLOBAL_KEYS: tuple[str, ...] = ("run", "seed", "device", "cases", "paper_values")

#: The sub-sections of every case section (each has a schema in workflow/schemas/sections/).
SECTIONS: tuple[str, ...] = (
    "pde", "quadrature", "pce", "grid", "pinn", "reference", "decay", "validate", "smpc",
    "baseline",
)
