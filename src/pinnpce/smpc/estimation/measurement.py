"""Measurement models of the closed loop: sensors, seeded Gaussian noise, state estimates.

Issue 12 item 1: the plant is read at every update. A sensor model maps the plant
state to outputs y = h(z) + e, e ~ N(0, σ_y² I):

* :class:`FullStateSensors` — the whole state on the output grid, y = z (n_y = n);
* :class:`PointSensors` — point sensors at positions x_s of the periodic 1D domain,
  y_s = (1 − θ) z_i + θ z_{i+1} (``interpolation="linear"``, x_s = x_i + θ h between the
  grid points, the default) or y_s = z_i at the nearest grid point
  (``interpolation="nearest"``); linear, y = H z with H (m, n);
* :class:`TaylorGreenSensors` — Navier–Stokes: the velocity field (u, v) = A φ on the
  (nx, ny) grid is measured with noise on every component and the amplitude is its
  least-squares projection on the Taylor–Green mode
  (:func:`~pinnpce.pdes.navier_stokes.taylor_green_mode_amplitude`), Â = A + ⟨e, φ⟩/⟨φ, φ⟩,
  whose noise has std σ_y / ‖φ‖ (‖φ‖² = Σ_grid φ_u² + φ_v²).

Noise: σ_y defaults to 1 % of the reference trajectory's RMS (:func:`default_noise_std`);
each plant p of a batch draws from its own generator :func:`plant_rng` (seed, p)
(``SeedSequence(seed, spawn_key=(p,))``), so plant p's noise does not depend on how many
plants run or in which order.

State estimates (:func:`estimate_state`), from the measurement and the surrogate's
prediction under the current posterior of ξ (mean m, variance v per output):

* ``"measured"`` (full state, Taylor–Green amplitude): ẑ = y. Unbiased whatever the
  surrogate's error (it removes a PINN bias completely), noise σ_y per value.
* ``"blend"``: per value the Gaussian (scalar Kalman) update of the prediction by the
  measurement, ẑ = m + K (y − m), K = v / (v + σ_y²), Var ẑ = K σ_y². Lower noise
  where the surrogate is sharper than the sensor; give v the surrogate's model error
  (e.g. + ε_P²), or a biased surrogate pulls the estimate towards its bias.
* ``"offset"`` (point or full-state sensors, y = H z): ẑ = m + B θ,
  θ = argmin ‖H (m + B θ) − y‖²: the
  surrogate's state at the posterior (its predictive mean) corrected by a smooth
  field B θ fitted to the sensor residuals; B defaults to the constant (the measured
  mean offset: a uniform input and a spatially uniform bias move exactly this), or
  :func:`fourier_correction` for the first K periodic modes (2K + 1 <= m sensors).
  Exact when the true state is m + B θ; between sensors it trusts the surrogate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pinnpce.pdes.navier_stokes import taylor_green_mode_amplitude
from pinnpce.smpc.array_checks import real_array
from pinnpce.smpc.estimation.xi_posterior import PosteriorSettings

__all__ = [
    "ESTIMATE_KINDS",
    "MeasurementModel",
    "Sensors",
    "FullStateSensors",
    "PointSensors",
    "TaylorGreenSensors",
    "check_noise_std",
    "default_noise_std",
    "estimate_state",
    "fourier_correction",
    "plant_rng",
]

ESTIMATE_KINDS = ("measured", "blend", "offset")
INTERPOLATIONS = ("linear", "nearest")


def _brief(value: object) -> str:
    """A one-line repr of ``value`` for an error message (at most 80 characters)."""
    text = " ".join((np.array2string(value, threshold=8) if isinstance(value, np.ndarray)
                     else repr(value)).split())
    return text if len(text) <= 80 else text[:77] + "..."


def _finite(value: object, argument: str, expected: str) -> np.ndarray:
    array = real_array(value, argument, expected)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{argument}: {int(np.size(array) - np.count_nonzero(np.isfinite(array)))}"
                         f" non-finite value(s) (NaN/inf) in the {expected} array")
    return array


def _state(state: object, n_state: int, argument: str = "state") -> np.ndarray:
    """A state ``(..., n)`` whose last axis is the ``n_state`` values (NaN passes: a diverged
    plant gives a NaN measurement, which the loop skips)."""
    z = real_array(state, argument, f"(..., n={n_state})")
    if z.ndim == 0 or z.shape[-1] != n_state:
        raise ValueError(f"{argument}: expected shape (..., n={n_state}); got {z.shape}")
    return z


def _generator(rng: object) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: expected a numpy.random.Generator (e.g. plant_rng(seed, p)); "
                         f"got {type(rng).__name__}")
    return rng


def check_noise_std(noise_std: object, argument: str = "noise_std") -> float:
    """σ_y as a float; ValueError naming ``argument`` unless finite and > 0."""
    try:
        if isinstance(noise_std, bool | str | bytes):
            raise TypeError
        value = float(noise_std)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{argument}: the measurement noise σ_y must be a number; "
                         f"got {_brief(noise_std)}") from None
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{argument}: the measurement noise σ_y must be finite and > 0; "
                         f"got {_brief(noise_std)}")
    return value


def default_noise_std(reference: np.ndarray, fraction: float = 0.01) -> float:
    """σ_y = ``fraction`` × RMS of ``reference`` (any shape: the reference trajectory, all entries).

    For Navier–Stokes pass the reference *velocity* field (``TaylorGreenSensors.velocity``
    of the reference amplitude), the quantity the sensors read.

    Raises:
        ValueError: ``reference`` not real numbers, its RMS not finite and > 0, or
            ``fraction`` not finite and > 0.
    """
    check_noise_std(fraction, "fraction")
    ref = real_array(reference, "reference", "(*any)")
    rms = float(np.sqrt(np.mean(ref * ref))) if ref.size else 0.0
    if not np.isfinite(rms) or rms <= 0:
        raise ValueError(
            f"reference: the default σ_y is {fraction:g} × the reference's RMS, which is "
            f"{rms!r}; give noise_std explicitly"
        )
    return fraction * rms


def plant_rng(seed: int, plant: int) -> np.random.Generator:
    """The measurement-noise generator of plant ``plant`` of a batch seeded ``seed``."""
    for name, value in (("seed", seed), ("plant", plant)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise ValueError(f"{name}: expected an int >= 0; got {_brief(value)}")
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(plant),)))


def _noisy(values: np.ndarray, noise_std: float, rng: np.random.Generator) -> np.ndarray:
    return values + check_noise_std(noise_std) * rng.standard_normal(values.shape)


class _LinearSensors:
    """y = h(z) + e with h linear (``observe``) and the noise e on every output."""

    def observe(self, state: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def output_noise_std(self, noise_std: float) -> float:
        """Std of the noise on each output: σ_y."""
        return check_noise_std(noise_std)

    def measure(self, state: np.ndarray, noise_std: float, rng: np.random.Generator
                ) -> np.ndarray:
        """y = h(z) + e, ``state (n,)`` -> ``(n_y,)``."""
        check_noise_std(noise_std)
        return _noisy(self.observe(state), noise_std, _generator(rng))


@dataclass(frozen=True)
class FullStateSensors(_LinearSensors):
    """The whole state ``(n,)`` on the output grid: y = z."""

    n_state: int

    def __post_init__(self) -> None:
        n = self.n_state
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"n_state: expected the number of state values, an int >= 1; "
                             f"got {_brief(n)}")
        object.__setattr__(self, "n_state", int(n))

    @property
    def n_outputs(self) -> int:
        return int(self.n_state)

    def observe(self, state: np.ndarray) -> np.ndarray:
        """Noise-free outputs of ``state (..., n)`` -> ``(..., n)``."""
        return _state(state, self.n_state)

    def output_coefficients(self, coefficients: np.ndarray) -> np.ndarray:
        """PCE coefficients of the outputs from those of the state, ``(N_P, n)`` -> ``(N_P, n)``."""
        return _state(coefficients, self.n_state, "coefficients")

    @property
    def matrix(self) -> np.ndarray:
        """H = I (n, n): y = H z."""
        return np.eye(int(self.n_state))


@dataclass(frozen=True)
class PointSensors(_LinearSensors):
    """Point sensors on a uniform periodic grid (module docstring for the interpolation).

    Args:
        grid: ``(n,)`` x_i = x_0 + i L/n, ascending.
        length: period L of the domain [x_0, x_0 + L).
        positions: ``(m,)`` sensor positions in [x_0, x_0 + L] (x_0 + L is x_0).
        interpolation: ``"linear"`` (default) or ``"nearest"``.
    """

    grid: np.ndarray
    length: float
    positions: np.ndarray
    interpolation: str = "linear"
    matrix: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        grid = real_array(self.grid, "grid", "(n,)")
        if grid.ndim != 1 or grid.size < 2 or not np.all(np.isfinite(grid)):
            raise ValueError(f"grid: expected a finite (n >= 2,) grid; got shape {grid.shape}")
        length_array = real_array(self.length, "length", "()")
        if length_array.ndim != 0 or not np.isfinite(length_array):
            raise ValueError(f"length: expected the period L, one finite number > 0; got "
                             f"{_brief(self.length)}")
        length = float(length_array)
        spacing = length / grid.size
        if not length > 0 or not np.allclose(np.diff(grid), spacing, rtol=1e-9, atol=0.0):
            raise ValueError(
                f"grid/length: PointSensors needs the uniform periodic grid x_i = x_0 + i L/n "
                f"(spacing {spacing:g} for L={length:g}, n={grid.size})"
            )
        if not isinstance(self.interpolation, str) or self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation: unknown {_brief(self.interpolation)}; choose one of "
                             f"{', '.join(INTERPOLATIONS)}")
        x = np.atleast_1d(real_array(self.positions, "positions", "(m,)"))
        lo, hi = grid[0], grid[0] + length
        outside = ~np.isfinite(x) | (x < lo) | (x > hi)
        if x.ndim != 1 or x.size == 0 or np.any(outside):
            bad = x[outside] if x.ndim == 1 and x.size else x
            raise ValueError(
                f"positions: sensor position(s) {np.asarray(bad).tolist()} lie outside the "
                f"domain [{lo:g}, {hi:g}]; give positions inside it"
            )
        offset = (x - lo) / spacing
        if self.interpolation == "nearest":
            index = np.rint(offset).astype(np.int64) % grid.size
            weights = np.zeros((x.size, grid.size))
            weights[np.arange(x.size), index] = 1.0
        else:
            left = np.floor(offset).astype(np.int64)
            theta = offset - left
            weights = np.zeros((x.size, grid.size))
            np.add.at(weights, (np.arange(x.size), left % grid.size), 1.0 - theta)
            np.add.at(weights, (np.arange(x.size), (left + 1) % grid.size), theta)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "positions", x)
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "matrix", weights)

    @property
    def n_state(self) -> int:
        return int(self.grid.size)

    @property
    def n_outputs(self) -> int:
        return int(self.positions.size)

    def observe(self, state: np.ndarray) -> np.ndarray:
        """H z for ``state (..., n)`` -> ``(..., m)``."""
        return _state(state, self.n_state) @ self.matrix.T

    def output_coefficients(self, coefficients: np.ndarray) -> np.ndarray:
        """``(N_P, n)`` state coefficients -> ``(N_P, m)`` output coefficients (H is linear)."""
        return self.observe(coefficients)


@dataclass(frozen=True)
class TaylorGreenSensors:
    """Velocity-field sensors of the Taylor–Green vortex; the output is the mode amplitude.

    Args:
        x, y: ``(nx,)``, ``(ny,)`` the periodic output grid.
    """

    x: np.ndarray
    y: np.ndarray
    mode: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        x = real_array(self.x, "x", "(nx,)")
        y = real_array(self.y, "y", "(ny,)")
        if x.ndim != 1 or y.ndim != 1 or x.size < 2 or y.size < 2:
            raise ValueError(f"x, y: expected two 1D grids; got {x.shape}, {y.shape}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError("x, y: the output grids hold NaN or inf; pass finite grids")
        xx, yy = np.meshgrid(x, y, indexing="ij")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "mode", np.stack([-np.sin(yy) * np.cos(xx),
                                                   np.sin(xx) * np.cos(yy)]))

    n_state = 1
    n_outputs = 1

    def velocity(self, amplitude: np.ndarray) -> np.ndarray:
        """(u, v) = A φ for ``amplitude (...)`` -> ``(..., 2, nx, ny)``."""
        a = np.asarray(amplitude, dtype=np.float64)
        return a[..., None, None, None] * self.mode

    def amplitude_of(self, velocity: np.ndarray) -> np.ndarray:
        """Least-squares amplitude of ``velocity (..., 2, nx, ny)`` -> ``(...)``."""
        v = np.asarray(velocity, dtype=np.float64)
        return taylor_green_mode_amplitude(v[..., None, :, :], self.x, self.y)[..., 0]

    def observe(self, state: np.ndarray) -> np.ndarray:
        """The state of the amplitude map is the amplitude: ``(..., 1)`` -> ``(..., 1)``."""
        return np.asarray(state, dtype=np.float64)

    def output_coefficients(self, coefficients: np.ndarray) -> np.ndarray:
        """The output is the amplitude: ``(N_P, 1)`` coefficients -> ``(N_P, 1)``."""
        return np.asarray(coefficients, dtype=np.float64)

    def output_noise_std(self, noise_std: float) -> float:
        """σ_y / ‖φ‖: the std of the projected amplitude's noise."""
        return check_noise_std(noise_std) / float(np.sqrt(np.sum(self.mode**2)))

    def measure(self, state: np.ndarray, noise_std: float, rng: np.random.Generator
                ) -> np.ndarray:
        """Â from (u, v) = A φ + e on the grid, ``state (1,)`` (the amplitude) -> ``(1,)``."""
        a = real_array(state, "state", "(1,)")
        if a.size != 1:
            raise ValueError(f"state: the Taylor–Green state is the amplitude, shape (1,); got "
                             f"{a.shape}")
        check_noise_std(noise_std)
        return self.amplitude_of(_noisy(self.velocity(a.reshape(1)), noise_std, _generator(rng)))


