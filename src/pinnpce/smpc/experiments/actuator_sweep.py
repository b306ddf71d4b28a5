"""Distributed actuation: the measured-state loop with each actuator set of ``smpc.actuators``.

A uniform input U(t) only sets the spatial mean and translates the wave (docs/ARCHITECTURE.md,
Controls), so the paper's Burgers and KdV references are out of its reach. The sweep runs,
for each actuator set of ``smpc.actuators.sweep`` (e.g. 1 uniform, 4 and 16 Fourier modes),
the measured-state experiment
(:func:`~pinnpce.smpc.experiments.experiment.run_experiment` with feedback,
without chance constraints and without the no-learning comparison; the N_s Gauss-node plants
and ``smpc.actuators.n_true`` true-ξ plants, not ``smpc.n_true``) beside its best open-loop
bound (the whole-horizon optimum on the PINN-PCE model under the prior, applied to the
plant: what the set achieves without feedback), at the report times τ of
``smpc.report_times``:

* ``tracking_rel_l2 (n_sets, n_τ)``: ‖E[u](τ) − u_ref(τ)‖₂/‖u_ref(τ)‖₂ over the x grid, E the
  Gauss quadrature over the N_s node plants, each under its own measured loop;
* ``best_rel_l2 (n_sets, n_τ)``: the same of the node plants driven by the open-loop optimum;
* ``solve_ms_median``, ``update_ms_median (n_sets,)``: the controller's solve and the whole
  update (measurement, Bayesian update, re-projection, estimate, solve), median over every
  update of every plant.

:func:`sweep_metrics` gives ``<case>.actuators.m<count>.*``; :func:`sweep_datasets` the
``actuator_sweep`` artifact.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pinnpce.pdes.base import ActuatorShapes, PDECase
from pinnpce.smpc.experiments.experiment import Experiment, run_experiment
from pinnpce.smpc.experiments.metrics import relative_l2_at
from pinnpce.smpc.experiments.settings import ActuatorSettings, SMPCSettings

__all__ = ["ActuatorSweep", "check_sweep", "run_actuator_sweep", "sweep_datasets",
           "sweep_metrics"]

logger = logging.getLogger(__name__)


@dataclass
class ActuatorSweep:
    """The sweep's results: one measured experiment per actuator set (module docstring)."""

    case: PDECase
    sets: tuple[ActuatorSettings, ...]
    report_times: np.ndarray
    experiments: list[Experiment] = field(default_factory=list)
    note: str = ""

    def report_steps(self, exp: Experiment) -> np.ndarray:
        """The control steps k = round(t / dt) (n_report,) of the report times."""
        return np.array([int(round(float(t) / exp.setup.dt)) for t in self.report_times])


def check_sweep(case: PDECase, settings: SMPCSettings) -> tuple[ActuatorSettings, ...]:
    """The sweep's actuator sets; ValueError naming the key for duplicate counts, a case
    without actuator shapes, or a missing ``smpc.report_times``."""
    sets = settings.actuators.sets()
    where = f"{case.name}.smpc.actuators.sweep"
    if not sets:
        return sets
    if not isinstance(case, ActuatorShapes):
        raise ValueError(f"{where}: case {case.name!r} has no actuator shapes (its state is "
                         "not a field over x): leave the sweep empty")
    counts = [s.count for s in sets]
    if len(set(counts)) != len(counts):
        raise ValueError(f"{where}: actuator counts must be distinct (metrics "
                         f"<case>.actuators.m<count>), got {counts}")
    if not settings.report_times:
        raise ValueError(f"{case.name}.smpc.report_times: the actuator sweep reports tracking "
                         "at these times; set them, e.g. report_times: [1.0, 2.0, 3.0]")
    return sets


def run_actuator_sweep(case: PDECase, datasets: Mapping[str, np.ndarray],
                       settings: SMPCSettings, *, seed: int,
                       model_error_std: float | None = None,
                       processes: int = 1) -> ActuatorSweep:
    """The measured-state loop with each actuator set (module docstring); chance constraints
    off. An empty sweep (or a case without actuator shapes and an empty sweep) returns an
    :class:`ActuatorSweep` with no experiments and a note saying so.

    ``datasets``: the ``pce_fields`` datasets (``node_fields (N_s, n_comp, nt, *space)``,
    ``nodes (N_s, 1)``, ...; :func:`~pinnpce.smpc.experiments.builders.build_setup`).
    ``processes``: worker processes per batch of measured loops (the stage's ``--threads``;
    :func:`~pinnpce.smpc.experiments.experiment.run_batch`: the same loops bitwise for any
    number).
    """
    sets = check_sweep(case, settings)
    times = np.asarray(settings.report_times or (), dtype=np.float64)
    sweep = ActuatorSweep(case, sets, times)
    if not sets:
        sweep.note = (f"{case.name}.smpc.actuators.sweep is empty: no actuator sets swept"
                      if isinstance(case, ActuatorShapes) else
                      f"case {case.name!r} has no actuator shapes: no sweep")
        logger.info("%s: %s", case.name, sweep.note)
        return sweep
    # E over the node plants is what the sweep reports: few true plants (timing samples only)
    free = replace(settings.with_chance(enabled=False), n_true=int(settings.actuators.n_true),
                   feedback="measured")
    for actuators in sets:
        logger.info("%s: actuator sweep, %s x %d", case.name, actuators.kind, actuators.count)
        sweep.experiments.append(run_experiment(
            case, datasets, free, seed=seed, model_error_std=model_error_std,
            actuators=actuators, constrained=False, compare_no_learning=False, progress=True,
            processes=processes))
    return sweep


