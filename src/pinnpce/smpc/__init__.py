"""Stochastic MPC on PINN-PCE moments (paper section "Stochastic Model Predictive Control").

Algorithm alg:pinn_pce_smpc as a library:

* prediction: a one-step map of the node states (:class:`GalileanShiftMap` for a
  uniform input on a :class:`~pinnpce.pdes.base.GalileanShift` case (Burgers/KdV),
  :class:`TaylorGreenAmplitudeMap` for an :class:`~pinnpce.pdes.base.AmplitudeMode`
  (the forced Taylor–Green amplitude), :class:`SpectralStepMap` the ``discretized`` map
  with m actuators of the case's :class:`~pinnpce.pdes.base.ActuatorShapes`) composed
  with a moment map (:class:`PCEMoments`, eqs. smpc_coeff_dyn–smpc_cov_dyn, or
  :class:`SampleMoments` for Monte Carlo) in a :class:`MomentPredictor`, with exact
  gradients; a map's optional abilities are Protocols (:class:`AffineMap`,
  ``AffineOffsetMap``, :class:`FusedObjectiveMap`, :class:`GaussNewtonHessianMap`,
  :class:`LinearizableMap`, ``NewtonObjectiveMap``, :class:`RowsJacobianMap`);
* problem: :class:`TrackingCost` (eq. smpc_cost), :class:`InputSet`
  (eq. smpc_input), :class:`ChanceConstraints` (eq. smpc_chance_tightened),
  :class:`MoveBlocking` (eq. NS_SMPC_cost);
* solvers: :class:`QPController` (affine maps: the condensed bound-only QP by an active-set
  method, :class:`~pinnpce.smpc.control.box_qp.BoxQP`, the chance-constrained one by a dual
  active-set method, DAQP (:mod:`~pinnpce.smpc.control.daqp_qp`) or
  :mod:`~pinnpce.smpc.control.active_set_qp` (``smpc.qp_backend``), or cvxpy QP/SOCP, CLARABEL;
  :mod:`~pinnpce.smpc.control.qp_controller`) and :class:`GradientController` (scipy L-BFGS-B,
  the projected Newton update of :mod:`~pinnpce.smpc.control.projected_newton` (shift map),
  or the Gauss–Newton update of :mod:`~pinnpce.smpc.control.gauss_newton`; with chance
  constraints the SQP of :mod:`~pinnpce.smpc.control.sqp` or scipy SLSQP;
  :mod:`~pinnpce.smpc.control.gradient_controller`);
* closed loop: :func:`run_loop` of a :class:`LoopProblem` against a plant
  (:class:`AmplitudePlant`, :class:`SpectralPlant`; the paper-verification loop is its case
  without feedback), :func:`best_open_loop`;
* settings: :class:`SMPCSettings`, :class:`BaselineSettings` (the validated sections);
* per-case assembly and the experiment of the ``smpc`` stage:
  :func:`build_setup`, :func:`run_experiment`, the artifact
  :func:`~pinnpce.smpc.experiments.closed_loop_artifact.closed_loop_datasets`; the Monte Carlo
  baseline :func:`run_baseline`.

Importing this package does not import torch: only :class:`SpectralStepMap` (the
``discretized`` map, a torch float64 graph) needs it, and it is imported on first use.
"""

from typing import Any

from pinnpce.smpc.control.controller import SolveResult
from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.control.problem import ChanceConstraints, InputSet, MoveBlocking, TrackingCost
from pinnpce.smpc.control.qp_controller import QPController
from pinnpce.smpc.experiments.baseline import BaselineResult, run_baseline
from pinnpce.smpc.experiments.builders import SMPCSetup, build_setup
from pinnpce.smpc.experiments.experiment import Experiment, run_experiment
from pinnpce.smpc.experiments.settings import BaselineSettings, SMPCSettings
from pinnpce.smpc.loops.loop import LoopProblem, LoopRun, run_loop
from pinnpce.smpc.loops.open_loop import best_open_loop, closed_loop_cost
from pinnpce.smpc.loops.plant import AmplitudePlant, SpectralPlant
from pinnpce.smpc.prediction.amplitude_map import TaylorGreenAmplitudeMap
from pinnpce.smpc.prediction.moments import MomentMap, PCEMoments, ProjectionMoments, SampleMoments
from pinnpce.smpc.prediction.predictor import (
    AffineMap,
    FusedObjectiveMap,
    GaussNewtonHessianMap,
    LinearizableMap,
    MomentPredictor,
    OneStepMap,
    PredictedMoments,
    RowsJacobianMap,
)
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap

__all__ = [
    "AffineMap", "AmplitudePlant", "BaselineResult", "BaselineSettings", "ChanceConstraints",
    "Experiment", "LoopProblem", "LoopRun", "FusedObjectiveMap", "GalileanShiftMap",
    "GaussNewtonHessianMap", "GradientController", "InputSet", "LinearizableMap", "MomentMap",
    "MomentPredictor", "MoveBlocking", "OneStepMap", "PCEMoments", "PredictedMoments",
    "ProjectionMoments", "QPController", "RowsJacobianMap", "SMPCSettings", "SMPCSetup",
    "SampleMoments", "SolveResult", "SpectralPlant", "SpectralStepMap",
    "TaylorGreenAmplitudeMap", "TrackingCost", "best_open_loop", "build_setup",
    "closed_loop_cost", "run_baseline", "run_experiment", "run_loop",
]


def __getattr__(name: str) -> Any:
    """``SpectralStepMap`` on first use (its module imports torch)."""
    if name == "SpectralStepMap":
        from pinnpce.smpc.prediction.discretized_map import SpectralStepMap

        return SpectralStepMap
    raise AttributeError(f"module 'pinnpce.smpc' has no attribute {name!r}")
