"""The ``validate`` stage for M > 1 uncertain parameters: PINN vs reference, PCE vs Monte Carlo.

With ξ ∈ R^M (M > 1, :func:`pinnpce.pdes.base.uncertain_parameters`) the reference is the
case's closed form (the config requires it), so the PCE moments are checked against the
*exact* moments by Monte Carlo, without a quadrature of the reference in between:

* ``pinn.Ep`` / ``pinn.Ep_rel``: E_p = max_j ‖w(ξ_j) − w_θ(ξ_j)‖_{L²(D)} over the N_s nodes
  of the configured rule (``fields.h5`` against ``reference.h5``; and over ‖w(ξ_j)‖);
* ``pce.mean_rel_l2_at_t<time>`` / ``pce.std_rel_l2_at_t<time>`` at ``validate.times``
  (nearest output time) and their maxima ``pce.mean_rel_l2_max`` / ``pce.std_rel_l2_max``
  over those times: ‖m̂(t) − m(t)‖_{L²(Ω)} / ‖m(t)‖_{L²(Ω)} on the full output x grid, m̂ the
  PINN-PCE mean of ``fields.h5`` and m the closed form's mean by Monte Carlo, pooled over
  ``mc_seeds`` runs of ``mc_samples`` draws of ξ (seeds seed + 1000, ...); the same for the
  std; ``mc.exact_mean_noise`` is the CLT size ‖σ/√N‖/‖m‖ of that Monte Carlo mean (N all
  draws) at the report times, the floor of the mean error;
* ``mc.mean_rel`` / ``mc.std_rel`` (and ``_seed_std``, ``_seed_min``, ``_seed_max``,
  ``mc.mean_noise``): the PINN-PCE moments against Monte Carlo of the *same PINN* on the
  ``mc_stride`` grid (:mod:`pinnpce.analysis.mc_validation`; seeds seed, seed + 1, ...), the
  projection error of the surrogate actually used;
* how both Monte Carlo runs (the PINN's and the closed form's) evaluate their model at the
  draws (``validate.mc_evaluation``): ``interpolant`` (the default), where every ξ_k is
  bounded, through the model's tensor Chebyshev interpolant in (ξ_1, ..., ξ_M)
  (:func:`pinnpce.analysis.xi_interpolation.tensor_chebyshev_interpolant`: degrees 8, 16,
  32, ... per axis, the M = 1 threshold 1e-12 on the last coefficients along every axis and
  on the deviation at :data:`CHECK_DRAWS` independent draws, seeded seed +
  :data:`CHECK_SEED_OFFSET` (+ 1 for the closed form)), at most
  ``validate.mc_interpolation_max_points`` tensor nodes; beyond that budget, or for an
  unbounded ξ_k, or with ``direct``, the model at every draw. The draws are the same either
  way. Metrics ``validate.mc_<model>_interpolated`` (1 or 0) and, when 1,
  ``validate.mc_<model>_interpolation_degree`` (the largest N_k),
  ``..._interpolation_degree_<p>`` (N_k of parameter p), ``..._interpolation_deviation``
  and ``..._interpolation_points`` (the model evaluations it took), <model> ``pinn`` or
  ``reference``;
* ``validate.mc_seconds``, ``validate.mc_pinn_seconds``, ``validate.mc_reference_seconds``.

The error budget of Theorem lem:pce_truncation (fine rule, truncation tail, quadrature
sweep) and the reference-PCE Monte Carlo comparison are one-dimensional and are not
computed for M > 1.

Shapes: node arrays ``(N_s, n_comp, nt, *space)``; moment fields ``(n_comp, nt, *space)``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.analysis.field_functions import strided_grid, subsample
from pinnpce.analysis.mc_validation import compare_moments, run_monte_carlo
from pinnpce.analysis.settings import ValidationSettings
from pinnpce.analysis.spacetime_norms import AnalysisError, l2_norm, spacetime_weights
from pinnpce.analysis.xi_interpolation import CHECK_DRAWS, tensor_chebyshev_interpolant
from pinnpce.pdes.base import parameter_values, uncertain_parameters

__all__ = ["MultiParameterValidation", "TensorEvaluation", "multi_monte_carlo_function",
           "validate_multi_parameter", "xi_sampler"]

#: The closed form's Monte Carlo runs use seeds seed + EXACT_SEED_OFFSET, + 1, ...
EXACT_SEED_OFFSET = 1000
#: Independent check draws of the interpolants: seed + CHECK_SEED_OFFSET (the PINN's), + 1
#: (the closed form's); the pick-freeze Sobol draws use seed + 2000.
CHECK_SEED_OFFSET = 3000

FieldFunction = Callable[[np.ndarray], np.ndarray]


def xi_sampler(families: list[str]) -> Callable[[np.random.Generator, tuple[int, ...]],
                                               np.ndarray]:
    """``(rng, (b, M)) -> ξ (b, M)``: independent draws of each family's standard variable
    (all Legendre: one ``(b, M)`` uniform draw, as :func:`pinnpce.solvers.monte_carlo_moments`
    makes for ``family="legendre"``)."""
    samplers = [pce.get_family(f).sampler for f in families]

    def draw(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        b, m = shape
        if m != len(samplers):
            raise AnalysisError(f"xi sampler: built for M = {len(samplers)}, asked for {m}")
        if len(set(families)) == 1:
            return np.asarray(samplers[0](rng, (b, m)), dtype=np.float64)
        return np.column_stack([np.asarray(s(rng, (b, 1)), dtype=np.float64).reshape(b)
                                for s in samplers])

    return draw


@dataclass(frozen=True)
class TensorEvaluation:
    """How one model's Monte Carlo runs evaluated it at the draws of ξ (module docstring).

    Attributes:
        method: ``"interpolant"`` or ``"direct"``; degrees: (N_1, ..., N_M) of the tensor
        interpolant, max_deviation: its max |p − w| / max |w| at the check draws,
        model_evaluations: the model's evaluations it took (None for ``direct``).
    """

    method: str
    degrees: tuple[int, ...] | None = None
    max_deviation: float | None = None
    model_evaluations: int | None = None

    def metrics(self, case: str, label: str, names: Sequence[str]) -> dict[str, float]:
        """``<case>.validate.mc_<label>_interpolated`` and, for an interpolant, its
        ``_interpolation_degree`` (max N_k), ``_degree_<name>``, ``_deviation``, ``_points``."""
        g = f"{case}.validate.mc_{label}_"
        out = {g + "interpolated": float(self.method == "interpolant")}
        if self.method != "interpolant" or self.degrees is None:
            return out
        out[g + "interpolation_degree"] = float(max(self.degrees))
        out |= {g + f"interpolation_degree_{name}": float(n)
                for name, n in zip(names, self.degrees, strict=True)}
        out[g + "interpolation_deviation"] = float(self.max_deviation or 0.0)
        out[g + "interpolation_points"] = float(self.model_evaluations or 0)
        return out

    def describe(self) -> str:
        """One line for ``validation.h5``'s ``mc_<label>_evaluation`` attribute."""
        if self.method != "interpolant" or self.degrees is None:
            return "direct: every draw evaluated by the model"
        return (f"tensor Chebyshev interpolant in xi of degrees {list(self.degrees)} "
                f"({self.model_evaluations} model evaluations), max deviation "
                f"{self.max_deviation:.2e} of max |w| from the model at {CHECK_DRAWS} "
                "independent draws")