def _rel_l2(exp: Experiment, states: np.ndarray | None, steps: np.ndarray
            ) -> np.ndarray:
    if states is None:
        return np.full(steps.size, np.nan)
    mean = exp.quadrature_mean(states)
    ref = exp.reference_series()
    return np.array([relative_l2_at(mean[k], ref[k]) if k <= exp.setup.n_steps else np.nan
                     for k in steps])


def sweep_datasets(sweep: ActuatorSweep) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(datasets, attrs) of the ``actuator_sweep`` artifact.

    ``counts (n_sets,)`` m of each set, ``report_times (n_τ,)``, ``tracking_rel_l2`` and
    ``best_rel_l2 (n_sets, n_τ)``, ``solve_ms_median``, ``update_ms_median``, ``n_fallback
    (n_sets,)``; ``x (nx,)``, ``mean``, ``best_mean (n_sets, n_τ, nx)`` (E over the node
    plants: closed loop and open-loop optimum) and ``reference (n_τ, nx)``; ``control_<m>
    (K, m)`` the E-mean input of each set. attrs ``case``, ``kinds`` (per set), ``note``.
    """
    ds: dict[str, np.ndarray] = {"counts": np.array([s.count for s in sweep.sets],
                                                   dtype=np.int64),
                                 "report_times": sweep.report_times}
    attrs: dict[str, Any] = {"case": sweep.case.name, "kinds": [s.kind for s in sweep.sets],
                             "note": sweep.note,
                             "mean_definition": "Gauss quadrature over the N_s node plants, "
                                                "each under its own measured-state loop"}
    if not sweep.experiments:
        return ds, attrs
    rows: dict[str, list] = {k: [] for k in ("track", "best", "solve", "update", "fallback",
                                             "mean", "best_mean")}
    for actuators, exp in zip(sweep.sets, sweep.experiments, strict=True):
        steps = sweep.report_steps(exp)
        states = exp.main.states()
        rows["track"].append(_rel_l2(exp, states, steps))
        rows["best"].append(_rel_l2(exp, exp.open_loop_states, steps))
        rows["solve"].append(1e3 * float(np.median(exp.main.stacked("solve_seconds"))))
        rows["update"].append(1e3 * float(np.median(exp.main.stacked("update_seconds"))))
        rows["fallback"].append(exp.main.n_fallback())
        keep = np.minimum(steps, exp.setup.n_steps)
        rows["mean"].append(exp.quadrature_mean(states)[keep])
        best = exp.open_loop_states if exp.open_loop_states is not None else states * np.nan
        rows["best_mean"].append(exp.quadrature_mean(best)[keep])
        inputs = np.einsum("kjm,j->km", exp.main.inputs()[:, exp.n_true:], exp.weights)
        ds[f"control_{actuators.count}"] = inputs
        ds["reference"] = exp.reference_series()[keep]
        ds["x"] = np.asarray(exp.setup.state_grid)
    ds.update(tracking_rel_l2=np.array(rows["track"]), best_rel_l2=np.array(rows["best"]),
              solve_ms_median=np.array(rows["solve"]), update_ms_median=np.array(rows["update"]),
              n_fallback=np.array(rows["fallback"], dtype=np.int64),
              mean=np.array(rows["mean"]), best_mean=np.array(rows["best_mean"]))
    return ds, attrs


def sweep_metrics(sweep: ActuatorSweep) -> dict[str, float]:
    """``<case>.actuators.m<count>.*`` per actuator set (module docstring for the definitions).

    ``tracking_rel_l2_<t>`` and ``best_rel_l2_<t>`` at each report time (suffix ``t<τ>``,
    ``.`` written ``p``), ``tracking_rel_l2_max``, ``best_rel_l2_max``, ``tracking_vs_best_max``
    (max over τ of tracking/best), ``solve_ms_median``, ``update_ms_median``, ``n_fallback``;
    and ``<case>.actuators.n_sets``, the actuator sets swept (0: no sweep, e.g. NS).
    """
    ds, _ = sweep_datasets(sweep)
    name = sweep.case.name
    out: dict[str, float] = {f"{name}.actuators.n_sets": float(len(sweep.experiments))}
    if not sweep.experiments:
        return out
    for i, actuators in enumerate(sweep.sets):
        group = f"{name}.actuators.{actuators.label}"
        track, best = ds["tracking_rel_l2"][i], ds["best_rel_l2"][i]
        for tau, a, b in zip(sweep.report_times, track, best, strict=True):
            if not np.isfinite(a):
                continue
            tag = f"t{float(tau):g}".replace(".", "p")
            out[f"{group}.tracking_rel_l2_{tag}"] = float(a)
            out[f"{group}.best_rel_l2_{tag}"] = float(b)
        finite = np.isfinite(track) & np.isfinite(best)
        if np.any(finite):
            out[f"{group}.tracking_rel_l2_max"] = float(np.max(track[finite]))
            out[f"{group}.best_rel_l2_max"] = float(np.max(best[finite]))
            out[f"{group}.tracking_vs_best_max"] = float(np.max(track[finite] / best[finite]))
        out[f"{group}.solve_ms_median"] = float(ds["solve_ms_median"][i])
        out[f"{group}.update_ms_median"] = float(ds["update_ms_median"][i])
        out[f"{group}.n_fallback"] = float(ds["n_fallback"][i])
    return out
