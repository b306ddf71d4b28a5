"""One function per figure, reading artifacts only (imports nothing of the package but io).

Each ``fig_<label>(…artifact paths…, out)`` reads the artifacts it draws through
:func:`pinnpce.plotting.common.load` and writes every path in ``out`` (``.pdf``,
``.png``) atomically. Names follow the paper's labels (``fig:NS_forward_mean`` →
:func:`fig_NS_forward_mean`); the extra figures are
:func:`fig_violation_rates`, :func:`fig_time_to_accuracy`,
:func:`fig_speedup_vs_samples`, :func:`fig_error_budget`, :func:`fig_learning` and
:func:`fig_actuator_sweep`.
``pinnpce.stages.figures`` maps figure names to these functions and their inputs.
"""

from __future__ import annotations

from pinnpce.plotting.actuators import fig_actuator_sweep
from pinnpce.plotting.control import fig_Burgers_control, fig_kdv_control
from pinnpce.plotting.decay import fig_pce_decay
from pinnpce.plotting.error_budget import fig_error_budget
from pinnpce.plotting.forward import (
    fig_Burgers_analysis,
    fig_kdv_analysis,
    fig_NS_forward_mean,
    fig_NS_forward_std,
)
from pinnpce.plotting.learning import fig_learning
from pinnpce.plotting.navier_stokes import (
    fig_NS_control_performance,
    fig_NS_controlled_mean,
    fig_NS_pce_validation,
    fig_NS_tracking_error_fields,
)
from pinnpce.plotting.speedup import fig_speedup_vs_samples
from pinnpce.plotting.training import fig_time_to_accuracy
from pinnpce.plotting.violation import fig_violation_rates

__all__ = [
    "fig_Burgers_analysis", "fig_Burgers_control", "fig_NS_control_performance",
    "fig_NS_controlled_mean", "fig_NS_forward_mean", "fig_NS_forward_std",
    "fig_NS_pce_validation", "fig_NS_tracking_error_fields", "fig_actuator_sweep",
    "fig_error_budget", "fig_kdv_analysis", "fig_kdv_control", "fig_learning", "fig_pce_decay",
    "fig_speedup_vs_samples", "fig_time_to_accuracy", "fig_violation_rates",
]