def multi_monte_carlo_function(fn: FieldFunction, families: Sequence[str],
                               cfg: ValidationSettings, check_seed: int, label: str
                               ) -> tuple[FieldFunction, TensorEvaluation]:
    """The field function one model's Monte Carlo runs evaluate, and how (module docstring).

    Args:
        fn: ξ ``(b, M)`` -> ``(b, *field)``, the model on its Monte Carlo grid.
        families: the M pce families; cfg: ``mc_evaluation``, ``mc_interpolation_max_points``.
        check_seed: the generator seed of the check draws; label: ``"pinn"`` or
            ``"reference"`` (messages).
    """
    if cfg.mc_evaluation == "direct":
        return fn, TensorEvaluation("direct")
    supports = [tuple(float(v) for v in pce.get_family(f).support) for f in families]
    low, high = np.array([s[0] for s in supports]), np.array([s[1] for s in supports])
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        return fn, TensorEvaluation("direct")
    check_xi = xi_sampler(list(families))(np.random.default_rng(check_seed),
                                          (CHECK_DRAWS, len(families)))
    budget = int(cfg.mc_interpolation_max_points)
    interpolant = tensor_chebyshev_interpolant(fn, low, high, check_xi, max_points=budget)
    if interpolant is None:
        logging.getLogger("pinnpce").warning(
            "validate: the %s's tensor Chebyshev interpolant in xi did not reach 1e-12 within "
            "%d nodes (validate.mc_interpolation_max_points); its Monte Carlo evaluates it "
            "directly", label, budget)
        return fn, TensorEvaluation("direct")
    return interpolant, TensorEvaluation("interpolant", interpolant.degrees,
                                         interpolant.max_deviation, interpolant.evaluations)


