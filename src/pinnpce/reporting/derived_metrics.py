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
  smpc.end_to_end_seconds``;
* ``<case>.timing.pipeline_one_loop_seconds``: ``timing.train_seconds +
  timing.project_seconds + smpc.loop_seconds_median``, the train and project rules' wall
  times plus one closed loop's wall time (plant included): the paper's "total execution
  time" (training + one MPC simulation), where ``timing.pipeline_seconds`` counts the
  whole smpc rule (every closed loop of the stage).

The speed story (:func:`speed_story_metrics`; per Monte Carlo variant v of the baseline,
(a) the paper's solvers per sample, (b) the PINN-PCE's own predictor over the samples,
(c) MC moments precomputed offline; all times controller time, the plant left out):

* ``<case>.smpc.offline_seconds`` T_off = ``pinn.train_seconds + pce.project_seconds``;
* ``<case>.smpc.loop_seconds`` L = ``smpc.n_updates × mc_smpc.pce_solve_ms_median / 1000``,
  one closed loop of PINN-PCE updates at the median update time of the baseline run;
* ``<case>.mc_smpc.loop_seconds_<v>`` L_v = ``mc_smpc.closed_loop_seconds_extrapolated_<v>``
  (the variant's median update × the same number of updates);
* ``<case>.mc_smpc.offline_total_seconds_<v>`` T_v: (a) ``mc_smpc.offline_seconds_a`` (0
  where the baseline records none: the per-sample solvers need no offline work); (b), (c)
  T_off + ``mc_smpc.offline_seconds_<v>``: they sample the trained PINN-PCE, so they need
  its training and projection too;
* ``<case>.smpc.speedup_end_to_end_<v>`` = (T_v + L_v) / (T_off + L): one closed loop from
  scratch (for (a) the same number as ``smpc.speedup_end_to_end``);
* ``<case>.smpc.break_even_loops_<v>`` K* = max(T_off − T_v, 0) / (L_v − L): the number of
  closed loops after which the PINN-PCE SMPC, offline work included, has cost less than the
  variant (K* < 1: already on the first loop); written only where L_v > L (otherwise the
  variant's loop is not slower and there is no break-even);
* ``<case>.smpc.reproduction_loops`` K: the closed loops of the PINN-PCE SMPC this
  reproduction runs in the ``smpc`` stage on the trained surrogate whose update times that
  stage records: the controlled loop (``smpc.n_updates``) plus each constrained loop with a
  ``smpc.constrained_solve_ms_median[_untightened|_eps0]``; not counted: the δ-sweep loops
  (their times are not recorded), the verification loops on the exact node states, the
  open-loop solve and the baseline stage's timed updates;
* ``<case>.smpc.speedup_amortised_<v>`` = (T_v + K L_v) / (T_off + K L): the speedup over
  those K loops, every loop counted at the unconstrained update times of both (the
  constrained MC updates are not timed; they cost at least as much as the unconstrained).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

__all__ = ["RATIO_METRICS", "SUM_METRICS", "VARIANTS", "derived_metrics",
           "derived_metrics_with_formulas", "speed_story_metrics"]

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
    "timing.pipeline_one_loop_seconds": [("timing.train_seconds", 1.0),
                                         ("timing.project_seconds", 1.0),
                                         ("smpc.loop_seconds_median", 1.0)],
}
OPTIONAL_TERMS = ("mc_smpc.offline_seconds_a",)

#: The Monte Carlo SMPC baseline variants (pinnpce.smpc.experiments.baseline) and whether each one
#: samples the trained PINN-PCE (so needs its training and projection offline).
VARIANTS = {"a": False, "b": True, "c": True}

#: Constrained closed loops of the smpc stage whose update times it records: metric -> loop.
_CONSTRAINED_LOOPS = {"smpc.constrained_solve_ms_median": "tightened",
                      "smpc.constrained_solve_ms_median_untightened": "untightened",
                      "smpc.constrained_solve_ms_median_eps0": "tightened with eps_P = 0"}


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
        out.update(speed_story_metrics(case, values))
    return out


def speed_story_metrics(case: str, values: Mapping[str, float | None]
                        ) -> dict[str, tuple[float, str]]:
    """The speed-story metrics of one case (module docstring), ``key -> (value, formula)``;
    each only where its inputs are present and finite (and not already in ``values``)."""
    def get(name: str) -> float | None:
        value = values.get(f"{case}.{name}")
        return float(value) if _finite(value) and value is not None else None

    out: dict[str, tuple[float, str]] = {}

    def put(name: str, value: float, formula: str) -> None:
        if f"{case}.{name}" not in values and math.isfinite(value):
            out[f"{case}.{name}"] = (value, formula)

    train, project = get("pinn.train_seconds"), get("pce.project_seconds")
    updates, pce_ms = get("smpc.n_updates"), get("mc_smpc.pce_solve_ms_median")
    if train is None or project is None or updates is None or pce_ms is None:
        return out
    key = f"{case}."
    offline, loop = train + project, updates * pce_ms / 1e3
    put("smpc.offline_seconds", offline, f"{key}pinn.train_seconds + {key}pce.project_seconds")
    put("smpc.loop_seconds", loop,
        f"{key}smpc.n_updates × {key}mc_smpc.pce_solve_ms_median / 1000")
    loops = 1 + sum(get(name) is not None for name in _CONSTRAINED_LOOPS)
    counted = ["controlled"] + [loop for name, loop in _CONSTRAINED_LOOPS.items()
                                if get(name) is not None]
    put("smpc.reproduction_loops", float(loops),
        f"closed loops of the smpc stage with recorded update times: {', '.join(counted)}")
    for v, needs_surrogate in VARIANTS.items():
        mc_loop = get(f"mc_smpc.closed_loop_seconds_extrapolated_{v}")
        if mc_loop is None:
            continue
        for name, value, formula in _variant_story(
                key, v, needs_surrogate, mc_loop, get(f"mc_smpc.offline_seconds_{v}"),
                offline, loop, loops):
            put(name, value, formula)
    return out


def _variant_story(key: str, v: str, needs_surrogate: bool, mc_loop: float,
                   own_offline: float | None, offline: float, loop: float,
                   loops: int) -> list[tuple[str, float, str]]:
    """``(name, value, formula)`` of the speed-story metrics of Monte Carlo variant ``v``
    (closed loop ``mc_loop`` s, its own offline work ``own_offline`` s or None) against the
    PINN-PCE ``offline`` and per-loop ``loop`` seconds over ``loops`` closed loops; ``key``
    is ``"<case>."`` (the formulas' prefix)."""
    mc_offline = (own_offline or 0.0) + (offline if needs_surrogate else 0.0)
    own_text = f"{key}mc_smpc.offline_seconds_{v}" if own_offline is not None else "0"
    offline_text = (f"{key}smpc.offline_seconds + {own_text}" if needs_surrogate
                    else own_text)
    story = [
        (f"mc_smpc.loop_seconds_{v}", mc_loop,
         f"{key}mc_smpc.closed_loop_seconds_extrapolated_{v}"),
        (f"mc_smpc.offline_total_seconds_{v}", mc_offline, offline_text),
        (f"smpc.speedup_end_to_end_{v}", (mc_offline + mc_loop) / (offline + loop),
         f"({key}mc_smpc.offline_total_seconds_{v} + {key}mc_smpc.loop_seconds_{v}) / "
         f"({key}smpc.offline_seconds + {key}smpc.loop_seconds)"),
    ]
    if mc_loop > loop:
        story.append(
            (f"smpc.break_even_loops_{v}", max(offline - mc_offline, 0.0) / (mc_loop - loop),
             f"max({key}smpc.offline_seconds − {key}mc_smpc.offline_total_seconds_{v}, 0) / "
             f"({key}mc_smpc.loop_seconds_{v} − {key}smpc.loop_seconds)"))
    story.append(
        (f"smpc.speedup_amortised_{v}",
         (mc_offline + loops * mc_loop) / (offline + loops * loop),
         f"({key}mc_smpc.offline_total_seconds_{v} + K × {key}mc_smpc.loop_seconds_{v}) / "
         f"({key}smpc.offline_seconds + K × {key}smpc.loop_seconds), "
         f"K = {key}smpc.reproduction_loops"))
    return story


def derived_metrics(values: Mapping[str, float | None]) -> dict[str, float]:
    """The derived metrics computable from ``values`` (keys not already present)."""
    return {key: value for key, (value, _) in derived_metrics_with_formulas(values).items()}