def fourier_correction(n: int, modes: int) -> np.ndarray:
    """``(n, 2K + 1)`` columns 1, cos(2πk i/n), sin(2πk i/n), k = 1..K, on the n grid indices."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n: expected the number of grid points, an int >= 1; got {_brief(n)}")
    if isinstance(modes, bool) or not isinstance(modes, int | np.integer) or modes < 0:
        raise ValueError(f"modes: expected an int >= 0; got {_brief(modes)}")
    phase = 2.0 * np.pi * np.arange(n)[:, None] * np.arange(1, modes + 1)[None] / n
    return np.concatenate([np.ones((n, 1)), np.cos(phase), np.sin(phase)], axis=1)


def estimate_state(
    kind: str,
    measurement: np.ndarray,
    prediction_mean: np.ndarray,
    *,
    noise_std: float,
    prediction_var: np.ndarray | None = None,
    sensors: PointSensors | FullStateSensors | None = None,
    correction: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A state estimate from a measurement and the surrogate's prediction (module docstring).

    Args:
        kind: ``"measured"``, ``"blend"`` or ``"offset"``.
        measurement: ``(n_y,)`` y (finite; a NaN measurement is the caller's to skip).
        prediction_mean: ``(n,)`` m, the surrogate's predicted state (posterior mean).
        noise_std: σ_y of each measured value (``sensors.output_noise_std``).
        prediction_var: ``(n,)`` v (``"blend"``): predictive variance, + model error².
        sensors: the linear sensors y = H z (``"offset"``: :class:`PointSensors` or
            :class:`FullStateSensors`).
        correction: ``(n, r)`` B (``"offset"``), default the constant column.

    Returns:
        ``estimate (n,)`` and ``variance (n,)`` per value: σ_y² (``measured``), K σ_y²
        (``blend``), and for ``offset`` the variance of the fitted correction,
        σ_y² diag(B (DᵀD)⁻¹ Bᵀ) with D = H B (the surrogate's own error not included).
    """
    if not isinstance(kind, str) or kind not in ESTIMATE_KINDS:
        raise ValueError(f"smpc.measurement.estimate: unknown estimate {_brief(kind)}; choose one "
                         f"of {', '.join(ESTIMATE_KINDS)}")
    sigma = check_noise_std(noise_std)
    y = real_array(measurement, "measurement", "(n_y,)")
    m = _finite(prediction_mean, "prediction_mean", "(n,)")
    if not np.all(np.isfinite(y)):
        raise ValueError("measurement: non-finite values; skip this update and keep the "
                         "previous estimate")
    if y.ndim != 1 or m.ndim != 1:
        raise ValueError(f"measurement, prediction_mean: expected vectors (n_y,), (n,); got "
                         f"shapes {y.shape}, {m.shape}")
    if kind == "measured":
        if y.shape != m.shape:
            raise ValueError(f"measurement: expected the state's shape {m.shape} for "
                             f"'measured'; got {y.shape}")
        return y.copy(), np.full(y.shape, sigma**2)
    if kind == "blend":
        return _blend_estimate(y, m, sigma, prediction_var)
    return _offset_estimate(y, m, sigma, sensors, correction)


