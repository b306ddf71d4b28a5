"""Frozen settings of the SMPC and of its Monte Carlo baseline, from the validated sections.

:class:`SMPCSettings` is the ``<case>.smpc`` section (nested :class:`ChanceSettings`,
:class:`MeasurementSettings`, :class:`ActuatorSweepSettings`), :class:`BaselineSettings` the
``<case>.baseline`` section. :class:`ActuatorSettings` is one actuator set of a closed loop
(the paper's uniform input by default, :data:`UNIFORM_INPUT`; the sets of the actuator
sweep otherwise).
Keys, meanings and defaults are those of ``workflow/schemas/sections/{smpc,baseline}
.schema.yaml``, the one place the defaults are written; the paper's per-case values
(horizon, update_every, input weight, bounds, chance constraint, report times) are in
``config/config.yaml``. A stage fills the section with :func:`pinnpce.config.fill_section`
and calls ``from_section``; a key missing there is refused by name (never filled from
another case).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

from pinnpce.config.settings import SectionSettings

__all__ = ["ActuatorSettings", "ActuatorSweepSettings", "ChanceSettings", "MeasurementSettings",
           "SMPCSettings", "BaselineSettings", "UNIFORM_INPUT"]


@dataclass(frozen=True)
class ActuatorSettings:
    """How the input of one closed loop enters a field state (kind uniform, fourier, bumps;
    count m; bump width, None = L/(2m))."""

    kind: str
    count: int
    width: float | None

    @property
    def label(self) -> str:
        """``m<count>``: the key of the set in ``<case>.actuators.m<count>.*`` metrics."""
        return f"m{self.count}"


#: The paper's spatially uniform input U(t) (Burgers eq. burgers, KdV eq. kdv1).
UNIFORM_INPUT = ActuatorSettings("uniform", 1, None)


@dataclass(frozen=True)
class ActuatorSweepSettings:
    """``smpc.actuators``: the actuator sets of the distributed-actuation sweep (each a
    mapping ``{kind, count}``), the bump width and the true-ξ plants of each sweep loop;
    :meth:`sets` as :class:`ActuatorSettings`."""

    sweep: tuple[Any, ...]
    width: float | None
    n_true: int

    def sets(self) -> tuple[ActuatorSettings, ...]:
        """The sweep's actuator sets (``uniform`` has count 1), in config order."""
        out = []
        for item in self.sweep:
            kind = str(item["kind"])
            count = 1 if kind == "uniform" else int(item["count"])  # filled by the schema
            out.append(ActuatorSettings(kind, count, self.width))
        return tuple(out)


@dataclass(frozen=True)
class MeasurementSettings:
    """``smpc.measurement``: sensors, noise σ_y, state estimate and online learning of ξ of the
    measured-state loop (meanings in smpc.schema.yaml)."""

    sensors: str
    positions: tuple[float, ...] | None
    interpolation: str
    noise_std: float | None
    noise_fraction: float
    estimate: str
    correction_modes: int | None
    learning: bool
    model_error_std: float | str
    grid_points: int
    min_ess: float | None


@dataclass(frozen=True)
class ChanceSettings:
    """``smpc.chance``: P[C z ≤ b] ≥ 1 − δ at every predicted step (eq. smpc_chance_tightened).

    Attributes:
        enabled: run the constrained closed loops.
        sensors: x positions of pointwise bounds of a field state (None for an amplitude).
        upper, lower: the bounds (None = that side unbounded).
        delta: risk level δ of every row; delta_sweep: δ values of the sweep (() = none).
        quantile: ``gaussian``, ``cantelli`` or ``pce`` back-off.
        epsilon_p: ε_P, a number, ``"measured"``, ``"conformal"`` or ``"budget"``.
        model_risk_fraction: f of ``conformal``: δ_model = f δ of the risk goes to the
            surrogate error, δ_ξ = (1 − f) δ to the back-off
            (:mod:`pinnpce.smpc.experiments.conformal_margin`).
        calibration_draws: n of ``conformal``: the calibration plants.
        conformal_score: ``absolute`` (the surrogate error per time), ``increment`` (its
            change over each horizon of the measured loop) or ``corrected`` (the measured
            loop's corrected residual, calibrated in closed loop) of ``conformal``.
    """

    enabled: bool
    sensors: tuple[float, ...] | None
    upper: float | None
    lower: float | None
    delta: float
    delta_sweep: tuple[float, ...]
    quantile: str
    epsilon_p: float | str
    model_risk_fraction: float
    calibration_draws: int
    conformal_score: str


@dataclass(frozen=True)
class SMPCSettings(SectionSettings):
    """The ``<case>.smpc`` section (every key of smpc.schema.yaml; meanings there)."""

    SECTION: ClassVar[str] = "smpc"

    controller: str
    qp_solver: str
    qp_backend: str
    row_screening: float | None
    horizon: int
    control_moves: int | None
    update_every: int
    n_steps: int | None
    input_weight: float
    rho: float
    input_bounds: tuple[float, float] | None
    report_times: tuple[float, ...] | None
    amplitude_scheme: str
    input_penalty: str
    state_norm: str
    plant_substeps: int
    n_true: int
    slack_penalty: float
    max_iter: int
    tol: float
    optimizer: str
    constrained_optimizer: str
    gn_max_iter: int
    gn_cg_iter: int
    gn_tol: float
    open_loop: bool
    map: str
    map_substeps: int
    map_scheme: str
    actuators: ActuatorSweepSettings
    loop_actuators: ActuatorSettings
    verification: bool
    feedback: str
    measurement: MeasurementSettings
    chance: ChanceSettings

    def with_chance(self, **changes: Any) -> SMPCSettings:
        """A copy with ``chance`` fields replaced (e.g. ``delta=0.1``, ``enabled=False``)."""
        return replace(self, chance=replace(self.chance, **changes))

    def with_measurement(self, **changes: Any) -> SMPCSettings:
        """A copy with ``measurement`` fields replaced (e.g. ``learning=False``)."""
        return replace(self, measurement=replace(self.measurement, **changes))


@dataclass(frozen=True)
class BaselineSettings(SectionSettings):
    """The ``<case>.baseline`` section (baseline.schema.yaml): Monte Carlo samples per moment
    prediction, the sample counts of the sweep, the variants (a, b, c), the timed updates,
    the chunk of the streamed cost and the FD substeps of variant (a)."""

    SECTION: ClassVar[str] = "baseline"

    mc_samples: int
    sample_counts: tuple[int, ...]
    variants: tuple[str, ...]
    timed_updates: int
    chunk: int
    fd_substeps: int
