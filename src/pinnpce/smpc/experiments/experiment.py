"""The SMPC experiment of one case: the closed loops the ``smpc`` stage runs.

:func:`run_experiment` runs, from the PINN-PCE fields, with the closed loop of
:func:`~pinnpce.smpc.loops.loop.run_loop`:

1. the uncontrolled plant (all inputs 0) at the B true draws and the N_s Gauss nodes;
2. the main loop (``main``), without state constraints (the paper's set-up), for the B true
   plants and the N_s node plants (whose Gauss-quadrature mean gives the paper-style mean
   trajectory metrics). ``smpc.feedback: measured`` (the default): one loop per plant,
   measured with its own noise generator
   :func:`~pinnpce.smpc.estimation.measurement.plant_rng` (seed, p) (the same in every
   loop below, so the loops are compared on the same noise) and, with
   ``smpc.measurement.learning``, the online learning of ξ. ``smpc.feedback: none`` (the
   paper-verification special case): one loop without feedback drives the whole batch,
   the node states advanced by the surrogate;
3. with learning, the same loops without it (``no_learning``: prior nodes, the estimate
   correcting the prediction);
4. the best open-loop input sequence over the whole horizon on the PINN-PCE model under the
   prior (:func:`~pinnpce.smpc.loops.open_loop.best_open_loop`) and the plant's response to
   it (without feedback also the whole-run costs of both,
   :func:`~pinnpce.smpc.loops.open_loop.closed_loop_cost`);
5. with a chance constraint: the main loop tightened at ``smpc.chance.delta`` (eq.
   smpc_chance_tightened) and at every δ of ``smpc.chance.delta_sweep``, once nominal
   (C μ ≤ b, ``untightened``, δ-independent) and, where ε_P > 0, tightened with ε_P = 0
   (``tightened_eps0``); with feedback over the B true plants, without over the whole batch.

:func:`~pinnpce.smpc.experiments.metrics.experiment_metrics` turns it into metrics and
:func:`~pinnpce.smpc.experiments.closed_loop_artifact.closed_loop_datasets` into the
``closed_loop`` artifact. What the state is and which closed form verifies it are the case's
capabilities (:class:`~pinnpce.pdes.base.AmplitudeMode`, :class:`~pinnpce.pdes.base.ClosedForm`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from pinnpce.pdes.base import (
    ClosedForm,
    PDECase,
    exact_fields,
    parameter_values,
    uncertain_parameters,
)
from pinnpce.progress import Progress
from pinnpce.smpc.control.problem import ChanceConstraints
from pinnpce.smpc.estimation.measurement import MeasurementModel, plant_rng
from pinnpce.smpc.estimation.posterior_maps import map_at_nodes
from pinnpce.smpc.experiments.builders import (
    SMPCSetup,
    build_setup,
    node_states,
    surrogate_model_map,
)
from pinnpce.smpc.experiments.conformal_margin import (
    CALIBRATION_PLANT_OFFSET,
    ConformalMargin,
    corrected_epsilon,
    corrected_scores,
    epsilon_at,
    tightening_at,
)
from pinnpce.smpc.experiments.feedback import measurement_model
from pinnpce.smpc.experiments.plant_batch import (
    PlantBatchViews,
    map_plants,
    physical_parameters,
    reset_warm_state,
    sweep_deltas,
    true_parameter_batch,
)
from pinnpce.smpc.experiments.settings import ActuatorSettings, SMPCSettings
from pinnpce.smpc.loops.loop import Feedback, LoopRun, run_loop
from pinnpce.smpc.loops.open_loop import best_open_loop, closed_loop_cost

__all__ = ["BatchRun", "Experiment", "EpsilonP", "run_batch", "run_experiment",
           "verification_fields"]

logger = logging.getLogger(__name__)

#: ε_P of the tightening: one number, one per row (q,), a conformal margin, or unset
EpsilonP = float | np.ndarray | ConformalMargin | None


@dataclass
class BatchRun:
    """The loops of a batch of plants and the chance constraints they ran with (None: none):
    one :class:`~pinnpce.smpc.loops.loop.LoopRun` per plant (with feedback) or one
    for the whole batch (without)."""

    loops: list[LoopRun]
    constraints: ChanceConstraints | None = None

    def states(self) -> np.ndarray:
        """(K + 1, P, n) plant states."""
        return np.concatenate([loop.states for loop in self.loops], axis=1)

    def inputs(self) -> np.ndarray:
        """(K, P, m) each plant's applied inputs."""
        return np.concatenate([np.broadcast_to(loop.inputs[:, None], (
            loop.inputs.shape[0], loop.states.shape[1], loop.inputs.shape[1]))
            for loop in self.loops], axis=1)

    def stacked(self, name: str) -> np.ndarray:
        """A per-update attribute of every loop, stacked: (L, U, ...)."""
        return np.stack([np.asarray(getattr(loop, name)) for loop in self.loops])

    def n_fallback(self) -> int:
        """Updates whose solve failed (status ``"fallback"``), every loop."""
        return sum(loop.n_fallback() for loop in self.loops)

    def n_softened(self) -> int:
        """Updates whose plan is the soft (exact-penalty) QP's because the chance rows could
        not be met (status ``"softened"``, :mod:`pinnpce.smpc.control.active_set_qp`)."""
        return sum(loop.n_softened() for loop in self.loops)


