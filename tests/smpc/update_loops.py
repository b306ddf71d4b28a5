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
