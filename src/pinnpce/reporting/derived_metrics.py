"""Metrics derived from other merged metrics (so the paper comparison can read them).

* ``<case>.decay.decades``: log10(‖ĉ_0‖ / ‖ĉ_K‖), the decay of the PCE coefficient norms
  in orders of magnitude from |α| = 0 to the largest degree K with a metric
  ``<case>.decay.norm_degree_<K>`` (the paper: "nearly five orders of magnitude").
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

__all__ = ["derived_metrics"]

_NORM_KEY = re.compile(r"^(?P<case>[^.]+)\.decay\.norm_degree_(?P<degree>\d+)$")


def derived_metrics(values: Mapping[str, float | None]) -> dict[str, float]:
    """The derived metrics computable from ``values`` (keys not already present)."""
    norms: dict[str, dict[int, float]] = {}
    for key, value in values.items():
        match = _NORM_KEY.match(key)
        if match and value is not None and value > 0:
            norms.setdefault(match["case"], {})[int(match["degree"])] = float(value)
    out: dict[str, float] = {}
    for case, by_degree in norms.items():
        top = max(by_degree)
        key = f"{case}.decay.decades"
        if 0 in by_degree and top > 0 and key not in values:
            out[key] = math.log10(by_degree[0] / by_degree[top])
    return out
