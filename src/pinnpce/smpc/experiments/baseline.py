"""Monte Carlo SMPC baseline: the same problem, horizon, optimizer and plant, MC moments.

Three honest variants, timed in the same process as the PINN-PCE SMPC updates
they are compared with (:func:`run_baseline`):

(a) **the paper's solvers per sample** — the moments of every candidate input
    sequence come from integrating the model at ``n_samples`` ξ draws: a case of the
    :class:`~pinnpce.pdes.base.UpwindBurgersForm` (Burgers) by the upwind +
    implicit-Euler finite differences
    (:class:`~pinnpce.solvers.fd_burgers.UpwindImplicitBurgers`), another field case
    (KdV) by the spectral solver, an :class:`~pinnpce.pdes.base.AmplitudeMode` case (NS)
    by the amplitude ODE (eq. NS_amplitude; affine, so the update is the same cvxpy QP
    as the PCE-SMPC with 10⁴ sample deviations).
    For Burgers/KdV one update of the gradient optimizer needs as many
    rollouts as the matching PCE-SMPC update needed cost evaluations (nfev);
    the rollout of all samples over the horizon is timed (on one chunk of
    samples, scaled linearly to ``n_samples``) and multiplied by nfev:
    **extrapolated**, and a lower bound, since the rollouts give no gradient.
(b) **the PCE-SMPC's own predictor over the samples** — the shift map (or
    the amplitude map) with n_samples members instead of N_s nodes, sample
    moments (:class:`~pinnpce.smpc.prediction.moments.SampleMoments`), the same exact
    gradients. The uncontrolled member fields are the PINN-PCE evaluated at
    the samples. Burgers/KdV: one cost+gradient evaluation over all samples
    (chunked) is timed and multiplied by nfev (**extrapolated**); NS: real QP
    updates.
(c) **Monte Carlo moments precomputed offline** (where the shift map holds):
    because the shift is common to all samples, E‖u − r‖² = ‖s + m̃(x − X) − r‖²
    + tr Σ̃ with m̃, Σ̃ the MC moments of the uncontrolled field; the online
    problem is then as small as the PCE one. Real updates, timed.

Sample sweep (``baseline.sample_counts``): the variants are timed again, in the
same run and on the same updates, with N seeded ξ draws for every N listed (the
configured ``mc_samples`` is always one of them and is the run the metrics use);
:attr:`BaselineResult.sweep` holds the median per-update time of every variant at
every N.

Per-update times are the medians over the first ``timed_updates`` updates of
the closed loop (the PCE-SMPC is advanced along its own plan, the MC variants
solve the same update problems); cvxpy problems (or, with ``smpc.qp_solver: dense``,
the condensed problem) are built once before the timed updates, for both, and
``BaselineResult.timed_rebuilds`` counts any rebuild inside the timings.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.pdes.base import AmplitudeMode, GalileanShift, PDECase, UpwindBurgersForm, require
from pinnpce.progress import Progress
from pinnpce.smpc.control.gradient_controller import GradientController
from pinnpce.smpc.control.qp_controller import QPController
from pinnpce.smpc.experiments.builders import build_setup, node_states
from pinnpce.smpc.experiments.plant_batch import true_parameter_batch
from pinnpce.smpc.experiments.settings import BaselineSettings, SMPCSettings
from pinnpce.smpc.prediction.amplitude_map import TaylorGreenAmplitudeMap
from pinnpce.smpc.prediction.moments import SampleMoments
from pinnpce.smpc.prediction.predictor import MomentPredictor
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap
from pinnpce.solvers.closed_forms import taylor_green_amplitude
from pinnpce.solvers.fd_burgers import UpwindImplicitBurgers
from pinnpce.solvers.spectral1d import SpectralSolver1D

__all__ = ["BaselineResult", "run_baseline", "MeanOnlyMoments", "sample_counts"]

logger = logging.getLogger(__name__)


class MeanOnlyMoments:
    """Moment map of a single precomputed mean member: μ = z_0, no deviations (variant c).

    The variance term of the cost is then dropped; for the shift map it is
    translation invariant, i.e. a constant that does not change the optimum.
    """

    n_members = 1

    def mean(self, z: np.ndarray) -> np.ndarray:
        """z (..., 1, n) -> μ = z_0 (..., n)."""
        return z[..., 0, :]

    def deviations(self, z: np.ndarray) -> np.ndarray:
        """z (..., 1, n) -> zeros (..., 1, n) (no deviations)."""
        return np.zeros_like(z[..., :1, :])

    def mean_adjoint(self, g_mean: np.ndarray) -> np.ndarray:
        """g_mean (..., n) -> (..., 1, n): the transpose of :meth:`mean`."""
        return g_mean[..., None, :]

    def deviations_adjoint(self, g_dev: np.ndarray) -> np.ndarray:
        """g_dev (..., 1, n) -> zeros (..., 1, n): the transpose of :meth:`deviations`."""
        return np.zeros_like(g_dev)


@dataclass
class BaselineResult:
    """Per-update wall times (ms) of the PCE-SMPC and of each MC variant, and how they were got."""

    case: str
    n_samples: int
    pce_ms: np.ndarray
    pce_nfev: np.ndarray
    variant_ms: dict[str, np.ndarray] = field(default_factory=dict)
    extrapolated: dict[str, bool] = field(default_factory=dict)
    how: dict[str, str] = field(default_factory=dict)
    offline_seconds: dict[str, float] = field(default_factory=dict)
    n_updates: int = 0
    agreement: dict[str, float] = field(default_factory=dict)
    #: N -> {variant: median per-update ms at N samples} (``baseline.sample_counts``)
    sweep: dict[int, dict[str, float]] = field(default_factory=dict)
    #: N -> {variant: whether that time is extrapolated}
    sweep_extrapolated: dict[int, dict[str, bool]] = field(default_factory=dict)
    #: variant -> cvxpy problems rebuilt inside its timed updates (0: every timed update
    #: reused the problem compiled before the timings)
    timed_rebuilds: dict[str, int] = field(default_factory=dict)

    def sweep_arrays(self) -> dict[str, np.ndarray]:
        """``n_samples (k,)`` ascending and, per variant v, ``solve_ms_median_<v> (k,)`` and
        ``extrapolated_<v> (k,)`` (1 where extrapolated; NaN/−1 where v was not timed at N)."""
        counts = sorted(self.sweep) or [self.n_samples]
        sweep = self.sweep or {self.n_samples: {v: float(np.median(ms))
                                                for v, ms in self.variant_ms.items()}}
        flags = self.sweep_extrapolated or {self.n_samples: dict(self.extrapolated)}
        out: dict[str, np.ndarray] = {"n_samples": np.array(counts, dtype=np.int64)}
        for v in self.variant_ms:
            out[f"solve_ms_median_{v}"] = np.array([sweep[n].get(v, np.nan) for n in counts])
            out[f"extrapolated_{v}"] = np.array([int(flags[n][v]) if v in flags[n] else -1
                                                 for n in counts])
        return out

    def metrics(self) -> dict[str, float]:
        """``<case>.mc_smpc.*`` and the speedups ``<case>.smpc.speedup_*`` (see module docstring).

        ``mc_smpc.solve_ms_median`` is variant (a); ``solve_ms_median_<v>`` each variant;
        ``smpc.speedup_online`` = (a)/PCE, ``smpc.speedup_same_predictor`` = (b)/PCE,
        ``smpc.speedup_precomputed`` = (c)/PCE (medians of per-update wall times);
        ``mc_smpc.closed_loop_seconds_extrapolated_<v>`` = median × number of updates;
        ``mc_smpc.extrapolated_<v>`` 1 where the variant's time is extrapolated.
        """
        c = self.case
        pce_ms = float(np.median(self.pce_ms))
        out = {f"{c}.mc_smpc.n_samples": float(self.n_samples),
               f"{c}.mc_smpc.pce_solve_ms_median": pce_ms}
        names = {"a": "speedup_online", "b": "speedup_same_predictor", "c": "speedup_precomputed"}
        for v, ms in self.variant_ms.items():
            med = float(np.median(ms))
            out[f"{c}.mc_smpc.solve_ms_median_{v}"] = med
            out[f"{c}.mc_smpc.extrapolated_{v}"] = float(self.extrapolated[v])
            out[f"{c}.mc_smpc.closed_loop_seconds_extrapolated_{v}"] = med * self.n_updates / 1e3
            out[f"{c}.smpc.{names[v]}"] = med / pce_ms
            if v == "a":
                out[f"{c}.mc_smpc.solve_ms_median"] = med
        for v, seconds in self.offline_seconds.items():
            out[f"{c}.mc_smpc.offline_seconds_{v}"] = seconds
        for key, value in self.agreement.items():
            out[f"{c}.mc_smpc.{key}"] = value
        return out


def _field_sampler(datasets: Mapping[str, np.ndarray], case: PDECase
                   ) -> Callable[[np.ndarray], np.ndarray]:
    """ξ (n,) -> uncontrolled PINN-PCE states at ξ: (n, nt, nx), or NS amplitudes (n, nt).

    The PCE of the node states (eq. projection, c_α = Σ_j ω_j Ψ_α(ξ_j) z_j), projected once
    and evaluated at each batch of samples.
    """
    states = node_states(case, datasets)  # (N_s, nt[, nx])
    basis = pce.Basis.from_multi_indices([case.parameter.pce_family],
                                         np.asarray(datasets["multi_indices"]))
    psi_nodes = basis.evaluate(np.asarray(datasets["nodes"]))  # (N_s, N_P)
    weights = np.asarray(datasets["weights"])
    coefficients = np.einsum("ja,j,j...->a...", psi_nodes, weights, states)
    return lambda xi: np.einsum("na,a...->n...", basis.evaluate(xi[:, None]), coefficients)


def _timed_pce_updates(setup: Any, n_updates: int) -> tuple[list[Any], list[np.ndarray]]:
    """Run the first ``n_updates`` PCE-SMPC updates along its own plan; returns results, refs."""
    ctrl = setup.controller
    ctrl.predictor.map.reset()
    if isinstance(ctrl, QPController):  # compile the cvxpy problem outside the timings
        ctrl.solve(setup.reference(1 + np.arange(ctrl.horizon_now())))
    results, refs, plan = [], [], None
    for _ in range(n_updates):
        k0 = ctrl.predictor.map.time_index
        ref = setup.reference(k0 + 1 + np.arange(ctrl.horizon_now()))
        res = ctrl.solve(ref, plan)
        results.append((res, res.evaluations, k0))
        refs.append(ref)
        apply = res.v[: setup.update_every]
        ctrl.predictor.map.advance(apply)
        plan = res.v[len(apply):]
    return results, refs


def _advance_to(step_map: Any, inputs: list[np.ndarray]) -> None:
    step_map.reset()
    for v in inputs:
        step_map.advance(v)


def run_baseline(
    case: PDECase,
    datasets: Mapping[str, np.ndarray],
    smpc: SMPCSettings,
    baseline: BaselineSettings,
    *,
    seed: int,
) -> BaselineResult:
    """Time the PCE-SMPC updates and the MC variants of ``baseline.variants`` (module
    docstring); ``smpc``, ``baseline``: the validated sections' settings.

    ``datasets``: the ``pce_fields`` datasets (``node_fields (N_s, n_comp, nt, *space)``,
    ``nodes (N_s, 1)``, ``weights (N_s,)``, ``multi_indices (N_P, 1)``, the grid axes
    ``t (nt,)``, ``x (nx,)``[, ``y (ny,)``];
    :func:`~pinnpce.smpc.experiments.builders.build_setup`).
    """
    baseline = BaselineSettings.from_section(baseline, f"{case.name}.baseline")
    n_samples = int(baseline.mc_samples)
    counts = sample_counts(baseline, n_samples)
    variants = list(baseline.variants)
    n_timed = int(baseline.timed_updates)
    chunk = int(baseline.chunk)
    setup = build_setup(case, datasets, smpc)
    n_updates = int(np.ceil(setup.n_steps / setup.update_every))
    n_timed = min(n_timed, n_updates)
    pce_runs, refs = _timed_pce_updates(setup, n_timed)
    applied = [r[0].v[: setup.update_every] for r in pce_runs]
    result = BaselineResult(case.name, n_samples,
                            pce_ms=np.array([1e3 * r[0].solve_seconds for r in pce_runs]),
                            pce_nfev=np.array([r[1] for r in pce_runs]), n_updates=n_updates)
    bar = Progress(sum(counts), f"baseline {case.name} (MC samples over the sweep)", "sample")
    for n in counts:
        target = result if n == n_samples else BaselineResult(
            case.name, n, result.pce_ms, result.pce_nfev, n_updates=n_updates)
        xi, nu = true_parameter_batch(case, n, seed + 1)
        logger.info("%s: Monte Carlo SMPC variants %s with %d samples", case.name,
                    "".join(variants), n)
        if isinstance(case, AmplitudeMode):
            _ns_variants(case, datasets, setup, smpc, variants, xi, nu, pce_runs, refs, applied,
                         target)
        else:
            _uniform_variants(case, datasets, setup, smpc, variants, xi, nu, chunk, pce_runs,
                              refs, applied, target, baseline)
        result.sweep[n] = {v: float(np.median(ms)) for v, ms in target.variant_ms.items()}
        result.sweep_extrapolated[n] = dict(target.extrapolated)
        bar.update(n, samples=n)
    bar.close()
    return result


def sample_counts(baseline: BaselineSettings, n_samples: int) -> list[int]:
    """Ascending distinct sample counts of ``baseline.sample_counts`` (``()``: none) plus
    ``mc_samples``."""
    values = list(baseline.sample_counts)
    bad = [v for v in values if int(v) != v or int(v) < 2]
    if bad:
        raise ValueError(f"baseline.sample_counts: every count must be an integer >= 2, got "
                         f"{bad}; e.g. sample_counts: [100, 1000, 10000]")
    return sorted({int(v) for v in values} | {int(n_samples)})


def _ns_variants(case: PDECase, datasets: Mapping[str, np.ndarray], setup: Any,
                 smpc: SMPCSettings, variants: list[str], xi: np.ndarray,
                 nu: np.ndarray, pce_runs: list, refs: list, applied: list,
                 result: BaselineResult) -> None:
    dt = setup.dt
    nt = np.asarray(datasets["t"]).size
    ctrl = setup.controller
    sources = {
        "a": ("the amplitude ODE per sample, A = exp(-2 nu t) + forced response, QP over "
              "sample moments", taylor_green_amplitude((np.arange(nt) * dt)[None], nu[:, None])),
        "b": ("the PINN-PCE amplitude at the samples + the forced response (the PCE-SMPC's "
              "own map), QP over sample moments", None),
    }
    for v in variants:
        if v not in sources:
            result.how[v] = "not applicable: no shift map for Taylor-Green"
            continue
        how, amplitude = sources[v]
        start = time.perf_counter()
        if amplitude is None:
            amplitude = _field_sampler(datasets, case)(xi)
        amap = TaylorGreenAmplitudeMap(amplitude, nu, dt, setup.settings.amplitude_scheme)
        offline = time.perf_counter() - start
        mc = QPController(MomentPredictor(amap, SampleMoments(xi.size)), ctrl.cost, ctrl.inputs,
                          ctrl.horizon, ctrl.blocking, None, solver=ctrl.solver,
                          slack_penalty=ctrl.slack_penalty, qp_backend=ctrl.qp_backend,
                          per_move_penalty=ctrl.per_move_penalty)
        amap.reset()
        mc.solve(refs[0], None)  # compile outside the timings, as for the PCE-SMPC
        builds = mc.n_builds
        times, diffs = [], []
        for i, (res, _, _) in enumerate(pce_runs):
            _advance_to(amap, applied[:i])
            out = mc.solve(refs[i], None)
            times.append(1e3 * out.solve_seconds)
            diffs.append(float(np.max(np.abs(out.v[0] - res.v[0]))))
        result.timed_rebuilds[v] = mc.n_builds - builds
        result.variant_ms[v] = np.array(times)
        result.extrapolated[v] = False
        result.how[v] = how + " (measured updates)"
        result.offline_seconds[v] = offline
        result.agreement[f"first_move_max_abs_diff_{v}"] = max(diffs)


def _uniform_variants(case: PDECase, datasets: Mapping[str, np.ndarray], setup: Any,
                      smpc: SMPCSettings, variants: list[str], xi: np.ndarray,
                      nu: np.ndarray, chunk: int, pce_runs: list, refs: list, applied: list,
                      result: BaselineResult, baseline: BaselineSettings) -> None:
    """Variants a, b, c of the uniform input (``xi``, ``nu`` (n,) the samples; ``pce_runs``,
    ``refs``, ``applied`` the timed PCE-SMPC updates, their references and inputs)."""
    nfev = np.array([max(1, r[1]) for r in pce_runs])
    if "a" in variants:
        _variant_a(case, datasets, setup, xi, nu, chunk, pce_runs, nfev, result, baseline)
    if "b" in variants or "c" in variants:
        speed = require(case, GalileanShift,
                        "baseline variants b, c (the shift map over the samples)").galilean_speed
        totals, field_sum, sampled_seconds = _sampled_fields(
            case, datasets, setup, variants, xi, chunk, pce_runs, refs, applied, speed)
    if "b" in variants:
        result.variant_ms["b"] = 1e3 * totals * nfev
        result.extrapolated["b"] = True
        result.how["b"] = (
            f"shift map over {xi.size} PINN-PCE samples (chunks of {chunk}), sample moments, "
            "exact gradient: one cost+gradient evaluation timed, x nfev of the matching PCE-SMPC "
            "update: extrapolated")
    if "c" in variants:
        _variant_c(case, setup, xi, field_sum, sampled_seconds, pce_runs, refs, applied,
                   speed, result)


def _variant_a(case: PDECase, datasets: Mapping[str, np.ndarray], setup: Any, xi: np.ndarray,
               nu: np.ndarray, chunk: int, pce_runs: list, nfev: np.ndarray,
               result: BaselineResult, baseline: BaselineSettings) -> None:
    """Variant a: the solver's rollout of the samples ``nu`` (n,) over the horizon, timed on
    one chunk and scaled, × the nfev ``(U,)`` of each PCE-SMPC update."""
    dt = setup.dt
    x = np.asarray(datasets["x"], dtype=np.float64)
    horizon = setup.controller.horizon
    n_chunk = min(chunk, xi.size)
    sub = int(baseline.fd_substeps)
    if isinstance(case, UpwindBurgersForm):  # the paper's FD Monte Carlo solver
        solver: Any = UpwindImplicitBurgers(case, x.size, dt / sub)
        label = "upwind + implicit-Euler FD"
    else:
        sub = int(setup.settings.plant_substeps)
        solver = SpectralSolver1D(case, x.size, dt / sub)
        label = "Fourier spectral ETDRK4"
    u0 = np.array([case.initial_condition(x, nu=n)[case.components[0]]
                   for n in nu[:n_chunk]])
    u_in = pce_runs[0][0].v[:, 0]
    # outside the timings: the first call loads (or compiles) the FD kernel
    solver.step_inputs(u0[:1], nu[:1], u_in[:1], n_steps=sub)
    start = time.perf_counter()
    solver.step_inputs(u0, nu[:n_chunk], u_in[:horizon], n_steps=sub)
    rollout = (time.perf_counter() - start) * xi.size / n_chunk
    result.variant_ms["a"] = 1e3 * rollout * nfev
    result.extrapolated["a"] = True
    result.how["a"] = (
        f"{label} rollout of {xi.size} samples over the horizon, timed on {n_chunk} "
        f"samples and scaled linearly, x nfev of the matching PCE-SMPC update "
        f"(median nfev {float(np.median(nfev)):g}); gradients not counted: extrapolated "
        "lower bound")


def _sampled_fields(case: PDECase, datasets: Mapping[str, np.ndarray], setup: Any,
                    variants: list[str], xi: np.ndarray, chunk: int, pce_runs: list,
                    refs: list, applied: list, speed: float
                    ) -> tuple[np.ndarray, np.ndarray | None, float]:
    """The sampled PINN-PCE fields of ``xi`` (n,), one chunk at a time (10^4 x 251 x 256
    fields would need 5 GB): variant b's timed cost+gradient evaluations per update
    ``(U,)``, variant c's sum of the fields ``(nt, nx)`` and the sampling time."""
    ctrl, dt = setup.controller, setup.dt
    totals = np.zeros(len(pce_runs))
    field_sum: np.ndarray | None = None
    start = time.perf_counter()
    sample = _field_sampler(datasets, case)
    sampled_seconds = time.perf_counter() - start
    for lo in range(0, xi.size, chunk):
        start = time.perf_counter()
        part = sample(xi[lo: lo + chunk])  # (n_chunk, nt, nx)
        if "c" in variants:
            field_sum = part.sum(axis=0) if field_sum is None else field_sum + part.sum(0)
        sampled_seconds += time.perf_counter() - start
        if "b" not in variants:
            continue
        for i, (res, _, _) in enumerate(pce_runs):
            n_steps = res.v.shape[0]
            smap = GalileanShiftMap(part, case.lengths[0], speed, dt)
            _advance_to(smap, applied[:i])
            pred = MomentPredictor(smap, SampleMoments(part.shape[0]))
            gc = GradientController(pred, ctrl.cost, ctrl.inputs, ctrl.horizon, ctrl.blocking,
                                    **{**ctrl.optimizer_options(), "optimizer": "auto"},
                                    fast_path=False)
            start = time.perf_counter()
            gc.objective(res.v[:, 0], refs[i][:n_steps], n_steps)
            totals[i] += time.perf_counter() - start
        del part
    return totals, field_sum, sampled_seconds