@dataclass(frozen=True)
class MultiParameterValidation:
    """What :func:`validate_multi_parameter` measured (module docstring for each quantity).

    Attributes:
        nodes: ``(N_s, M)``; node_abs_l2, node_rel_l2: ``(N_s,)``.
        times: ``(n_times,)`` the report times used (nearest output times);
        exact_mean, exact_std: ``(n_comp, n_times, *space)`` the closed form's Monte Carlo
        moments there; mean_rel_t, std_rel_t: ``(n_times,)``; exact_mean_noise: float.
        mc_grid: the strided grid; pce_mean_mc, pce_std_mc: ``(n_comp, nt_mc, *space_mc)``;
        pinn_means, pinn_stds: ``(S, n_comp, nt_mc, *space_mc)``; mc_mean_rel, mc_std_rel:
        ``(S,)``; mc_mean_noise: float. seconds: ``{"mc_pinn", "mc_reference"}`` and the
        interpolants' ``{"mc_pinn_interpolant", "mc_reference_interpolant"}``.
        parameter_names: the M names; evaluations: ``{"pinn", "reference"}`` how each
        Monte Carlo evaluated its model.
    """

    case: str
    nodes: np.ndarray
    node_abs_l2: np.ndarray
    node_rel_l2: np.ndarray
    times: np.ndarray
    exact_mean: np.ndarray
    exact_std: np.ndarray
    mean_rel_t: np.ndarray
    std_rel_t: np.ndarray
    exact_mean_noise: float
    exact_samples: int
    mc_grid: dict[str, np.ndarray]
    pce_mean_mc: np.ndarray
    pce_std_mc: np.ndarray
    pinn_means: np.ndarray
    pinn_stds: np.ndarray
    mc_seeds: np.ndarray
    mc_mean_rel: np.ndarray
    mc_std_rel: np.ndarray
    mc_mean_noise: float
    seconds: dict[str, float]
    parameter_names: tuple[str, ...] = ()
    evaluations: Mapping[str, TensorEvaluation] | None = None

    def metrics(self) -> dict[str, float]:
        """The stage's metrics ``<case>.<group>.<name>`` (module docstring)."""
        c = self.case
        out = {f"{c}.pinn.Ep": float(np.max(self.node_abs_l2)),
               f"{c}.pinn.Ep_rel": float(np.max(self.node_rel_l2)),
               f"{c}.pce.mean_rel_l2_max": float(np.max(self.mean_rel_t)),
               f"{c}.pce.std_rel_l2_max": float(np.max(self.std_rel_t)),
               f"{c}.mc.exact_mean_noise": self.exact_mean_noise}
        for when, mean_rel, std_rel in zip(self.times, self.mean_rel_t, self.std_rel_t,
                                           strict=True):
            label = f"{float(when):g}".replace(".", "p")
            out[f"{c}.pce.mean_rel_l2_at_t{label}"] = float(mean_rel)
            out[f"{c}.pce.std_rel_l2_at_t{label}"] = float(std_rel)
        for name, values in (("mean_rel", self.mc_mean_rel), ("std_rel", self.mc_std_rel)):
            out[f"{c}.mc.{name}"] = float(np.mean(values))
            out[f"{c}.mc.{name}_seed_std"] = float(np.std(values, ddof=1)) if values.size > 1 \
                else 0.0
            out[f"{c}.mc.{name}_seed_min"] = float(np.min(values))
            out[f"{c}.mc.{name}_seed_max"] = float(np.max(values))
        out[f"{c}.mc.mean_noise"] = self.mc_mean_noise
        for label, evaluation in (self.evaluations or {}).items():
            out |= evaluation.metrics(c, label, self.parameter_names)
        out[f"{c}.validate.mc_seconds"] = sum(self.seconds.values())
        out |= {f"{c}.validate.{k}_seconds": v for k, v in self.seconds.items()}
        return out

    def datasets(self) -> dict[str, np.ndarray]:
        """``validation.h5`` of M > 1: name -> float64 array, e.g. ``nodes (N_s, M)``.

        Shapes as in the class attributes (``exact_mc_mean (n_comp, n_times, *space)``, ...).
        """
        data = {"nodes": self.nodes, "node_abs_l2": self.node_abs_l2,
                "node_rel_l2": self.node_rel_l2, "report_times": self.times,
                "exact_mc_mean": self.exact_mean, "exact_mc_std": self.exact_std,
                "mean_rel_l2_report": self.mean_rel_t, "std_rel_l2_report": self.std_rel_t,
                "mc_seeds": self.mc_seeds.astype(np.float64), "mc_pce_mean": self.pce_mean_mc,
                "mc_pce_std": self.pce_std_mc, "mc_pinn_mean": self.pinn_means,
                "mc_pinn_std": self.pinn_stds, "mc_mean_rel": self.mc_mean_rel,
                "mc_std_rel": self.mc_std_rel}
        data |= {f"mc_{k}": np.asarray(v, dtype=np.float64) for k, v in self.mc_grid.items()}
        return data

    def attrs(self) -> dict[str, Any]:
        """``validation.h5`` attributes: case, M, the Monte Carlo sizes, a one-line verdict."""
        worst = (float(np.max(self.mean_rel_t)), float(np.max(self.std_rel_t)))
        return {"case": self.case, "M": int(self.nodes.shape[1]),
                "exact_mc_samples": int(self.exact_samples),
                "verdict": (f"M = {self.nodes.shape[1]}: PCE vs the closed form by Monte Carlo "
                            f"({self.exact_samples} draws): mean rel L2 <= {worst[0]:.3g}, std "
                            f"rel L2 <= {worst[1]:.3g} at t = "
                            f"{', '.join(f'{t:g}' for t in self.times)}"),
                "budget_table": "error budget: not computed for M > 1 (one-dimensional)",
                **{f"mc_{label}_evaluation": e.describe()
                   for label, e in (self.evaluations or {}).items()}}