@dataclass
class Experiment(PlantBatchViews):
    """Everything :func:`run_experiment` computed (module docstring); ``measurement`` None:
    the loops ran without feedback (``smpc.feedback: none``)."""

    case: PDECase
    setup: SMPCSetup
    weights: np.ndarray
    xi_true: np.ndarray
    main: BatchRun
    uncontrolled_states: np.ndarray
    measurement: MeasurementModel | None = None
    no_learning: BatchRun | None = None
    open_loop_inputs: np.ndarray | None = None
    open_loop_states: np.ndarray | None = None
    constrained: dict[str, BatchRun] = field(default_factory=dict)
    #: δ of ``smpc.chance.delta_sweep`` -> the tightened loops at that δ
    delta_sweep: dict[float, BatchRun] = field(default_factory=dict)
    space: dict[str, np.ndarray] = field(default_factory=dict)
    xi_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: without feedback: the whole-run cost of the main loop's and the open-loop inputs
    closed_loop_cost: float = float("nan")
    open_loop_cost: float = float("nan")
    #: worker processes per batch of measured loops (:func:`run_batch`)
    processes: int = 1

    @property
    def verification(self) -> bool:
        """Whether the loops ran without feedback (the paper-verification special case)."""
        return self.measurement is None

    @property
    def learning(self) -> bool:
        return self.measurement is not None and self.measurement.learning

    @property
    def xi_batch(self) -> np.ndarray:
        """(B + N_s,) ξ of every plant of the main loop: the true draws, then the nodes."""
        return np.concatenate([self.xi_true, self.xi_nodes])

    def node_mean_inputs(self) -> np.ndarray:
        """(K, m) the input sequence of the node plants: without feedback the one loop's,
        else the mean over the node plants' loops."""
        if self.verification:
            return self.main.loops[0].inputs
        return np.mean(self.main.inputs()[:, self.n_true:], axis=1)


def verification_fields(case: PDECase, datasets: Mapping[str, np.ndarray]
                        ) -> dict[str, np.ndarray] | None:
    """The fields with the node states replaced by the closed-form solution at the nodes.

    The paper's "independent PCE-SMPC verification calculation": the same SMPC with
    a surrogate-error-free prediction, for a case with a
    :class:`~pinnpce.pdes.base.ClosedForm` (Taylor–Green A = A_0 e^{−2νt} on the mode, eqs.
    ns_u–ns_v; Burgers Cole–Hopf, eq. burgers_analytical): ``node_fields`` =
    :func:`~pinnpce.pdes.base.exact_fields` on the fields' grid at ν(ξ_j) and, with M > 1
    uncertain parameters (:func:`~pinnpce.pdes.base.uncertain_parameters`), at every further
    parameter of node j as well (Burgers' a, Taylor–Green's A_0). ``None`` for cases without
    a closed form (KdV).

    Args:
        datasets: the ``pce_fields`` datasets (``nodes (N_s, M)``, the grid axes ``t (nt,)``,
            ``x (nx,)``[, ``y (ny,)``], ``node_fields (N_s, n_comp, nt, *space)``, ...).

    Returns:
        ``datasets`` with ``node_fields`` ``(N_s, n_comp, nt, *space)`` replaced, or None.

    Raises:
        ValueError: ``nodes`` has another number of columns than the case's M.
    """
    if not isinstance(case, ClosedForm):
        return None
    nodes = np.asarray(datasets["nodes"], dtype=np.float64)
    grid = {name: np.asarray(datasets[name], dtype=np.float64)
            for name in ("t", *case.space_names)}
    parameters = uncertain_parameters(case)
    if len(parameters) == 1:
        nu = case.parameter.from_standard(np.asarray(datasets["nodes"])[:, 0])
        return {**datasets, "node_fields": exact_fields(case, grid, nu)}
    if nodes.ndim != 2 or nodes.shape[1] != len(parameters):
        raise ValueError(
            f"{case.name}: the fields' nodes have shape {nodes.shape}, the case has M = "
            f"{len(parameters)} uncertain parameters {[p.name for p in parameters]}: project "
            "the fields with the same pde section")
    nu, extra = parameter_values(parameters, nodes)
    return {**datasets, "node_fields": exact_fields(case, grid, nu, **extra)}


