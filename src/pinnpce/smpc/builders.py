"""Assemble an SMPC problem for a case from the PINN-PCE fields and the ``smpc`` config section.

The paper's settings per case (``PAPER_SETTINGS``) fill every key the config
leaves ``null``:

* Burgers (sec:case2): Δt = 0.02, 250 steps, re-solve every 4, N = 100,
  λ = 0.01, cost Σ E‖u − u_ref‖² + λU² (no input bound is stated: unbounded);
* KdV (sec:case1): Δt = 0.02, 100 steps, every 5, N = 20, λ = 0.01, |U| ≤ 5;
* Navier–Stokes (sec:case3): Δt_c = 0.1, N_p = 15, N_c = 5, ρ = 0.2,
  λ_a = 0.005, |a| ≤ 0.1, every step, cost eq. NS_SMPC_cost.

The control step is the spacing of the fields' time grid (``grid.nt``), so
the paper's Δt needs nt = 251 (Burgers), 101 (KdV), 51 (NS). The state
vector z is the field on the fields' x grid (Burgers, KdV) or the
Taylor–Green amplitude (NS, eq. NS_spatial_amp_equiv makes amplitude
tracking equivalent to velocity-field tracking).

Chance constraint per case (``smpc.chance``), P[C z ≤ b] ≥ 1 − δ at every
predicted step: NS a lower bound on the amplitude, A ≥ ``lower``; Burgers and
KdV pointwise upper bounds u(x_s, t) ≤ ``upper`` at the sensor points
``sensors`` (nearest grid points).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce.pdes.base import PDECase
from pinnpce.smpc.amplitude_map import TaylorGreenAmplitudeMap, taylor_green_mode_amplitude
from pinnpce.smpc.controller import GradientController, QPController
from pinnpce.smpc.discretized_map import SpectralStepMap, actuator_shapes
from pinnpce.smpc.moments import PCEMoments
from pinnpce.smpc.plant import AmplitudePlant, SpectralPlant
from pinnpce.smpc.predictor import MomentPredictor
from pinnpce.smpc.problem import ChanceConstraints, InputSet, MoveBlocking, TrackingCost
from pinnpce.smpc.shift_map import GalileanShiftMap

__all__ = ["PAPER_SETTINGS", "SMPCSetup", "resolve_settings", "build_setup", "node_states"]

#: The paper's closed-loop settings, used where ``smpc.<key>`` is null.
PAPER_SETTINGS: dict[str, dict[str, Any]] = {
    "burgers": {
        "horizon": 100, "control_moves": None, "update_every": 4, "input_weight": 0.01,
        "rho": 0.0, "input_bounds": None, "report_times": [1.0, 2.0, 3.0],
        "chance": {"sensors": [0.5, 2.5], "upper": 0.2, "lower": None},
    },
    "kdv": {
        "horizon": 20, "control_moves": None, "update_every": 5, "input_weight": 0.01,
        "rho": 0.0, "input_bounds": [-5.0, 5.0], "report_times": [0.5, 1.0, 1.5],
        "chance": {"sensors": [2.5, 17.5], "upper": None, "lower": -0.15},
    },
    "ns": {
        "horizon": 15, "control_moves": 5, "update_every": 1, "input_weight": 0.005,
        "rho": 0.2, "input_bounds": [-0.1, 0.1], "report_times": [1.0, 3.0, 5.0],
        "chance": {"sensors": None, "upper": None, "lower": 0.905},
    },
}

_DEFAULT_CHANCE = {"delta": 0.05, "epsilon_p": 0.0, "delta_sweep": [0.01, 0.05, 0.1, 0.2],
                   "quantile": "gaussian"}


def resolve_settings(case: str, smpc: Mapping[str, Any] | None) -> dict[str, Any]:
    """The ``smpc`` section with every null key replaced by the paper's value for ``case``."""
    smpc = dict(smpc or {})
    paper = PAPER_SETTINGS.get(case, PAPER_SETTINGS["burgers"] if case != "ns" else {})
    out = {
        "controller": "auto", "qp_solver": "dense", "n_steps": None,
        "amplitude_scheme": "exact", "input_penalty": "per_step", "state_norm": "sum",
        "plant_substeps": 4, "n_true": 64, "slack_penalty": 1.0e4, "max_iter": 200,
        "tol": 1.0e-10, "optimizer": "auto", "gn_max_iter": 4, "gn_cg_iter": 4,
        "gn_tol": 1.0e-2,
        "open_loop": True, "verification": True, "feedback": "none", "map": "auto",
        "map_substeps": 1,
        "map_scheme": "ifrk4",
        "actuators": {"kind": "uniform", "count": 1, "width": None},
    }
    for key, value in paper.items():
        if key != "chance":
            out[key] = value
    for key, value in smpc.items():
        if key == "actuators" and isinstance(value, Mapping):
            out["actuators"] = {**out["actuators"],
                                **{k: v for k, v in value.items() if v is not None}}
        elif key != "chance" and value is not None:
            out[key] = value
    chance = {**_DEFAULT_CHANCE, "enabled": True, **paper.get("chance", {})}
    for key, value in dict(smpc.get("chance") or {}).items():
        if value is not None:
            chance[key] = value
    out["chance"] = chance
    return out


