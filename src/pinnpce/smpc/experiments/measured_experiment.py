"""The measured-state experiment of one case (``smpc.feedback: measured``, the default).

:func:`run_measured_experiment` runs, from the PINN-PCE fields, with one closed loop per
plant (:func:`~pinnpce.smpc.loops.measured_loop.run_plant_loop`; plant p measured with its own
noise generator :func:`~pinnpce.smpc.estimation.measurement.plant_rng` (seed, p), the same in every
loop below, so the loops are compared on the same noise):

1. the uncontrolled plant (all inputs 0) at the B true draws and the N_s Gauss nodes;
2. the main loop (``main``): measured state, and with ``smpc.measurement.learning`` the
   online learning of ξ, without state constraints (the paper's set-up), for the B true
   plants and the N_s node plants (whose Gauss-quadrature mean gives the paper-style mean
   trajectory metrics);
3. with learning, the same loop without it (``no_learning``: prior nodes, the estimate
   correcting the prediction), for the comparison the issue asks for;
4. the best open-loop input sequence over the whole horizon on the PINN-PCE model under the
   prior (:func:`~pinnpce.smpc.loops.closed_loop.best_open_loop`) and the plant's response to it:
   the bound the actuator set achieves without feedback;
5. with a chance constraint, over the B true plants: the main loop tightened at every δ of
   ``smpc.chance.delta_sweep`` (and at ``smpc.chance.delta``), once nominal (C μ ≤ b,
   ``untightened``) and, where ε_P > 0, tightened with ε_P = 0 at ``smpc.chance.delta``
   (``tightened_eps0``).

:func:`~pinnpce.smpc.experiments.measured_metrics.measured_metrics` turns it into metrics and
:func:`~pinnpce.smpc.experiments.measured_artifact.measured_datasets` into the ``closed_loop``
artifact.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pinnpce.pdes.base import AmplitudeMode, PDECase
from pinnpce.progress import Progress
from pinnpce.smpc.control.problem import ChanceConstraints
from pinnpce.smpc.estimation.measurement import (
    FullStateSensors,
    PointSensors,
    TaylorGreenSensors,
    check_noise_std,
    default_noise_std,
    fourier_correction,
    plant_rng,
)
from pinnpce.smpc.estimation.posterior_maps import map_at_nodes
from pinnpce.smpc.estimation.xi_posterior import PosteriorSettings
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
from pinnpce.smpc.experiments.plant_batch import (
    PlantBatchViews,
    map_plants,
    reset_warm_state,
    sweep_deltas,
    true_parameter_batch,
)
from pinnpce.smpc.experiments.settings import ActuatorSettings, SMPCSettings
from pinnpce.smpc.loops.closed_loop import best_open_loop
from pinnpce.smpc.loops.measured_loop import MeasurementModel, PlantLoop, run_plant_loop
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap

__all__ = ["BatchRun", "MeasuredExperiment", "make_sensors", "measurement_model",
           "measured_model_error", "run_measured_batch", "run_measured_experiment"]

logger = logging.getLogger(__name__)

#: the offset estimate's default number of Fourier correction modes, at most
MAX_CORRECTION_MODES = 8


@dataclass
class BatchRun:
    """The loops of a batch of plants, one :class:`~pinnpce.smpc.loops.measured_loop.PlantLoop`
    each, and the chance constraints they ran with (None: none)."""

    loops: list[PlantLoop]
    constraints: ChanceConstraints | None = None

    def states(self) -> np.ndarray:
        """(K + 1, B, n) plant states."""
        return np.stack([loop.states for loop in self.loops], axis=1)

    def inputs(self) -> np.ndarray:
        """(K, B, m) applied inputs."""
        return np.stack([loop.inputs for loop in self.loops], axis=1)

    def stacked(self, name: str) -> np.ndarray:
        """A per-update attribute of every loop, stacked: (B, U, ...)."""
        return np.stack([np.asarray(getattr(loop, name)) for loop in self.loops])

    def statuses(self) -> list[str]:
        return [status for loop in self.loops for status in loop.statuses]

    def n_fallback(self) -> int:
        """Updates whose solve failed (status ``"fallback"``), over every plant."""
        return sum(status == "fallback" for status in self.statuses())

    def n_softened(self) -> int:
        """Updates whose plan is the soft (exact-penalty) QP's because the chance rows could
        not be met (status ``"softened"``, :mod:`pinnpce.smpc.control.active_set_qp`), every
        plant."""
        return sum(status == "softened" for status in self.statuses())


@dataclass
class MeasuredExperiment(PlantBatchViews):
    """Everything :func:`run_measured_experiment` computed (module docstring)."""

    case: PDECase
    setup: SMPCSetup
    weights: np.ndarray
    xi_true: np.ndarray
    measurement: MeasurementModel
    main: BatchRun
    uncontrolled_states: np.ndarray
    no_learning: BatchRun | None = None
    open_loop_inputs: np.ndarray | None = None
    open_loop_states: np.ndarray | None = None
    constrained: dict[str, BatchRun] = field(default_factory=dict)
    delta_sweep: dict[float, BatchRun] = field(default_factory=dict)
    space: dict[str, np.ndarray] = field(default_factory=dict)
    xi_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def learning(self) -> bool:
        return self.measurement.learning

    @property
    def xi_batch(self) -> np.ndarray:
        """(B + N_s,) ξ of every plant of the main loop: the true draws, then the nodes."""
        return np.concatenate([self.xi_true, self.xi_nodes])


def make_sensors(case: PDECase, datasets: Mapping[str, np.ndarray], settings: SMPCSettings
                 ) -> Any:
    """The sensors of ``smpc.measurement`` on the fields' grid.

    NS (:class:`~pinnpce.pdes.base.AmplitudeMode`): the velocity field on the (x, y) grid,
    projected on the Taylor–Green mode (``full`` only); Burgers/KdV: ``full`` the state at
    every x, ``points`` point sensors at ``positions``. Raises ValueError naming the key.
    ``datasets``: the ``pce_fields`` datasets; read: the grid axes ``x (nx,)``[, ``y (ny,)``].
    """
    meas = settings.measurement
    where = f"{case.name}.smpc.measurement"
    if isinstance(case, AmplitudeMode):
        if meas.sensors != "full":
            raise ValueError(f"{where}.sensors: the {case.name} state is a mode amplitude, "
                             "measured from the whole velocity field: use sensors: full")
        return TaylorGreenSensors(np.asarray(datasets["x"]), np.asarray(datasets["y"]))
    x = np.asarray(datasets["x"], dtype=np.float64)
    if meas.sensors == "full":
        return FullStateSensors(x.size)
    if meas.sensors == "points":
        if not meas.positions:
            raise ValueError(f"{where}.positions: sensors: points needs the x positions, "
                             "e.g. positions: [0.5, 1.5, 2.5, 3.5]")
        try:
            return PointSensors(x, float(case.lengths[0]), np.asarray(meas.positions),
                                meas.interpolation)
        except ValueError as err:
            raise ValueError(f"{where}.{err}") from None
    raise ValueError(f"{where}.sensors: unknown sensors {meas.sensors!r}; use full or points")


def _reference_outputs(case: PDECase, setup: SMPCSetup, sensors: Any) -> np.ndarray:
    """The reference trajectory over t_0..t_K as the sensors read it (NS: the velocity)."""
    ref = setup.reference(np.arange(setup.n_steps + 1))
    if isinstance(sensors, TaylorGreenSensors):
        return sensors.velocity(ref[:, 0])
    return ref


def measured_model_error(case: PDECase, setup: SMPCSetup, sensors: Any,
                         reference_states: np.ndarray, datasets: Mapping[str, np.ndarray]
                         ) -> float:
    """σ_m of ``model_error_std: measured``: max over nodes, times and outputs of the error.

    max_{j, k, o} |h(z_PINN^(j)(t_k) − z_ref^(j)(t_k))_o| with z_PINN the surrogate's
    zero-input node states (:func:`~pinnpce.smpc.experiments.builders.surrogate_model_map`:
    the model of the likelihood; the fields' grid, every time it covers), z_ref the reference
    solver's node states ``reference_states (N_s, nt, n)`` and h the sensors (NS: the
    amplitude). For the Galilean shift map with point sensors also over every circular
    translation of the error field (its prediction is a translate of the uncontrolled
    field, as for ε_P). ``datasets``: the ``pce_fields`` datasets (``nodes (N_s, 1)``,
    ``node_fields (N_s, n_comp, nt, *space)``, ...; :func:`surrogate_model_map`).
    """
    step_map = surrogate_model_map(case, datasets, setup)
    step_map.reset()
    nt = reference_states.shape[1]
    available = step_map.steps_available()
    n_ahead = nt - 1 if available is None else min(int(available), nt - 1)
    rollout = [step_map.current()[None]]
    if n_ahead > 0:
        rollout.append(step_map.predict(np.zeros((n_ahead, step_map.n_inputs))))
    step_map.reset()
    predicted = np.concatenate(rollout).transpose(1, 0, 2)                 # (N_s, nt', n)
    diff = predicted - reference_states[:, : predicted.shape[1]]
    if not np.all(np.isfinite(diff)):
        raise ValueError("model_error_std: measured: the node states hold NaN or inf")
    if isinstance(sensors, PointSensors):
        shifts = range(diff.shape[-1]) if isinstance(step_map, GalileanShiftMap) else range(1)
        return float(max(np.max(np.abs(sensors.observe(np.roll(diff, r, axis=-1))))
                         for r in shifts))
    return float(np.max(np.abs(diff)))


def measurement_model(case: PDECase, datasets: Mapping[str, np.ndarray],
                      settings: SMPCSettings, setup: SMPCSetup, *,
                      model_error_std: float | None = None,
                      learning: bool | None = None) -> MeasurementModel:
    """The :class:`~pinnpce.smpc.loops.measured_loop.MeasurementModel` of ``smpc.measurement``.

    σ_y: ``noise_std``, or ``noise_fraction`` × the RMS of the reference trajectory over
    t_0..t_K as the sensors read it (:func:`~pinnpce.smpc.estimation.measurement.default_noise_std`;
    NS the reference velocity field). ``model_error_std`` (σ_m): the number given (the
    stage passes ``measured``'s value, :func:`measured_model_error`), else the config's
    number, else 0. ``learning`` overrides ``smpc.measurement.learning``.
    ``datasets``: the ``pce_fields`` datasets (the grid axes ``x (nx,)``[, ``y (ny,)``],
    ``nodes (N_s, 1)``, ``multi_indices (N_P, 1)``, ...).
    """
    meas = settings.measurement
    where = f"{case.name}.smpc.measurement"
    sensors = make_sensors(case, datasets, settings)
    if meas.noise_std is not None:
        sigma = check_noise_std(meas.noise_std, f"{where}.noise_std")
    else:
        sigma = default_noise_std(_reference_outputs(case, setup, sensors),
                                  float(meas.noise_fraction))
    kind = meas.estimate
    if kind == "auto":
        kind = "measured" if isinstance(sensors, TaylorGreenSensors) else "offset"
    if kind == "offset" and isinstance(sensors, TaylorGreenSensors):
        raise ValueError(f"{where}.estimate: offset needs linear sensors of a field state; "
                         "the NS amplitude is measured directly (estimate: measured or auto)")
    if kind == "measured" and isinstance(sensors, PointSensors):
        raise ValueError(f"{where}.estimate: measured needs the whole state; point sensors "
                         "give an estimate by offset (or blend is not defined either): use "
                         "estimate: offset or auto")
    correction = None
    if kind == "offset":
        modes = meas.correction_modes
        if modes is None:
            modes = min(MAX_CORRECTION_MODES, (int(sensors.n_outputs) - 1) // 4)
        if 2 * int(modes) + 1 > int(sensors.n_outputs):
            raise ValueError(f"{where}.correction_modes: {modes} Fourier modes need 2K + 1 = "
                             f"{2 * int(modes) + 1} sensors, there are {sensors.n_outputs}")
        correction = fourier_correction(int(sensors.n_state), int(modes))
    sigma_m = model_error_std
    if sigma_m is None:
        sigma_m = float(meas.model_error_std) if not isinstance(meas.model_error_std, str) \
            else 0.0
    output_sigma = float(sensors.output_noise_std(sigma))
    use_learning = meas.learning if learning is None else bool(learning)
    posterior = None
    if use_learning:
        n_nodes = int(np.asarray(datasets["nodes"]).shape[0])
        order = int(np.asarray(datasets["multi_indices"]).sum(axis=1).max())
        try:
            posterior = PosteriorSettings(
                noise_std=output_sigma, prior=case.parameter.pce_family, n_nodes=n_nodes,
                order=order, model_error_std=float(sigma_m), grid_points=int(meas.grid_points),
                min_ess=meas.min_ess)
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from None
    return MeasurementModel(sensors=sensors, noise_std=sigma, output_noise_std=output_sigma,
                            estimate=kind, correction=correction,
                            model_error_std=float(sigma_m), posterior=posterior)


def run_measured_batch(case: PDECase, setup: SMPCSetup, measurement: MeasurementModel,
                       nu: np.ndarray, plant_ids: np.ndarray, seed: int,
                       datasets: Mapping[str, np.ndarray], progress: bool = False,
                       processes: int = 1, chunk: int | None = None) -> BatchRun:
    """One measured loop per plant ν_p (B,), plant p drawing noise from plant_rng(seed, id_p);
    a tqdm bar over the plants with ``progress`` on a terminal, ETA lines in the stage log.
    ``processes`` > 1 splits the plants over worker processes in chunks of ``chunk``
    (:func:`~pinnpce.smpc.experiments.plant_batch.map_plants`; the same loops bitwise, without
    ``final_posterior``, which does not pickle).

    ``nu``: ``(B,)`` the plants' parameters; ``plant_ids``: ``(B,)`` their integer ids;
    ``datasets``: the ``pce_fields`` datasets (``node_fields (N_s, n_comp, nt, *space)``, ...).
    """
    at_nodes = None
    if measurement.learning:
        at_nodes = map_at_nodes(case, setup.predictor.map, setup.predictor.moments,
                                node_states(case, datasets),
                                amplitude_scheme=setup.settings.amplitude_scheme,
                                likelihood_map=surrogate_model_map(case, datasets, setup))
    values = np.asarray(nu, dtype=np.float64)
    ids = np.asarray(plant_ids)
    if values.shape != ids.shape:
        raise ValueError(f"plant_ids: one id per plant, got {ids.shape} for nu {values.shape}")

    def run_one(p: int) -> PlantLoop:
        # every plant starts without the warm state the plants before it left
        reset_warm_state(setup.controller)
        plant = setup.make_plant(values[p: p + 1])
        loop = run_plant_loop(setup, plant, measurement, plant_rng(seed, int(ids[p])), at_nodes)
        # a worker sends its loops back pickled; the posterior's family holds closures
        return loop if int(processes) <= 1 else replace(loop, final_posterior=None)

    bar = Progress(max(len(nu), 1), f"{case.name}: measured loops", "plant",
                   terminal=None if progress else False)
    loops = map_plants(run_one, values.size, processes, chunk, bar.update)
    bar.close()
    return BatchRun(loops, setup.constraints)


def run_measured_experiment(
    case: PDECase,
    datasets: Mapping[str, np.ndarray],
    settings: SMPCSettings,
    *,
    seed: int,
    epsilon_p: float | np.ndarray | ConformalMargin | None = None,
    model_error_std: float | None = None,
    actuators: ActuatorSettings | None = None,
    constrained: bool = True,
    compare_no_learning: bool = True,
    progress: bool = False,
    processes: int = 1,
) -> MeasuredExperiment:
    """Run the measured-state experiment of one case (module docstring).

    Args:
        case, datasets, settings: as :func:`~pinnpce.smpc.experiments.experiment.run_experiment`
            (``datasets``: ``node_fields (N_s, n_comp, nt, *space)``, ``nodes (N_s, 1)``, ...).
        seed: the true draws (:func:`~pinnpce.smpc.experiments.plant_batch.true_parameter_batch`)
            and the noise of every plant.
        epsilon_p: ε_P of the tightening (a number ``()`` or one per row ``(q,)``), or a
            :class:`~pinnpce.smpc.experiments.conformal_margin.ConformalMargin`: then every
            loop tightened at δ uses the back-off at δ_ξ and the conformal ε_P of δ_model
            (:func:`~pinnpce.smpc.experiments.conformal_margin.tightening_at`; the loop with
            ε_P = 0 the whole δ).
        model_error_std: σ_m of the likelihood (:func:`measurement_model`).
        actuators: the actuator set, in place of ``settings.loop_actuators`` (the paper's
            uniform input unless the config names a set; the actuator sweep passes each set).
        constrained: run the chance-constrained loops (step 5) where a constraint is set.
        compare_no_learning: with learning, also run step 3.
        processes: worker processes per batch of loops (the stage's ``--threads``; 1: in
            this process), :func:`run_measured_batch`.
    """
    if actuators is not None:
        settings = replace(SMPCSettings.from_section(settings, f"{case.name}.smpc"),
                           loop_actuators=actuators)
    settings = SMPCSettings.from_section(settings, f"{case.name}.smpc")
    setup = build_setup(case, datasets, settings,
                        epsilon_p=epsilon_at(epsilon_p, settings.chance.delta))
    settings = setup.settings
    xi_true, nu_true = true_parameter_batch(case, int(settings.n_true), seed)
    xi_nodes = np.asarray(datasets["nodes"], dtype=np.float64)[:, 0]
    nu_nodes = case.parameter.from_standard(xi_nodes)
    batch = np.concatenate([nu_true, nu_nodes])
    ids = np.arange(batch.size)
    weights = np.asarray(datasets["weights"], dtype=np.float64)
    plant = setup.make_plant(batch)
    uncontrolled = np.concatenate(
        [plant.states()[None], plant.advance(np.zeros((setup.n_steps, plant.n_inputs)))])
    measurement = measurement_model(case, datasets, settings, setup,
                                    model_error_std=model_error_std)
    logger.info("%s: measured-state loops (%d plants, learning %s), sigma_y %.3g, sigma_m %.3g",
                case.name, batch.size, measurement.learning, measurement.noise_std,
                measurement.model_error_std)
    main = run_measured_batch(case, setup, measurement, batch, ids, seed, datasets, progress,
                              processes)
    exp = MeasuredExperiment(case, setup, weights, xi_true, measurement, main, uncontrolled,
                             xi_nodes=xi_nodes)
    exp.space = {name: np.asarray(datasets[name], dtype=np.float64)
                 for name in case.space_names if name in datasets}
    if measurement.learning and compare_no_learning:
        plain = measurement_model(case, datasets, settings, setup,
                                  model_error_std=measurement.model_error_std, learning=False)
        logger.info("%s: the same loops without learning", case.name)
        exp.no_learning = run_measured_batch(case, setup, plain, batch, ids, seed, datasets,
                                             progress, processes)
    if settings.open_loop:
        exp.open_loop_inputs = best_open_loop(setup.controller, setup.reference, setup.n_steps,
                                              warm=np.mean(main.inputs()[:, settings.n_true:],
                                                           axis=1))
        plant = setup.make_plant(batch)
        exp.open_loop_states = np.concatenate([plant.states()[None],
                                               plant.advance(exp.open_loop_inputs)])
    if constrained and setup.constraints is not None:
        _run_constrained(exp, case, datasets, settings, nu_true, seed, epsilon_p, progress,
                         processes)
    return exp


def _run_constrained(exp: MeasuredExperiment, case: PDECase, datasets: Mapping[str, np.ndarray],
                     settings: SMPCSettings, nu_true: np.ndarray, seed: int,
                     epsilon_p: float | np.ndarray | ConformalMargin | None,
                     progress: bool, processes: int = 1) -> None:
    """Step 5 of the module docstring: the constrained loops over the B true plants."""
    ids = np.arange(nu_true.size)
    delta0 = float(settings.chance.delta)
    deltas = sweep_deltas(settings)
    runs: list[tuple[str, float, bool, Any]] = [
        ("tightened", delta0, True, epsilon_p),
        ("untightened", delta0, False, epsilon_at(epsilon_p, delta0))]
    if np.any(exp.setup.constraints.epsilon_rows() > 0):
        runs.append(("tightened_eps0", delta0, True, 0.0))
    runs += [(f"delta={d:g}", d, True, epsilon_p) for d in deltas
             if not np.isclose(d, delta0, rtol=1e-12, atol=0.0)]
    for label, delta, tightened, eps in runs:
        run_settings, run_eps = tightening_at(settings, delta, eps)
        setup = build_setup(case, datasets, run_settings, epsilon_p=run_eps,
                            with_constraints=True, tightened=tightened)
        if tightened and isinstance(eps, ConformalMargin) and eps.score == "corrected":
            setup = _closed_loop_calibrated(exp, case, datasets, run_settings, setup, eps,
                                            delta, seed, processes)
        elif tightened and isinstance(eps, ConformalMargin):
            setup.constraints = setup.constraints.with_epsilon_profile(
                eps.epsilon_profile(delta))
            setup.controller.constraints = setup.constraints
        logger.info("%s: measured loops with the chance constraint (%s, delta %g)", case.name,
                    label, delta)
        result = run_measured_batch(case, setup, exp.measurement, nu_true, ids, seed, datasets,
                                    progress, processes)
        if label.startswith("delta="):
            exp.delta_sweep[delta] = result
        else:
            exp.constrained[label] = result
    for d in deltas:
        if np.isclose(d, delta0, rtol=1e-12, atol=0.0):
            exp.delta_sweep[d] = exp.constrained["tightened"]


def _closed_loop_calibrated(exp: MeasuredExperiment, case: PDECase,
                            datasets: Mapping[str, np.ndarray], settings: SMPCSettings,
                            setup: SMPCSetup, margin: ConformalMargin, delta: float, seed: int,
                            processes: int) -> SMPCSetup:
    """``conformal_score: corrected``: the calibration plants' loops with ε = 0 (``setup``),
    then the set-up tightened by their ε_j
    (:func:`~pinnpce.smpc.experiments.conformal_margin.corrected_epsilon`)."""
    nu = case.parameter.from_standard(np.asarray(margin.xi, dtype=np.float64))
    ids = CALIBRATION_PLANT_OFFSET + np.arange(nu.size)
    logger.info("%s: closed-loop calibration of eps_P at delta %g (%d plants)", case.name,
                delta, nu.size)
    run = run_measured_batch(case, setup, exp.measurement, nu, ids, seed, datasets,
                             processes=processes)
    scores = corrected_scores(setup.constraints.rows,
                              np.stack([loop.states for loop in run.loops]),
                              np.stack([loop.predicted_mean for loop in run.loops]),
                              run.loops[0].update_steps, run.stacked("backoff_first"),
                              run.stacked("backoff_noise"))
    epsilon = corrected_epsilon(scores, delta)
    logger.info("%s: closed-loop eps_P at delta %g: %s", case.name, delta, epsilon)
    return build_setup(case, datasets, settings, epsilon_p=epsilon, with_constraints=True,
                       tightened=True)