def run_batch(case: PDECase, setup: SMPCSetup, measurement: MeasurementModel | None,
              nu: np.ndarray, plant_ids: np.ndarray, seed: int,
              datasets: Mapping[str, np.ndarray], progress: bool = False,
              processes: int = 1, chunk: int | None = None) -> BatchRun:
    """The loops of the plants ν_p (B,) under ``setup``: with a measurement one loop per
    plant, plant p drawing noise from plant_rng(seed, id_p) and starting without the warm
    state the plants before it left (:func:`~pinnpce.smpc.experiments.plant_batch.
    reset_warm_state`); without, one loop for the batch. A tqdm bar with ``progress`` on a
    terminal, ETA lines in the stage log either way. ``processes`` > 1 splits the measured
    plants over worker processes in chunks of ``chunk``
    (:func:`~pinnpce.smpc.experiments.plant_batch.map_plants`: the same loops bitwise, without
    ``final_posterior``, which does not pickle; M > 1, whose metrics read it, stays in this
    process).

    ``nu``: ``(B,)`` the plants' parameters; ``plant_ids``: ``(B,)`` their integer ids;
    ``datasets``: the ``pce_fields`` datasets (``node_fields (N_s, n_comp, nt, *space)``, ...).
    """
    problem = setup.loop_problem()
    terminal = None if progress else False
    if measurement is None:
        bar = Progress(max(int(setup.n_steps), 1), "closed loop", "step", terminal=terminal,
                       quiet_seconds=5.0)
        loop = run_loop(problem, setup.make_plant(np.asarray(nu)), None, bar)
        bar.close()
        return BatchRun([loop], setup.constraints)
    at_nodes = None
    if measurement.learning:
        at_nodes = map_at_nodes(case, setup.predictor.map, setup.predictor.moments,
                                node_states(case, datasets),
                                amplitude_scheme=setup.settings.amplitude_scheme,
                                likelihood_map=surrogate_model_map(case, datasets, setup))
    values = np.asarray(nu, dtype=np.float64)
    ids = np.asarray(plant_ids)
    if len(values) != len(ids):
        raise ValueError(f"plant_ids: one id per plant, got {ids.shape} for nu {values.shape}")
    pooled = int(processes) > 1 and values.ndim == 1

    def run_one(p: int) -> LoopRun:
        reset_warm_state(setup.controller)  # plant p's loop depends on p only
        feedback = Feedback(measurement, plant_rng(seed, int(ids[p])), at_nodes)
        loop = run_loop(problem, setup.make_plant(values[p: p + 1]), feedback)
        # a worker sends its loop back pickled; the posterior's family holds closures
        return replace(loop, final_posterior=None) if pooled else loop

    bar = Progress(max(len(nu), 1), f"{case.name}: measured loops", "plant", terminal=terminal)
    loops = map_plants(run_one, len(values), int(processes) if pooled else 1, chunk, bar.update)
    bar.close()
    return BatchRun(loops, setup.constraints)


def _uncontrolled(case: PDECase, datasets: Mapping[str, np.ndarray], setup: SMPCSetup,
                  seed: int) -> tuple[Experiment, np.ndarray]:
    """(the experiment with its uncontrolled states (K + 1, B + N_s, n), ν of its plant batch
    (B + N_s,) (M > 1: (B + N_s, M)): B seeded true draws, then the N_s nodes); the loops are
    the caller's."""
    xi_true, nu_true = true_parameter_batch(case, int(setup.settings.n_true), seed)
    nodes = np.asarray(datasets["nodes"], dtype=np.float64)
    xi_nodes = nodes[:, 0] if nodes.shape[1] == 1 else nodes  # M > 1: (N_s, M)
    batch = np.concatenate([nu_true, physical_parameters(case, xi_nodes)])
    plant = setup.make_plant(batch)
    uncontrolled = np.concatenate(
        [plant.states()[None], plant.advance(np.zeros((setup.n_steps, plant.n_inputs)))])
    weights = np.asarray(datasets["weights"], dtype=np.float64)
    space = {name: np.asarray(datasets[name], dtype=np.float64)
             for name in case.space_names if name in datasets}
    exp = Experiment(case, setup, weights, xi_true, BatchRun([]), uncontrolled, space=space,
                     xi_nodes=xi_nodes)
    return exp, batch