def node_states(case: PDECase, datasets: Mapping[str, np.ndarray]) -> np.ndarray:
    """Uncontrolled PINN-PCE node states: (N_s, nt, nx) field u, or (N_s, nt) NS amplitude."""
    fields = np.asarray(datasets["node_fields"], dtype=np.float64)
    if case.control == "taylor_green_amplitude":
        return taylor_green_mode_amplitude(fields[:, :2], datasets["x"], datasets["y"])
    if case.control == "uniform":
        return fields[:, 0]
    raise ValueError(f"case {case.name!r}: no SMPC prediction map for control {case.control!r}")


@dataclass
class SMPCSetup:
    """Everything one closed loop needs.

    Attributes:
        predictor: node-state map + PCE moments.
        controller: the update solver.
        reference: k (N,) -> r (N, n) target at t_k = k Δt.
        n_steps: K, closed-loop steps.
        update_every: steps between updates.
        dt: control step.
        make_plant: ν (B,) -> plant at those parameters.
        settings: the resolved ``smpc`` section.
        constraints: the chance constraints (also held by the controller, or None there
            when switched off).
        state_grid: x (nx,) for 1D cases, None for NS.
    """

    predictor: MomentPredictor
    controller: QPController | GradientController
    reference: Callable[[np.ndarray], np.ndarray]
    n_steps: int
    update_every: int
    dt: float
    make_plant: Callable[[np.ndarray], Any]
    settings: dict[str, Any]
    constraints: ChanceConstraints | None
    state_grid: np.ndarray | None


def _chance_constraints(case: PDECase, settings: Mapping[str, Any], x: np.ndarray | None,
                        epsilon_p: float | np.ndarray) -> ChanceConstraints | None:
    chance = settings["chance"]
    if not chance.get("enabled", True):
        return None
    rows, bounds, labels = [], [], []
    n = 1 if x is None else x.size
    points = [None] if x is None else list(chance.get("sensors") or [])
    for point in points:
        row = np.zeros(n)
        if point is None:
            row[0] = 1.0
        else:
            idx = int(np.argmin(np.abs(x - float(point))))
            row[idx] = 1.0
        if chance.get("upper") is not None:
            rows.append(row)
            bounds.append(float(chance["upper"]))
            labels.append(f"z({point}) <= {chance['upper']}")
        if chance.get("lower") is not None:
            rows.append(-row)
            bounds.append(-float(chance["lower"]))
            labels.append(f"z({point}) >= {chance['lower']}")
    if not rows:
        return None
    q = len(rows)
    return ChanceConstraints(np.array(rows), np.array(bounds), np.full(q, float(chance["delta"])),
                             epsilon_p=epsilon_p, tightened=True, labels=tuple(labels),
                             quantile_kind=str(chance.get("quantile", "gaussian")))


