"""Metrics derived from other merged metrics (so the paper comparison can read them).

Each is added only when the merged metrics lack the key (a stage that computes
it itself wins) and every input is present and finite:

* ``<case>.decay.decades``: log10(‖ĉ_0‖ / ‖ĉ_K‖), the decay of the PCE coefficient norms
  in orders of magnitude from |α| = 0 to the largest degree K with a metric
  ``<case>.decay.norm_degree_<K>`` (the paper: "nearly five orders of magnitude").
* ``<case>.smpc.speedup_online``: ``<case>.mc_smpc.solve_ms_median`` /
  ``<case>.mc_smpc.pce_solve_ms_median``, the ratio of the median wall times of one
  receding-horizon update (Monte Carlo SMPC variant (a) over PINN-PCE SMPC, same problem,
  same machine, both timed in the baseline stage's run); the baseline stage writes it
  itself, this is the fallback.
* ``<case>.smpc.end_to_end_seconds``: the PINN-PCE SMPC from scratch,
  ``pinn.train_seconds + pce.project_seconds + smpc.n_updates × mc_smpc.pce_solve_ms_median
  / 1000`` (training, projection, and every receding-horizon update at the median update
  time measured in the baseline run beside the Monte Carlo variants); controller time only,
  the plant simulation is common to both and left out;
* ``<case>.mc_smpc.end_to_end_seconds``: ``mc_smpc.closed_loop_seconds_extrapolated_a``
  (+ ``mc_smpc.offline_seconds_a`` when present), the Monte Carlo SMPC of variant (a) over
  the same number of updates (median update time × updates: extrapolated from the timed
  updates, as the baseline stage says);
* ``<case>.smpc.speedup_end_to_end``: ``mc_smpc.end_to_end_seconds /
  smpc.end_to_end_seconds``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

__all__ = ["RATIO_METRICS", "SUM_METRICS", "derived_metrics", "derived_metrics_with_formulas"]

_NORM_KEY = re.compile(r"^(?P<case>[^.]+)\.decay\.norm_degree_(?P<degree>\d+)$")

#: derived group.metric -> (numerator group.metric, denominator group.metric)
RATIO_METRICS: dict[str, tuple[str, str]] = {
    "smpc.speedup_online": ("mc_smpc.solve_ms_median", "mc_smpc.pce_solve_ms_median"),
    "smpc.speedup_end_to_end": ("mc_smpc.end_to_end_seconds", "smpc.end_to_end_seconds"),
}

#: derived group.metric -> [(group.metric, factor)], summed (every term required unless the
#: metric is in OPTIONAL_TERMS); products of two metrics are written "a*b".
SUM_METRICS: dict[str, list[tuple[str, float]]] = {
    "smpc.end_to_end_seconds": [("pinn.train_seconds", 1.0), ("pce.project_seconds", 1.0),
                                ("smpc.n_updates*mc_smpc.pce_solve_ms_median", 1e-3)],
    "mc_smpc.end_to_end_seconds": [("mc_smpc.closed_loop_seconds_extrapolated_a", 1.0),
                                   ("mc_smpc.offline_seconds_a", 1.0)],
}
OPTIONAL_TERMS = ("mc_smpc.offline_seconds_a",)


def _finite(value: float | None) -> bool:
    return value is not None and math.isfinite(value)


def derived_metrics_with_formulas(values: Mapping[str, float | None]
                                  ) -> dict[str, tuple[float, str]]:
    """``key -> (value, formula text naming the metrics it was computed from)``."""
    cases = sorted({key.split(".", 1)[0] for key in values})
    out: dict[str, tuple[float, str]] = {}
    norms: dict[str, dict[int, float]] = {}
    for key, value in values.items():
        match = _NORM_KEY.match(key)
        if match and _finite(value) and value is not None and value > 0:
            norms.setdefault(match["case"], {})[int(match["degree"])] = float(value)
    for case, by_degree in norms.items():
        top = max(by_degree)
        key = f"{case}.decay.decades"
        if 0 in by_degree and top > 0 and key not in values:
            out[key] = (math.log10(by_degree[0] / by_degree[top]),
                        f"log10({case}.decay.norm_degree_0 / {case}.decay.norm_degree_{top})")
    for case in cases:
        for derived, terms in SUM_METRICS.items():
            key = f"{case}.{derived}"
            if key in values:
                continue
            total, used, complete = 0.0, [], True
            for term, factor in terms:
                parts = [values.get(f"{case}.{name}") for name in term.split("*")]
                if not all(_finite(part) for part in parts):
                    complete = complete and term in OPTIONAL_TERMS
                    continue
                product = math.prod(float(part) for part in parts if part is not None)
                total += factor * product
                used.append(("" if factor == 1.0 else f"{factor:g} × ")
                            + " × ".join(f"{case}.{name}" for name in term.split("*")))
            if complete and used:
                out[key] = (total, " + ".join(used))
        merged = {**values, **{k: v for k, (v, _) in out.items()}}
        for derived, (numerator, denominator) in RATIO_METRICS.items():
            key = f"{case}.{derived}"
            top, bottom = merged.get(f"{case}.{numerator}"), merged.get(f"{case}.{denominator}")
            if key in values or not (_finite(top) and _finite(bottom)) or not bottom:
                continue
            assert top is not None and bottom is not None
            out[key] = (float(top) / float(bottom),
                        f"{case}.{numerator} / {case}.{denominator}")
    return out


def derived_metrics(values: Mapping[str, float | None]) -> dict[str, float]:
    """The derived metrics computable from ``values`` (keys not already present)."""
    return {key: value for key, (value, _) in derived_metrics_with_formulas(values).items()}