def _blend_estimate(y: np.ndarray, m: np.ndarray, sigma: float,
                    prediction_var: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``"blend"``: ẑ = m + K (y − m), K = v / (v + σ_y²), Var ẑ = K σ_y² per value, from the
    measurement y (n,), the prediction m (n,) and its variance v (n,)."""
    if prediction_var is None:
        raise ValueError("prediction_var: 'blend' needs the prediction's variance")
    v = real_array(prediction_var, "prediction_var", "(n,)")
    if y.shape != m.shape or v.shape != m.shape or np.any(v < 0) or np.any(np.isnan(v)):
        raise ValueError(f"prediction_var: expected non-negative {m.shape}, matching the "
                         f"measurement {y.shape}; got {v.shape}")
    finite_v = np.where(np.isinf(v), 0.0, v)
    gain = np.where(np.isinf(v), 1.0, finite_v / (finite_v + sigma**2))
    return m + gain * (y - m), gain * sigma**2


def _offset_estimate(y: np.ndarray, m: np.ndarray, sigma: float,
                     sensors: PointSensors | FullStateSensors | None,
                     correction: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``"offset"``: ẑ = m + B θ with θ the least-squares fit of y − H m (n_y,) by D = H B,
    Var ẑ = σ_y² diag(B (DᵀD)⁻¹ Bᵀ); m (n,) the prediction, B (n, r) the correction fields."""
    if sensors is None:
        raise ValueError("sensors: 'offset' needs the linear sensors that took the "
                         "measurement (PointSensors or FullStateSensors)")
    if not isinstance(sensors, PointSensors | FullStateSensors) or sensors.n_state != m.size:
        raise ValueError(f"sensors: 'offset' needs PointSensors or FullStateSensors of the "
                         f"state's n={m.size} values; got {type(sensors).__name__}")
    basis, design, variance = _offset_fit(m.size, sigma, sensors, correction, y.shape)
    if y.shape != (sensors.n_outputs,):
        raise ValueError(f"correction: expected (n={m.size}, r) and a measurement "
                         f"({sensors.n_outputs},); got {basis.shape} and {y.shape}")
    theta, *_ = np.linalg.lstsq(design, y - sensors.observe(m), rcond=None)
    return m + basis @ theta, variance.copy()


#: the last offset fit: (sensors, correction, its bytes, n, σ) -> (B, D = H B, Var ẑ)
_OFFSET_FIT: dict[str, tuple[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}


def _offset_fit(n: int, sigma: float, sensors: PointSensors | FullStateSensors,
                correction: np.ndarray | None, y_shape: tuple[int, ...]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(B (n, r), D = H B (n_y, r), Var ẑ = σ² diag(B (DᵀD)⁻¹ Bᵀ) (n,)) of
    :func:`_offset_estimate`, checked (finite B, identifiable D); they do not change over a
    loop (fixed sensors, correction fields and σ), so the last one is kept (the same
    objects and bytes: the same arrays, bitwise)."""
    key_bytes = None if correction is None else np.asarray(correction).tobytes()
    hit = _OFFSET_FIT.get("last")
    if hit is not None:
        (h_sensors, h_correction, h_bytes, h_n, h_sigma), fit = hit
        if (h_sensors is sensors and h_correction is correction and h_bytes == key_bytes
                and h_n == n and h_sigma == sigma):
            return fit
    basis = np.ones((n, 1)) if correction is None else _finite(correction, "correction",
                                                               "(n, r)")
    if basis.ndim != 2 or basis.shape[0] != n:
        raise ValueError(f"correction: expected (n={n}, r) and a measurement "
                         f"({sensors.n_outputs},); got {basis.shape} and {y_shape}")
    design = sensors.matrix @ basis                             # (m, r)
    if np.linalg.matrix_rank(design) < basis.shape[1]:
        raise ValueError(
            f"correction: {basis.shape[1]} correction fields are not identifiable from "
            f"{sensors.n_outputs} sensors; use fewer modes (2K + 1 <= sensors)"
        )
    gram_inv = np.linalg.inv(design.T @ design)
    variance = sigma**2 * np.einsum("nr,rs,ns->n", basis, gram_inv, basis)
    for array in (basis, design, variance):
        array.setflags(write=False)
    _OFFSET_FIT["last"] = ((sensors, correction, key_bytes, n, sigma), (basis, design, variance))
    return basis, design, variance


#: what reads a plant's state: the whole field, point sensors or the Taylor–Green mode
Sensors = FullStateSensors | PointSensors | TaylorGreenSensors


@dataclass(frozen=True)
class MeasurementModel:
    """How a plant is measured and its state estimated (``smpc.measurement``).

    Attributes:
        sensors: :class:`FullStateSensors`, :class:`PointSensors` or
            :class:`TaylorGreenSensors` (``measure``, ``output_coefficients``).
        noise_std: σ_y on every measured value (state units; NS: each velocity value).
        output_noise_std: σ of each output (``sensors.output_noise_std(σ_y)``).
        estimate: ``measured``, ``blend`` or ``offset`` (:func:`estimate_state`).
        correction: (n, r) the offset estimate's correction fields B (None: a constant).
        model_error_std: σ_m of the likelihood (the surrogate's error at the outputs).
        posterior: settings of the posterior of ξ; None: no learning.
    """

    sensors: Sensors
    noise_std: float
    output_noise_std: float
    estimate: str
    correction: np.ndarray | None
    model_error_std: float
    posterior: PosteriorSettings | None

    @property
    def learning(self) -> bool:
        return self.posterior is not None

    def estimate_state(self, y: np.ndarray, mean: np.ndarray, var: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """(ẑ (n,), Var ẑ (n,)) from a finite measurement y and the prediction's mean/var (n,)."""
        return estimate_state(self.estimate, y, mean, noise_std=self.output_noise_std,
                              prediction_var=var + self.model_error_std**2,
                              sensors=self.sensors, correction=self.correction)
