"""Stochastic MPC on PINN-PCE moments (paper section "Stochastic Model Predictive Control").

Algorithm alg:pinn_pce_smpc as a library:

* prediction: a one-step map of the node states (:class:`GalileanShiftMap` for a
  uniform input on Burgers/KdV, :class:`TaylorGreenAmplitudeMap` for the forced
  Taylor–Green amplitude, :class:`SpectralStepMap` the ``discretized`` map with m
  actuators :func:`actuator_shapes`) composed with a moment map (:class:`PCEMoments`,
  eqs. smpc_coeff_dyn–smpc_cov_dyn, or :class:`SampleMoments` for Monte Carlo)
  in a :class:`MomentPredictor`, with exact gradients;
* problem: :class:`TrackingCost` (eq. smpc_cost), :class:`InputSet`
  (eq. smpc_input), :class:`ChanceConstraints` (eq. smpc_chance_tightened),
  :class:`MoveBlocking` (eq. NS_SMPC_cost);
* solvers: :class:`QPController` (affine maps: the condensed bound-only QP by an active-set
  method, :func:`~pinnpce.smpc.box_qp.solve_box_qp`, or cvxpy QP/SOCP, CLARABEL) and
  :class:`GradientController` (scipy L-BFGS-B / SLSQP);
* closed loop: :func:`run_closed_loop` against a plant (:class:`AmplitudePlant`,
  :class:`SpectralPlant`), :func:`best_open_loop`;
* per-case assembly and the experiment of the ``smpc`` stage:
  :func:`build_setup`, :func:`run_experiment`; the Monte Carlo baseline
  :func:`run_baseline`.
"""

from pinnpce.smpc.amplitude_map import TaylorGreenAmplitudeMap, taylor_green_mode_amplitude
from pinnpce.smpc.baseline import BaselineResult, run_baseline
from pinnpce.smpc.builders import PAPER_SETTINGS, SMPCSetup, build_setup, resolve_settings
from pinnpce.smpc.closed_loop import (
    ClosedLoopResult,
    best_open_loop,
    closed_loop_cost,
    run_closed_loop,
)
from pinnpce.smpc.controller import GradientController, QPController, SolveResult
from pinnpce.smpc.discretized_map import SpectralStepMap, actuator_shapes
from pinnpce.smpc.experiment import Experiment, run_experiment
from pinnpce.smpc.moments import MomentMap, PCEMoments, SampleMoments
from pinnpce.smpc.plant import AmplitudePlant, SpectralPlant
from pinnpce.smpc.predictor import AffineMap, MomentPredictor, OneStepMap, PredictedMoments
from pinnpce.smpc.problem import ChanceConstraints, InputSet, MoveBlocking, TrackingCost
from pinnpce.smpc.shift_map import GalileanShiftMap

__all__ = [
    "AffineMap", "AmplitudePlant", "BaselineResult", "SpectralStepMap", "actuator_shapes",
    "run_baseline", "ChanceConstraints", "ClosedLoopResult", "Experiment",
    "GalileanShiftMap", "GradientController", "InputSet", "MomentMap", "MomentPredictor",
    "MoveBlocking", "OneStepMap", "PAPER_SETTINGS", "PCEMoments", "PredictedMoments",
    "QPController", "SMPCSetup", "SampleMoments", "SolveResult", "SpectralPlant",
    "TaylorGreenAmplitudeMap", "TrackingCost", "best_open_loop", "build_setup",
    "closed_loop_cost", "resolve_settings", "run_closed_loop", "run_experiment",
    "taylor_green_mode_amplitude",
]