def run_experiment(
    case: PDECase,
    datasets: Mapping[str, np.ndarray],
    settings: SMPCSettings,
    *,
    seed: int,
    epsilon_p: EpsilonP = None,
    model_error_std: float | None = None,
    actuators: ActuatorSettings | None = None,
    constrained: bool = True,
    compare_no_learning: bool = True,
    progress: bool = False,
    feedback: str | None = None,
    processes: int = 1,
) -> Experiment:
    """Run the experiment of one case (module docstring) with ``settings`` (the validated
    ``smpc`` section; ``settings.feedback``, or ``feedback`` where given, picks the loops'
    feedback: ``measured`` or ``none``).

    Args:
        case, datasets: the case and its ``pce_fields`` (``nodes (N_s, 1)``, ``weights (N_s,)``,
            ``node_fields (N_s, n_comp, nt, *space)``, ...); seed: the true draws and the noise.
        epsilon_p: ε_P of the tightening (a number ``()`` or one per row ``(q,)``), or a
            :class:`~pinnpce.smpc.experiments.conformal_margin.ConformalMargin`: then every
            loop tightened at δ uses the back-off at δ_ξ and the conformal ε_P of δ_model
            (:func:`~pinnpce.smpc.experiments.conformal_margin.tightening_at`; with feedback
            its time profile over each horizon; the loop with ε_P = 0 the whole δ).
        model_error_std: σ_m of the likelihood
            (:func:`~pinnpce.smpc.experiments.feedback.measurement_model`).
        actuators: the actuator set, in place of ``settings.loop_actuators``.
        constrained: run the chance-constrained loops (step 5) where a constraint is set.
        compare_no_learning: with learning, also run step 3.
        processes: worker processes per batch of measured loops (the stage's ``--threads``;
            1: in this process), :func:`run_batch`.
    """
    overrides = {"loop_actuators": actuators, "feedback": feedback}
    settings = replace(SMPCSettings.from_section(settings, f"{case.name}.smpc"),
                       **{key: value for key, value in overrides.items() if value is not None})
    setup = build_setup(case, datasets, settings,
                        epsilon_p=epsilon_at(epsilon_p, settings.chance.delta))
    settings = setup.settings
    exp, batch = _uncontrolled(case, datasets, setup, seed)
    exp.processes = max(1, int(processes))
    if settings.feedback != "none":
        exp.measurement = measurement_model(case, datasets, settings, setup,
                                            model_error_std=model_error_std)
    _run_main(exp, datasets, batch, seed, compare_no_learning, progress)
    if settings.open_loop:
        _run_open_loop(exp, batch)
    if constrained and setup.constraints is not None:
        nu = batch if exp.verification else batch[: exp.n_true]
        _run_constrained(exp, datasets, settings, nu, seed, epsilon_p, progress)
    return exp


def _run_main(exp: Experiment, datasets: Mapping[str, np.ndarray], batch: np.ndarray,
              seed: int, compare_no_learning: bool, progress: bool) -> None:
    """Steps 2–3: the main loops over the whole batch (B + N_s,) (and without learning)."""
    case, setup, measurement = exp.case, exp.setup, exp.measurement
    ids = np.arange(len(batch))
    if measurement is None:
        logger.info("%s: SMPC closed loop, %d steps, update every %d", case.name,
                    setup.n_steps, setup.update_every)
    else:
        logger.info("%s: measured-state loops (%d plants, learning %s), sigma_y %.3g, "
                    "sigma_m %.3g", case.name, len(batch), measurement.learning,
                    measurement.noise_std, measurement.model_error_std)
    exp.main = run_batch(case, setup, measurement, batch, ids, seed, datasets, progress,
                         exp.processes)
    if measurement is None:
        exp.closed_loop_cost = closed_loop_cost(setup.predictor, setup.controller.cost,
                                                exp.main.loops[0].inputs, setup.reference)
    elif measurement.learning and compare_no_learning:
        plain = replace(measurement, posterior=None)
        logger.info("%s: the same loops without learning", case.name)
        exp.no_learning = run_batch(case, setup, plain, batch, ids, seed, datasets, progress,
                                    exp.processes)


def _run_open_loop(exp: Experiment, batch: np.ndarray) -> None:
    """Step 4: the best open-loop sequence, warm-started from the node plants' inputs, and
    the plants (B + N_s,) driven by it."""
    setup = exp.setup
    exp.open_loop_inputs = best_open_loop(setup.controller, setup.reference, setup.n_steps,
                                          warm=exp.node_mean_inputs())
    if exp.verification:
        exp.open_loop_cost = closed_loop_cost(setup.predictor, setup.controller.cost,
                                              exp.open_loop_inputs, setup.reference)
    plant = setup.make_plant(batch)
    exp.open_loop_states = np.concatenate([plant.states()[None],
                                           plant.advance(exp.open_loop_inputs)])