def build_setup(
    case: PDECase,
    datasets: Mapping[str, np.ndarray],
    smpc: Mapping[str, Any] | None,
    *,
    families: list[str] | None = None,
    epsilon_p: float | np.ndarray | None = None,
    with_constraints: bool = False,
    tightened: bool = True,
) -> SMPCSetup:
    """Predictor, controller, reference and plant factory for ``case``.

    Args:
        case: the PDE case.
        datasets: the ``pce_fields`` datasets (``t``, ``x``[, ``y``], ``nodes``,
            ``weights``, ``multi_indices``, ``node_fields``).
        smpc: the ``smpc`` config section (nulls take the paper's values).
        families: polynomial family per ξ dimension (default the case's).
        epsilon_p: ε_P of the tightening, one number or one per constraint row (default
            ``smpc.chance.epsilon_p`` when that is a number).
        with_constraints: put the chance constraints into the controller.
        tightened: with them, use the tightened form (False: the nominal C μ ≤ b).
    """
    settings = resolve_settings(case.name, smpc)
    t = np.asarray(datasets["t"], dtype=np.float64)
    dt = float(t[1] - t[0])
    if not np.allclose(np.diff(t), dt, rtol=1e-9, atol=1e-12):
        raise ValueError("fields.h5: the time grid must be uniform (t = linspace(0, T, nt))")
    families = families or [case.parameter.pce_family]
    moments = PCEMoments(datasets["nodes"], datasets["weights"], datasets["multi_indices"],
                         families)
    nu_nodes = case.parameter.from_standard(np.asarray(datasets["nodes"])[:, 0])
    states = node_states(case, datasets)
    x: np.ndarray | None
    if case.control == "taylor_green_amplitude":
        step_map: Any = TaylorGreenAmplitudeMap(states, nu_nodes, dt,
                                                settings["amplitude_scheme"])
        x = None

        def reference(k: np.ndarray) -> np.ndarray:
            return case.reference_amplitude(np.asarray(k) * dt)[:, None]

        def make_plant(nu: np.ndarray) -> Any:
            return AmplitudePlant(nu, dt)

        state_weight = np.ones(1)
    else:
        x = np.asarray(datasets["x"], dtype=np.float64)
        act = settings["actuators"]
        shapes = actuator_shapes(act["kind"], int(act["count"]), x, case.lengths[0],
                                 act.get("width"))
        kind_map = settings["map"]
        if kind_map == "auto":
            kind_map = "surrogate" if act["kind"] == "uniform" else "discretized"
        if kind_map == "surrogate":
            if act["kind"] != "uniform":
                raise ValueError("smpc.map: 'surrogate' (the shift map) needs the uniform "
                                 "actuator; use map: discretized for "
                                 f"actuators.kind = {act['kind']!r}")
            step_map = GalileanShiftMap(states, case.lengths[0], case.galilean_speed, dt)
        elif kind_map == "discretized":
            step_map = SpectralStepMap(case, states[:, 0], nu_nodes, shapes, dt,
                                       int(settings["map_substeps"]), n_times=t.size,
                                       scheme=settings["map_scheme"])
        else:
            raise ValueError(f"smpc.map must be auto, surrogate or discretized, got {kind_map!r}")
        plant_shapes = None if act["kind"] == "uniform" else shapes

        def reference(k: np.ndarray) -> np.ndarray:
            return case.reference_trajectory(np.asarray(k)[:, None] * dt, x[None, :])

        substeps = int(settings["plant_substeps"])

        def make_plant(nu: np.ndarray) -> Any:
            return SpectralPlant(case, nu, x, dt, substeps, shapes=plant_shapes)

        norm = settings["state_norm"]
        if norm not in ("sum", "mean"):
            raise ValueError(f"smpc.state_norm must be 'sum' or 'mean', got {norm!r}")
        state_weight = np.full(x.size, 1.0 if norm == "sum" else 1.0 / x.size)
    predictor = MomentPredictor(step_map, moments)
    bounds = settings["input_bounds"]
    m = int(step_map.n_inputs)
    inputs = InputSet(np.full(m, -np.inf if bounds is None else float(bounds[0])),
                      np.full(m, np.inf if bounds is None else float(bounds[1])))
    cost = TrackingCost(state_weight, np.full(m, float(settings["input_weight"])),
                        variance_weight=1.0 + float(settings["rho"]), terminal_factor=1.0)
    eps = settings["chance"]["epsilon_p"] if epsilon_p is None else epsilon_p
    if isinstance(eps, str):
        if with_constraints:
            raise ValueError(f"smpc.chance.epsilon_p: {eps!r} is resolved from artifacts by "
                             "pinnpce.stages.smpc.resolve_epsilon; pass epsilon_p= (a number "
                             "or one per constraint row) to build_setup/run_experiment")
        eps = 0.0  # unconstrained controller (e.g. the MC baseline): ε_P is not used
    constraints = _chance_constraints(case, settings, x, np.asarray(eps, dtype=np.float64))
    if constraints is not None and not tightened:
        constraints = constraints.with_tightening(False)
    horizon = int(settings["horizon"])
    moves = settings["control_moves"]
    if settings["input_penalty"] not in ("per_step", "per_move"):
        raise ValueError("smpc.input_penalty must be 'per_step' or 'per_move', "
                         f"got {settings['input_penalty']!r}")
    blocking = MoveBlocking(None if moves is None else int(moves))
    kind = settings["controller"]
    if kind == "auto":
        kind = "qp" if hasattr(step_map, "affine") else "gradient"
    active = constraints if with_constraints else None
    controller: QPController | GradientController
    if kind == "qp":
        controller = QPController(predictor, cost, inputs, horizon, blocking, active,
                                  solver=settings["qp_solver"],
                                  slack_penalty=float(settings["slack_penalty"]),
                                  per_move_penalty=settings["input_penalty"] == "per_move")
    elif kind == "gradient":
        controller = GradientController(predictor, cost, inputs, horizon, blocking, active,
                                        max_iter=int(settings["max_iter"]),
                                        tol=float(settings["tol"]),
                                        optimizer=str(settings["optimizer"]),
                                        gn_max_iter=int(settings["gn_max_iter"]),
                                        gn_cg_iter=int(settings["gn_cg_iter"]),
                                        gn_tol=float(settings["gn_tol"]))
    else:
        raise ValueError(f"smpc.controller must be 'auto', 'qp' or 'gradient', got {kind!r}")
    n_steps = settings["n_steps"] or (t.size - 1)
    return SMPCSetup(predictor, controller, reference, int(n_steps),
                     int(settings["update_every"]), dt, make_plant, settings, constraints, x)