def _variant_c(case: PDECase, setup: Any, xi: np.ndarray, field_sum: np.ndarray | None,
               sampled_seconds: float, pce_runs: list, refs: list, applied: list,
               speed: float, result: BaselineResult) -> None:
    """Variant c: the shift of the MC mean field (``field_sum`` (nt, nx) over the n samples
    of ``xi``), solved online at every timed update."""
    ctrl = setup.controller
    mean_field = (field_sum / xi.size)[None]  # (1, nt, nx)
    offline = sampled_seconds  # sampling the fields and summing them
    smap = GalileanShiftMap(mean_field, case.lengths[0], speed, setup.dt)
    pred = MomentPredictor(smap, MeanOnlyMoments())
    gc = GradientController(pred, ctrl.cost, ctrl.inputs, ctrl.horizon, ctrl.blocking,
                            **{**ctrl.optimizer_options(), "optimizer": "auto"})
    times, diffs = [], []
    for i, (res, _, _) in enumerate(pce_runs):
        _advance_to(smap, applied[:i])
        out = gc.solve(refs[i], None if i == 0 else pce_runs[i - 1][0].v[setup.update_every:])
        times.append(1e3 * out.solve_seconds)
        diffs.append(float(np.max(np.abs(out.v[0] - res.v[0]))))
    result.variant_ms["c"] = np.array(times)
    result.extrapolated["c"] = False
    result.offline_seconds["c"] = offline
    result.how["c"] = (
        f"MC mean of the uncontrolled field from {xi.size} PINN-PCE samples, precomputed "
        "offline; online the shift of one mean field (measured updates)")
    result.agreement["first_move_max_abs_diff_c"] = max(diffs)