def _node_errors(node_fields: np.ndarray, reference: np.ndarray,
                 grid: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """‖w − w_θ‖_{L²(D)} and that over ‖w‖ per node: arrays ``(N_s, n_comp, nt, *space)``."""
    weights = spacetime_weights(grid)
    error = l2_norm(node_fields - reference, weights)
    return error, error / np.maximum(l2_norm(reference, weights), 1e-300)


def validate_multi_parameter(
    case: str, surrogate: Any, grid: Mapping[str, np.ndarray], cfg: ValidationSettings, *,
    seed: int, fields: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray],
    reference_settings: Any, checkpoints: Mapping[str, tuple[Any, str]] | None = None,
    progress: bool = False,
) -> MultiParameterValidation:
    """Every measurement of the module docstring for a case with M > 1.

    Args:
        case: the case name; surrogate: the trained :class:`ParametricSurrogate` (n_xi = M).
        grid: the output grid ``{"t": (nt,), "x": (nx,)[, ...]}``; cfg: the ``validate``
            settings (mc_samples, mc_seeds, mc_chunk, mc_stride, times, mc_components).
        seed: the stage seed; fields: ``fields.h5`` datasets (``nodes (N_s, M)``,
            ``node_fields``, ``mean``, ``std``).
        reference: ``reference.h5`` datasets, ``node_fields (N_s, n_comp, nt, *space)``.
        reference_settings: the reference solver's (must be the closed form).
        checkpoints: ``{"pinn": (path, key)}`` of the PINN Monte Carlo runs (resume).
    """
    from pinnpce.solvers import reference_solution

    pde_case = surrogate.case
    parameters = uncertain_parameters(pde_case)
    families = [p.pce_family for p in parameters]
    m = len(parameters)
    nodes = np.asarray(fields["nodes"], dtype=np.float64)
    node_abs, node_rel = _node_errors(np.asarray(fields["node_fields"]),
                                      np.asarray(reference["node_fields"]), grid)
    t = np.asarray(grid["t"], dtype=np.float64)
    times = np.asarray(cfg.times if cfg.times else (float(t[-1]),), dtype=np.float64)
    t_index = np.array([int(np.argmin(np.abs(t - when))) for when in times])
    report_grid = {**{k: np.asarray(v) for k, v in grid.items()}, "t": t[t_index]}
    draw = xi_sampler(families)
    chunk = int(cfg.mc_chunk)

    def exact_fn(xi: np.ndarray) -> np.ndarray:
        first, extra = parameter_values(parameters, np.asarray(xi).reshape(len(xi), m))
        return np.asarray(reference_solution(pde_case, first, report_grid, reference_settings,
                                             extra=extra), dtype=np.float64)

    exact = _closed_form_moments(exact_fn, families, cfg, seed, draw)
    exact_mean, exact_std, exact_samples = exact.mean, exact.std, exact.samples
    space_axes = tuple(range(2, exact_mean.ndim))
    pce_mean = np.asarray(fields["mean"])[:, t_index]
    pce_std = np.asarray(fields["std"])[:, t_index]

    def per_time(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
        diff = np.sqrt(np.sum((estimate - truth) ** 2, axis=(0, *space_axes)))
        return diff / np.maximum(np.sqrt(np.sum(truth**2, axis=(0, *space_axes))), 1e-300)

    mean_rel_t, std_rel_t = per_time(pce_mean, exact_mean), per_time(pce_std, exact_std)
    noise = float(np.linalg.norm(exact_std) / np.sqrt(exact_samples)
                  / np.linalg.norm(exact_mean))

    mc_grid, index = strided_grid(grid, dict(cfg.mc_stride))
    compared = [i for i, c in enumerate(pde_case.components)
                if (c in cfg.mc_components if cfg.mc_components else c != "p")]

    def pinn_fn(xi: np.ndarray) -> np.ndarray:
        return surrogate.evaluate(mc_grid, np.asarray(xi).reshape(len(xi), m))[:, compared]

    checkpoint = (checkpoints or {}).get("pinn")
    start = time.perf_counter()
    pinn_mc_fn, pinn_evaluation = multi_monte_carlo_function(
        pinn_fn, families, cfg, seed + CHECK_SEED_OFFSET, "PINN")
    pinn_interpolant_seconds = time.perf_counter() - start
    pinn_runs = run_monte_carlo(
        pinn_mc_fn, int(cfg.mc_samples), [seed + k for k in range(int(cfg.mc_seeds))], chunk,
        family=_family_label(families), progress=progress, label="Monte Carlo (PINN, M > 1)",
        checkpoint=None if checkpoint is None else checkpoint[0],
        checkpoint_key="" if checkpoint is None else checkpoint[1], sampler=draw, dim=m)
    pce_mean_mc = subsample(np.asarray(fields["mean"])[compared], index)
    pce_std_mc = subsample(np.asarray(fields["std"])[compared], index)
    comparison = compare_moments(pce_mean_mc, pce_std_mc, pinn_runs)
    return MultiParameterValidation(
        case=case, nodes=nodes, node_abs_l2=node_abs, node_rel_l2=node_rel, times=t[t_index],
        exact_mean=exact_mean, exact_std=exact_std, mean_rel_t=mean_rel_t,
        std_rel_t=std_rel_t, exact_mean_noise=noise, exact_samples=exact_samples,
        mc_grid=mc_grid, pce_mean_mc=pce_mean_mc, pce_std_mc=pce_std_mc,
        pinn_means=pinn_runs.means, pinn_stds=pinn_runs.stds, mc_seeds=pinn_runs.seeds,
        mc_mean_rel=comparison.mean_rel, mc_std_rel=comparison.std_rel,
        mc_mean_noise=comparison.mean_noise,
        seconds={"mc_pinn": pinn_runs.seconds, "mc_reference": exact.seconds,
                 "mc_pinn_interpolant": pinn_interpolant_seconds,
                 "mc_reference_interpolant": exact.interpolant_seconds},
        parameter_names=tuple(p.name for p in parameters),
        evaluations={"pinn": pinn_evaluation, "reference": exact.evaluation})


@dataclass(frozen=True)
class _ClosedFormMoments:
    """The closed form's pooled Monte Carlo moments ``(n_comp, n_times, *space)``."""

    mean: np.ndarray
    std: np.ndarray
    samples: int
    evaluation: TensorEvaluation
    interpolant_seconds: float
    seconds: float


def _closed_form_moments(exact_fn: FieldFunction, families: Sequence[str],
                         cfg: ValidationSettings, seed: int,
                         draw: Callable[[np.random.Generator, tuple[int, ...]], np.ndarray]
                         ) -> _ClosedFormMoments:
    """``mc_seeds`` runs of ``mc_samples`` draws (seeds seed + EXACT_SEED_OFFSET, ...) of
    ``exact_fn`` (ξ ``(b, M)`` -> ``(b, n_comp, n_times, *space)``), through its interpolant
    where ``cfg`` asks for one, pooled: the mean of the run means, and the mean of the run
    variances plus the spread of the run means (equal-size runs)."""
    from pinnpce.solvers import monte_carlo_moments

    start = time.perf_counter()
    exact_mc_fn, evaluation = multi_monte_carlo_function(
        exact_fn, families, cfg, seed + CHECK_SEED_OFFSET + 1, "closed form")
    interpolant_seconds = time.perf_counter() - start
    start = time.perf_counter()
    seeds = [seed + EXACT_SEED_OFFSET + k for k in range(int(cfg.mc_seeds))]
    runs = [monte_carlo_moments(exact_mc_fn, int(cfg.mc_samples), s, int(cfg.mc_chunk),
                                family=draw, dim=len(families)) for s in seeds]
    mean = np.mean([r.mean for r in runs], axis=0)
    var = np.mean([r.var for r in runs], axis=0) + np.var([r.mean for r in runs], axis=0)
    return _ClosedFormMoments(mean, np.sqrt(var), int(cfg.mc_samples) * len(seeds), evaluation,
                              interpolant_seconds, time.perf_counter() - start)


def _family_label(families: list[str]) -> str:
    """The checkpoint key's family part for several families (``"legendre*legendre"``)."""
    return "*".join(families)
