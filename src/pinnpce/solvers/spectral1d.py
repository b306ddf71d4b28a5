"""Fourier pseudo-spectral solver for 1D periodic semilinear cases (Burgers, KdV), batched over ν.

A case with the :class:`~pinnpce.pdes.base.SpectralModel` capability is

    u_t = 𝓛_ν u + 𝓜 g(u) + f(x, t),     x ∈ [0, L) periodic,

with 𝓛_ν given by its ``linear_symbol``, 𝓜 by its ``nonlinear_multiplier`` and the
pointwise g by its ``nonlinearity``. Burgers and KdV are u_t + c u u_x = 𝓛_ν u + f
(c = 1 Burgers eq. burgers, c = 6 KdV eq. kdv1; 𝓛_ν = ν ∂²_x, −ν ∂³_x): in Fourier
space (rfft, wave numbers k = 2πn/L) the symbol is −νk² or +iνk³ and the nonlinear
term N̂ = −(c/2) i k · FFT(u²), computed with the 2/3 rule (modes |n| ≥ nx/3 of u are
zeroed before g and of 𝓜 g(u) after it; exact for the quadratic g). The forcing f, the
control input, is held constant over each step (piecewise-constant control);
it enters the exponential integrator as part of N, which integrates a
constant source exactly.

Time stepping: ETDRK4 (Cox–Matthews, coefficients from
:mod:`pinnpce.solvers.exponential` with the full-circle contour, valid for
the imaginary KdV symbol) or integrating-factor RK4 (``scheme="ifrk4"``).
Coefficients are per sample, shape (B, nx//2 + 1), so a whole batch of
viscosities/dispersions advances in one vectorised step; the batch is processed
in cache-sized chunks of ``chunk`` samples, on ``workers`` threads
(:mod:`pinnpce.solvers.batching`; no Python loop over samples, results
independent of the chunking).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce.pdes.base import PDECase, SpectralModel, periodic_grid, require
from pinnpce.solvers import fft
from pinnpce.solvers.arguments import (
    SolverInputError,
    check_choice,
    check_grid_size,
    check_non_negative_int,
    check_parameter_bound,
    check_positive_step,
    finite_array,
    float_array,
)
from pinnpce.solvers.batching import BatchChunks, batch_rows
from pinnpce.solvers.exponential import (
    advance_semilinear,
    coefficient_columns,
    coefficient_rows,
    scheme_coefficients,
)

__all__ = ["SpectralSolver1D", "SpectralOperators1D", "spectral_model", "spectral_operators",
           "parseval_weights", "SolverInputError"]

SCHEMES = ("etdrk4", "ifrk4")
_CACHE_SIZE = 8


def spectral_model(case: PDECase) -> SpectralModel:
    """The case as a :class:`~pinnpce.pdes.base.SpectralModel` (linear symbol of 𝓛_ν, the
    multiplier 𝓜 and the pointwise g of u_t = 𝓛_ν u + 𝓜 g(u) + f).

    Raises:
        CapabilityError: the case does not declare a spectral model (names what it must
            provide).
    """
    return require(case, SpectralModel, "the Fourier pseudo-spectral 1D solver")


@dataclass(frozen=True)
class SpectralOperators1D:
    """The Fourier discretisation of a :class:`~pinnpce.pdes.base.SpectralModel` case on
    ``nx`` points of [0, L): what the solver and the SMPC's ``discretized`` map share.

    Attributes:
        model: the case (linear symbol, nonlinear multiplier and g).
        nx: grid points; rfft modes n = 0..nx//2 (``nk`` of them).
        k: (nk,) wave numbers 2πn/L; k_odd: the same with the Nyquist mode 0.
        dealias: (nk,) bool, the 2/3 rule (n < nx/3).
        flux: (nk,) complex factor of N̂ = flux · FFT(g(u)): the case's multiplier 𝓜
            (Burgers/KdV −(c/2) i k_odd), 2/3-masked.
        parseval: (nk,) weights with Σ_x y² = Σ_n parseval_n |ŷ_n|² / nx (1 at n = 0 and at
            the Nyquist mode of an even grid, 2 elsewhere).
    """

    model: SpectralModel
    nx: int
    k: np.ndarray
    k_odd: np.ndarray
    dealias: np.ndarray
    flux: np.ndarray
    parseval: np.ndarray

    def symbol(self, nu: Any) -> np.ndarray:
        """Fourier symbol of 𝓛_ν: (B, nk) complex, nu scalar or (B,)."""
        return self.model.linear_symbol(self.k, self.k_odd, as_batch_parameter(nu))


def spectral_operators(case: PDECase, nx: int) -> SpectralOperators1D:
    """:class:`SpectralOperators1D` of ``case`` (:func:`spectral_model`) on ``nx`` points."""
    model = spectral_model(case)
    modes = np.arange(nx // 2 + 1)
    k = 2.0 * np.pi / float(case.lengths[0]) * modes
    k_odd = k.copy()
    k_odd[-1] = 0.0
    dealias = modes < nx / 3.0
    flux = model.nonlinear_multiplier(k, k_odd) * dealias
    return SpectralOperators1D(model, int(nx), k, k_odd, dealias, flux, parseval_weights(nx))


def parseval_weights(nx: int) -> np.ndarray:
    """(nx//2 + 1,) weights c_n with Σ_x y(x)² = Σ_n c_n |ŷ_n|² / nx for ŷ = rfft(y)."""
    c = np.full(nx // 2 + 1, 2.0)
    c[0] = 1.0
    if nx % 2 == 0:
        c[-1] = 1.0
    return c


def as_batch_parameter(nu: Any, name: str = "nu") -> np.ndarray:
    """ν as a float64 column (B, 1) from a scalar or a (B,) array."""
    nu_arr = float_array(nu, name)
    if nu_arr.ndim == 0:
        nu_arr = nu_arr[None]
    if nu_arr.ndim != 1:
        raise SolverInputError(f"{name} must be a scalar or a (B,) array, got shape {nu_arr.shape}")
    if not np.all(np.isfinite(nu_arr)):
        raise SolverInputError(f"{name} must be finite, got {nu_arr}")
    return nu_arr[:, None]


def check_batch_state(u: Any, nu_col: np.ndarray, nx: int) -> np.ndarray:
    """``u`` as a float64 (B, nx) array, checked against the (B', 1) column ``nu_col``
    (B' ∈ {1, B}); raises :class:`SolverInputError` otherwise (NaN/inf entries included)."""
    u = finite_array(u, "u")
    if u.ndim != 2 or u.shape[1] != nx:
        raise SolverInputError(f"u must have shape (B, nx=(..., {nx})), got {u.shape}")
    if nu_col.shape[0] not in (1, u.shape[0]):
        raise SolverInputError(
            f"nu has {nu_col.shape[0]} values but u has batch size {u.shape[0]}"
        )
    return u


@dataclass(frozen=True)
class _SplitCoefficients:
    """Step coefficients split into the low (dealiased, nonlinear) and high modes."""

    low: Any
    high: Any

    def rows(self, rows: slice) -> _SplitCoefficients:
        """The coefficients of the samples ``rows`` (shared if one ν for the whole batch)."""
        return _SplitCoefficients(coefficient_rows(self.low, rows),
                                  coefficient_rows(self.high, rows))


class SpectralSolver1D:
    """Batched Fourier pseudo-spectral solver for Burgers/KdV (see module docstring).

    Args:
        case: a 1D case with a :class:`~pinnpce.pdes.base.SpectralModel`; its length L
            sets the grid.
        nx: number of grid points (even, ≥ 8); x = periodic_grid(L, nx).
        dt: time step (the step of :meth:`step`; :meth:`solve` shortens it to
            land exactly on the output times).
        scheme: ``"etdrk4"`` (default) or ``"ifrk4"`` (integrating factor RK4).
        chunk: samples per vectorised block (cache locality; results do not depend on it).
        workers: threads advancing blocks concurrently (1 = the calling thread only).
    """

    def __init__(self, case: PDECase, nx: int, dt: float, scheme: str = "etdrk4",
                 chunk: int = 128, workers: int = 1) -> None:
        if len(case.space_names) != 1:
            raise SolverInputError(f"SpectralSolver1D needs a 1D case, got {case.name!r}")
        nx = check_grid_size(nx, "nx", 8, even=True)
        dt = check_positive_step(dt, "dt")
        scheme = check_choice(scheme, "scheme", SCHEMES)
        try:
            self.chunks = BatchChunks(chunk, workers)
        except ValueError as err:
            raise SolverInputError(str(err)) from None
        self.case = case
        self.operators = spectral_operators(case, int(nx))
        self.model = self.operators.model
        self.nx = int(nx)
        self.dt = float(dt)
        self.scheme = scheme
        self.length = float(case.lengths[0])
        self.x = periodic_grid(self.length, self.nx)
        self.k, self.k_odd = self.operators.k, self.operators.k_odd
        self.dealias = self.operators.dealias
        self._flux = self.operators.flux
        self.n_low = int(np.count_nonzero(self.dealias))  # modes 0..n_low-1 carry N̂
        self._flux_low = np.ascontiguousarray(self._flux[: self.n_low])
        self._cache: OrderedDict[tuple[float, bytes], Any] = OrderedDict()

    # -- coefficients -------------------------------------------------------------------
    def linear_symbol(self, nu: Any) -> np.ndarray:
        """Fourier symbol of 𝓛_ν: (B, nx//2 + 1) complex, nu scalar or (B,)."""
        return self.operators.symbol(nu)

    def _coefficients(self, nu_col: np.ndarray, h: float) -> _SplitCoefficients:
        key = (h, nu_col.tobytes())
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        symbol = self.model.linear_symbol(self.k, self.k_odd, nu_col)
        coeffs = scheme_coefficients(symbol, h, self.scheme)
        split = _SplitCoefficients(coefficient_columns(coeffs, slice(0, self.n_low)),
                                   coefficient_columns(coeffs, slice(self.n_low, None)))
        self._cache[key] = split
        if len(self._cache) > _CACHE_SIZE:
            self._cache.popitem(last=False)
        return split

    # -- right-hand side ----------------------------------------------------------------
    def _nonlinear(self, v_hat: np.ndarray, forcing_hat: np.ndarray | None) -> np.ndarray:
        """N̂(v̂) = 𝓜̂ FFT(g(u)) (2/3-dealiased) + f̂ on all modes (the reference form;
        the stepping uses the equivalent low-mode form in :meth:`_advance`).
        v_hat (B, n_modes); forcing_hat None, (B', 1) (uniform: mode 0 only) or (B', n_modes)."""
        u = np.fft.irfft(v_hat * self.dealias, n=self.nx, axis=-1)
        n_hat = self._flux * np.fft.rfft(self.model.nonlinearity(u), axis=-1)
        if forcing_hat is not None:
            n_hat[:, :forcing_hat.shape[1]] += forcing_hat
        return n_hat

    def forcing_hat(self, forcing: Any, batch: int) -> np.ndarray | None:
        """FFT of the forcing: scalar or (B,) uniform -> (B, 1) (its mode-0 coefficient
        nx·f, the only nonzero mode), (B, nx) field -> (B, n_modes); None if zero."""
        if forcing is None:
            return None
        f = finite_array(forcing, "forcing")
        if f.ndim == 0 or f.ndim == 1:
            if f.ndim == 1 and f.shape[0] not in (1, batch):
                raise SolverInputError(
                    f"forcing of shape {f.shape} must be a scalar, (B,)=({batch},) uniform values "
                    f"or a (B, nx)=({batch}, {self.nx}) field"
                )
            if np.all(f == 0.0):
                return None
            out = np.empty((batch, 1), dtype=np.complex128)
            out[:, 0] = self.nx * np.broadcast_to(f, (batch,))
            return out
        if f.ndim == 2 and f.shape[-1] == self.nx and f.shape[0] in (1, batch):
            return np.broadcast_to(np.fft.rfft(f, axis=-1), (batch, self.nx // 2 + 1))
        raise SolverInputError(
            f"forcing of shape {f.shape} must be a scalar, (B,)=({batch},) uniform values "
            f"or a (B, nx)=({batch}, {self.nx}) field"
        )

    # -- stepping -----------------------------------------------------------------------
    def _advance(
        self, v: np.ndarray, coeffs: _SplitCoefficients, h: float, f_hat: np.ndarray | None,
        n_steps: int,
    ) -> np.ndarray:
        """``n_steps`` steps of the scheme for v̂ (B, n_modes), split by the 2/3 rule.

        The dealiased N̂ vanishes on the high modes n ≥ nx/3 and depends on the low
        modes only, so the low modes (``n_low`` of them) are advanced by the scheme
        with N̂ evaluated from them alone (zero-padded inverse FFT), and the high modes
        by the same scheme with N̂ = f̂ (the forcing, constant over a step): for zero or
        uniform forcing that is v̂ ← e^{hL} v̂. The arithmetic equals stepping all modes
        with :meth:`_nonlinear`; it only skips the products that are known to be zero.
        """
        n_low = self.n_low
        padded = np.zeros(v.shape, dtype=np.complex128)  # modes >= n_low stay 0 (2/3 rule)
        flux = self._flux_low
        g = self.model.nonlinearity

        def nonlinear_low(v_low: np.ndarray, f_low: np.ndarray | None) -> np.ndarray:
            padded[:, :n_low] = v_low
            u = fft.irfft(padded, self.nx)
            n_hat = flux * fft.rfft(g(u))[:, :n_low]
            if f_low is not None:
                n_hat[:, :f_low.shape[1]] += f_low
            return n_hat

        f_low = None if f_hat is None else f_hat[:, :n_low]
        out = np.empty_like(padded)
        out[:, :n_low] = advance_semilinear(nonlinear_low, v[:, :n_low], coeffs.low, h, f_low,
                                            n_steps, self.scheme)
        v_high = v[:, n_low:]
        if f_hat is None or f_hat.shape[1] <= n_low:
            growth = coeffs.high.E if self.scheme == "etdrk4" else coeffs.high[0]
            for _ in range(n_steps):
                v_high = growth * v_high
        else:
            v_high = advance_semilinear(lambda _v, f: f, v_high, coeffs.high, h,
                                        f_hat[:, n_low:], n_steps, self.scheme)
        out[:, n_low:] = v_high
        return out

    def _check_state(self, u: Any, nu_col: np.ndarray) -> np.ndarray:
        return check_batch_state(u, nu_col, self.nx)

    def step(self, u: Any, nu: Any, forcing: Any = 0.0, n_steps: int = 1) -> np.ndarray:
        """Advance ``n_steps`` steps of size dt with the forcing held constant.

        Args:
            u: (B, nx) state on ``self.x``.
            nu: scalar or (B,) viscosity/dispersion.
            forcing: scalar, (B,) spatially uniform, or (B, nx) field Σ_k v_k b_k(x).
            n_steps: number of steps (≥ 0).

        Returns:
            (B, nx) state after n_steps·dt.
        """
        return self.step_inputs(u, nu, [forcing], n_steps)

    def step_inputs(self, u: Any, nu: Any, inputs: Any, n_steps: int = 1) -> np.ndarray:
        """Piecewise-constant forcing: ``inputs[k]`` held for ``n_steps`` steps, k = 0..K−1.

        Each forcing as in :meth:`step` (scalar, (B,) or (B, nx); :meth:`step` is the case
        K = 1); the state stays in Fourier space between inputs, so this equals K successive
        :meth:`step` calls without their transforms. Returns the (B, nx) final state.
        """
        nu_col = check_parameter_bound(self.case, as_batch_parameter(nu))
        u = self._check_state(u, nu_col)
        n_steps = check_non_negative_int(n_steps, "n_steps")
        f_hats = [self.forcing_hat(f, u.shape[0]) for f in inputs]
        return self._step_checked(u, self._coefficients(nu_col, self.dt), f_hats, n_steps)

    def stepper(self, nu: Any) -> Callable[[np.ndarray, Any, int], np.ndarray]:
        """:meth:`step` at fixed parameters, checked once (a closed loop's plant steps one ν
        thousands of times).

        Args:
            nu: scalar or (B,) viscosity/dispersion, checked here and not again per call.

        Returns:
            ``step(u, forcing, n_steps) -> (B, nx)``: u (B, nx) and forcing as in
            :meth:`step` (both checked at every call: finite, shapes), bitwise the state
            :meth:`step` returns (the same arithmetic, without its parameter checks and
            coefficient look-up).
        """
        nu_col = check_parameter_bound(self.case, as_batch_parameter(nu))
        coeffs = self._coefficients(nu_col, self.dt)

        def step(u: np.ndarray, forcing: Any, n_steps: int) -> np.ndarray:
            u = self._check_state(u, nu_col)
            f_hat = self.forcing_hat(forcing, u.shape[0])
            return self._step_checked(u, coeffs, [f_hat], int(n_steps))

        return step

    def _step_checked(self, u: np.ndarray, coeffs: _SplitCoefficients,
                      f_hats: list[np.ndarray | None], n_steps: int) -> np.ndarray:
        """:meth:`step_inputs` for checked ``u`` (B, nx), its coefficients and the forcing
        spectra ``f_hats`` (from :meth:`forcing_hat`, one per input)."""
        def advance_rows(rows: slice) -> np.ndarray:
            v = np.fft.rfft(u[rows], axis=-1)
            for f_hat in f_hats:
                v = self._advance(v, coeffs.rows(rows), self.dt, batch_rows(f_hat, rows),
                                  int(n_steps))
            return np.fft.irfft(v, n=self.nx, axis=-1)

        return self.chunks.run(advance_rows, u.shape[0])

    def solve(
        self,
        u0: Any,
        nu: Any,
        t_out: Any,
        forcing: Callable[[float], Any] | None = None,
    ) -> np.ndarray:
        """Trajectory sampled at ``t_out``.

        Args:
            u0: (B, nx) state at t_out[0].
            nu: scalar or (B,).
            t_out: (nt,) strictly increasing output times; each interval is split
                into ceil(Δt_out/dt) equal steps (≤ dt).
            forcing: None (unforced) or a callable t -> forcing as in :meth:`step`,
                evaluated at the start of every step (piecewise constant), once per
                chunk of the batch (with ``workers`` > 1 from worker threads, so it must
                be a pure function of t).

        Returns:
            (B, nt, nx) with out[:, 0] = u0.
        """
        nu_col = check_parameter_bound(self.case, as_batch_parameter(nu))
        u0 = self._check_state(u0, nu_col)
        t_out = finite_array(t_out, "t_out")
        if t_out.ndim != 1 or t_out.size < 1 or np.any(np.diff(t_out) <= 0):
            raise SolverInputError("t_out must be a strictly increasing (nt,) array")
        batch = u0.shape[0]
        intervals = self._output_intervals(t_out, nu_col)

        def solve_rows(rows: slice) -> np.ndarray:
            u_rows = u0[rows]
            out = np.empty((u_rows.shape[0], t_out.size, self.nx))
            out[:, 0] = u_rows
            v = np.fft.rfft(u_rows, axis=-1)
            for j, (n, h, coeffs) in enumerate(intervals, start=1):
                c_rows = coeffs.rows(rows)
                if forcing is None:
                    v = self._advance(v, c_rows, h, None, n)
                else:
                    for i in range(n):
                        f_rows = batch_rows(forcing(t_out[j - 1] + i * h), rows)
                        f_hat = self.forcing_hat(f_rows, u_rows.shape[0])
                        v = self._advance(v, c_rows, h, f_hat, 1)
                out[:, j] = np.fft.irfft(v, n=self.nx, axis=-1)
            return out

        return self.chunks.run(solve_rows, batch)

    def _output_intervals(self, t_out: np.ndarray, nu_col: np.ndarray
                          ) -> list[tuple[int, float, _SplitCoefficients]]:
        """Per output interval of ``t_out`` (nt,): (steps n = ceil(Δt_out/dt), step size,
        the split coefficients for that step size and the (B, 1) parameters ``nu_col``)."""
        intervals = []
        for j in range(1, t_out.size):
            span = t_out[j] - t_out[j - 1]
            n = max(1, int(np.ceil(span / self.dt - 1e-9)))
            intervals.append((n, span / n, self._coefficients(nu_col, span / n)))
        return intervals
