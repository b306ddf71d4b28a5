"""The loop's feedback from ``smpc.measurement``: the sensors and the measurement model.

:func:`make_sensors` reads the plant on the fields' grid; :func:`measurement_model` gives the
:class:`~pinnpce.smpc.estimation.measurement.MeasurementModel` the closed loop measures,
estimates and learns with (:mod:`pinnpce.smpc.loops.loop`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pinnpce.pdes.base import AmplitudeMode, PDECase, uncertain_parameters
from pinnpce.smpc.estimation.measurement import (
    FullStateSensors,
    MeasurementModel,
    PointSensors,
    Sensors,
    TaylorGreenSensors,
    check_noise_std,
    default_noise_std,
    fourier_correction,
)
from pinnpce.smpc.estimation.xi_posterior import PosteriorSettings
from pinnpce.smpc.estimation.xi_posterior_nd import TensorPosteriorSettings
from pinnpce.smpc.experiments.builders import SMPCSetup
from pinnpce.smpc.experiments.settings import SMPCSettings

__all__ = ["MAX_CORRECTION_MODES", "make_sensors", "measurement_model"]

#: the offset estimate's default number of Fourier correction modes, at most
MAX_CORRECTION_MODES = 8


def make_sensors(case: PDECase, datasets: Mapping[str, np.ndarray], settings: SMPCSettings
                 ) -> Sensors:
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


def _noise_std(settings: SMPCSettings, setup: SMPCSetup, sensors: Sensors, where: str) -> float:
    """σ_y: ``noise_std``, or ``noise_fraction`` × the RMS of the reference trajectory over
    t_0..t_K as the sensors read it (NS: the reference velocity field)."""
    meas = settings.measurement
    if meas.noise_std is not None:
        return check_noise_std(meas.noise_std, f"{where}.noise_std")
    ref = setup.reference(np.arange(setup.n_steps + 1))
    if isinstance(sensors, TaylorGreenSensors):
        ref = sensors.velocity(ref[:, 0])
    return default_noise_std(ref, float(meas.noise_fraction))


def _estimate_kind(kind: str, sensors: Sensors, where: str) -> str:
    """``smpc.measurement.estimate`` resolved (``auto``: ``measured`` for the Taylor–Green
    sensors, else ``offset``) and checked against the sensors."""
    if kind == "auto":
        kind = "measured" if isinstance(sensors, TaylorGreenSensors) else "offset"
    if kind == "offset" and isinstance(sensors, TaylorGreenSensors):
        raise ValueError(f"{where}.estimate: offset needs linear sensors of a field state; "
                         "the NS amplitude is measured directly (estimate: measured or auto)")
    if kind == "measured" and isinstance(sensors, PointSensors):
        raise ValueError(f"{where}.estimate: measured needs the whole state; point sensors "
                         "give an estimate by offset (or blend is not defined either): use "
                         "estimate: offset or auto")
    return kind


def _correction(modes: int | None, sensors: Sensors, where: str) -> np.ndarray:
    """The offset estimate's correction fields (n, 2K + 1) of K Fourier modes (default
    min(:data:`MAX_CORRECTION_MODES`, (n_y − 1) // 4))."""
    if modes is None:
        modes = min(MAX_CORRECTION_MODES, (int(sensors.n_outputs) - 1) // 4)
    if 2 * int(modes) + 1 > int(sensors.n_outputs):
        raise ValueError(f"{where}.correction_modes: {modes} Fourier modes need 2K + 1 = "
                         f"{2 * int(modes) + 1} sensors, there are {sensors.n_outputs}")
    return fourier_correction(int(sensors.n_state), int(modes))


def _posterior_settings(case: PDECase, datasets: Mapping[str, np.ndarray],
                        settings: SMPCSettings, output_sigma: float, sigma_m: float,
                        where: str) -> PosteriorSettings | TensorPosteriorSettings:
    """The posterior of ξ on the fields' PCE (its node count and order) with σ of each output
    ``output_sigma`` and the model error σ_m (M > 1: :func:`_tensor_posterior_settings`)."""
    meas = settings.measurement
    if np.asarray(datasets["nodes"]).shape[1] > 1:
        return _tensor_posterior_settings(case, datasets, meas, output_sigma, sigma_m, where)
    n_nodes = int(np.asarray(datasets["nodes"]).shape[0])
    order = int(np.asarray(datasets["multi_indices"]).sum(axis=1).max())
    try:
        return PosteriorSettings(
            noise_std=output_sigma, prior=case.parameter.pce_family, n_nodes=n_nodes,
            order=order, model_error_std=float(sigma_m), grid_points=int(meas.grid_points),
            min_ess=meas.min_ess)
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None


def measurement_model(case: PDECase, datasets: Mapping[str, np.ndarray],
                      settings: SMPCSettings, setup: SMPCSetup, *,
                      model_error_std: float | None = None,
                      learning: bool | None = None) -> MeasurementModel:
    """The :class:`~pinnpce.smpc.estimation.measurement.MeasurementModel` of ``smpc.measurement``.

    σ_y: ``noise_std``, or ``noise_fraction`` × the RMS of the reference trajectory over
    t_0..t_K as the sensors read it
    (:func:`~pinnpce.smpc.estimation.measurement.default_noise_std`).
    ``model_error_std`` (σ_m): the number given (the stage passes ``measured``'s value,
    :func:`~pinnpce.smpc.experiments.model_error.measured_model_error`), else the config's
    number, else 0. ``learning`` overrides ``smpc.measurement.learning``.
    ``datasets``: the ``pce_fields`` datasets (the grid axes ``x (nx,)``[, ``y (ny,)``],
    ``nodes (N_s, 1)``, ``multi_indices (N_P, 1)``, ...).
    """
    meas = settings.measurement
    where = f"{case.name}.smpc.measurement"
    sensors = make_sensors(case, datasets, settings)
    sigma = _noise_std(settings, setup, sensors, where)
    kind = _estimate_kind(meas.estimate, sensors, where)
    correction = _correction(meas.correction_modes, sensors, where) if kind == "offset" else None
    sigma_m = model_error_std
    if sigma_m is None:
        sigma_m = 0.0 if isinstance(meas.model_error_std, str) else float(meas.model_error_std)
    output_sigma = float(sensors.output_noise_std(sigma))
    use_learning = meas.learning if learning is None else bool(learning)
    posterior = _posterior_settings(case, datasets, settings, output_sigma, sigma_m, where) \
        if use_learning else None
    return MeasurementModel(sensors=sensors, noise_std=sigma, output_noise_std=output_sigma,
                            estimate=kind, correction=correction,
                            model_error_std=float(sigma_m), posterior=posterior)


def _tensor_posterior_settings(case: PDECase, datasets: Mapping[str, np.ndarray],
                               meas: object, output_sigma: float, sigma_m: float, where: str
                               ) -> TensorPosteriorSettings:
    """M = 2: the tensor-grid posterior (:mod:`pinnpce.smpc.estimation.xi_posterior_nd`),
    N_s^{1/M} nodes per dimension, the fields' multi-indices as the model rows, G_1 = √(16 G)
    grid points per dimension (G = ``grid_points``: 256 -> 64 x 64)."""
    nodes = np.asarray(datasets["nodes"])
    indices = np.asarray(datasets["multi_indices"])
    per_dim = int(round(nodes.shape[0] ** (1.0 / nodes.shape[1])))
    try:
        return TensorPosteriorSettings(
            noise_std=output_sigma, priors=tuple(p.pce_family for p in uncertain_parameters(case)),
            n_nodes=per_dim, order=int(indices.sum(axis=1).max()), model_indices=indices,
            model_error_std=float(sigma_m), grid_points=int(np.sqrt(16 * int(meas.grid_points))),
            min_ess=meas.min_ess)
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None
