"""The receding-horizon update loop of the smpc solver tests: a controller solving along its
own plans on its map, without a plant (the loop tests use ``run_loop``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def receding_updates(ctrl: Any, reference: Callable[[np.ndarray], np.ndarray],
                     updates: int) -> list:
    """``updates`` solves from k = 0 (the map reset first), each warm-started from the
    previous plan's tail and followed by one step of the map under the plan's first move;
    returns the solve results in order."""
    amap = ctrl.predictor.map
    amap.reset()
    plan, out = None, []
    for _ in range(updates):
        res = ctrl.solve(reference(amap.time_index + 1 + np.arange(ctrl.horizon_now())), plan)
        out.append(res)
        amap.advance(res.v[:1])
        plan = res.v[1:]
    return out


def closed_loop_run_cost(setup: Any, n_steps: int, update_every: int,
                         plant_value: float = 1.0) -> tuple[float, list[str]]:
    """(the whole-run cost of ``setup``'s closed loop of ``n_steps`` steps, re-solved every
    ``update_every``, on the plant at parameter ``plant_value`` (no feedback), its update
    statuses)."""
    from dataclasses import replace

    from pinnpce.smpc.loops.loop import run_loop
    from pinnpce.smpc.loops.open_loop import closed_loop_cost

    result = run_loop(replace(setup.loop_problem(), n_steps=n_steps, update_every=update_every),
                      setup.make_plant(np.array([plant_value])))
    cost = closed_loop_cost(setup.predictor, setup.controller.cost, result.inputs,
                            setup.reference)
    return cost, list(result.statuses)