def _constrained_runs(setup: SMPCSetup, settings: SMPCSettings, epsilon_p: EpsilonP
                      ) -> list[tuple[str, float, bool, EpsilonP]]:
    """(label, δ, tightened, ε_P) of every constrained loop of step 5: ``tightened`` and
    ``untightened`` at ``smpc.chance.delta``, ``tightened_eps0`` where some ε_{P,j} > 0, and
    ``delta=<δ>`` for each other δ of the sweep."""
    delta0 = float(settings.chance.delta)
    runs: list[tuple[str, float, bool, EpsilonP]] = [
        ("tightened", delta0, True, epsilon_p),
        ("untightened", delta0, False, epsilon_at(epsilon_p, delta0))]
    if np.any(setup.constraints.epsilon_rows() > 0):
        runs.append(("tightened_eps0", delta0, True, 0.0))
    runs += [(f"delta={d:g}", d, True, epsilon_p) for d in sweep_deltas(settings)
             if not np.isclose(d, delta0, rtol=1e-12, atol=0.0)]
    return runs


def _run_constrained(exp: Experiment, datasets: Mapping[str, np.ndarray],
                     settings: SMPCSettings, nu: np.ndarray, seed: int, epsilon_p: EpsilonP,
                     progress: bool) -> None:
    """Step 5: the constrained loops over the plants ``nu`` (B',)."""
    case = exp.case
    ids = np.arange(len(nu))
    delta0 = float(settings.chance.delta)
    for label, delta, tightened, eps in _constrained_runs(exp.setup, settings, epsilon_p):
        run_settings, run_eps = tightening_at(settings, delta, eps)
        setup = build_setup(case, datasets, run_settings, epsilon_p=run_eps,
                            with_constraints=True, tightened=tightened)
        if (tightened and isinstance(eps, ConformalMargin) and not exp.verification
                and eps.score == "corrected"):
            setup = _closed_loop_calibrated(exp, datasets, run_settings, setup, eps, delta, seed)
        elif tightened and isinstance(eps, ConformalMargin) and not exp.verification:
            setup.constraints = setup.constraints.with_epsilon_profile(
                eps.epsilon_profile(delta))
            setup.controller.constraints = setup.constraints
        logger.info("%s: loops with the chance constraint (%s, delta %g)", case.name, label,
                    delta)
        result = run_batch(case, setup, exp.measurement, nu, ids, seed, datasets, progress,
                           exp.processes)
        if label.startswith("delta="):
            exp.delta_sweep[delta] = result
        else:
            exp.constrained[label] = result
    for d in sweep_deltas(settings):
        if np.isclose(d, delta0, rtol=1e-12, atol=0.0):
            exp.delta_sweep[d] = exp.constrained["tightened"]


def _closed_loop_calibrated(exp: Experiment, datasets: Mapping[str, np.ndarray],
                            settings: SMPCSettings, setup: SMPCSetup, margin: ConformalMargin,
                            delta: float, seed: int) -> SMPCSetup:
    """``conformal_score: corrected``: the calibration plants' loops with ε = 0 (``setup``),
    then the set-up tightened by their ε_j
    (:func:`~pinnpce.smpc.experiments.conformal_margin.corrected_epsilon`)."""
    case = exp.case
    nu = physical_parameters(case, np.asarray(margin.xi, dtype=np.float64))  # (n,) or (n, M)
    ids = CALIBRATION_PLANT_OFFSET + np.arange(len(nu))
    logger.info("%s: closed-loop calibration of eps_P at delta %g (%d plants)", case.name,
                delta, len(nu))
    run = run_batch(case, setup, exp.measurement, nu, ids, seed, datasets,
                    processes=exp.processes)
    scores = corrected_scores(setup.constraints.rows,
                              np.stack([loop.states[:, 0] for loop in run.loops]),
                              np.stack([loop.predicted_mean for loop in run.loops]),
                              run.loops[0].update_steps, run.stacked("backoff_first"),
                              run.stacked("backoff_noise"))
    epsilon = corrected_epsilon(scores, delta)
    logger.info("%s: closed-loop eps_P at delta %g: %s", case.name, delta, epsilon)
    return build_setup(case, datasets, settings, epsilon_p=epsilon, with_constraints=True,
                       tightened=True)
