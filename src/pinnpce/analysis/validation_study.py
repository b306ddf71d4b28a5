"""The numerics of the ``validate`` stage: PINN vs reference, PCE vs Monte Carlo, error budget.

Paper section "Error Analysis and Convergence": Assumption assume:pinn_accuracy (E_p),
Theorem lem:pce_truncation (eq. total_error_simplified), Corollary
cor:pinn_pce_l1_error, and the PCE-vs-Monte-Carlo check of fig:NS_pce_validation.
:func:`validate_surrogate` takes the settings (:class:`ValidationSettings`), the trained
surrogate, the node fields of ``fields.h5`` and ``reference.h5`` as arrays and the
reference solver's settings, and returns a :class:`ValidationResult`: every dataset,
attribute and metric of the stage (their definitions: :mod:`pinnpce.stages.validate`).
The pieces are their own functions and dataclasses: :func:`node_accuracy`
(:class:`NodeAccuracy`), :func:`moment_accuracy` (:class:`MomentAccuracy`),
:func:`monte_carlo_check` (:class:`MonteCarloCheck`), :func:`budget_terms`
(:class:`BudgetTerms`).

The Monte Carlo runs (``mc_samples`` × ``mc_seeds`` draws of ξ per model) evaluate, by
default (``validate.mc_evaluation: interpolant``), each model's Chebyshev interpolant in
ξ (:func:`monte_carlo_function`, :mod:`pinnpce.analysis.xi_interpolation`): N + 1 ≤ 257
model evaluations instead of one per draw, the same draws, and values that agree with
the model to the measured ``max_deviation`` (≤ 1e-12 of max |w|; the paper-config runs:
4e-15 to 3e-14). Profiled with ``mc_evaluation: direct`` (paper config, one seed, one
thread), the per-draw network evaluation was 78-86 % of the stage for Burgers and KdV
and 58 % for NS, whose fine-rule evaluation (15 nodes on the full grid, pressure gauge
included) took another 39 %.

Shapes: N_s Gauss nodes, N_f fine-rule nodes, fields ``(n_comp, nt, *space)`` on the
output grid; node arrays ``(N, n_comp, nt, *space)``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.analysis.coefficient_decay import (
    aliasing_safe,
    coefficient_norms_by_degree,
    fit_algebraic_decay,
    fit_geometric_decay,
)
from pinnpce.analysis.error_budget import (
    ErrorBudget,
    bound_verdict,
    budget_table,
    evaluate_expansion,
    measured_surrogate_error,
    node_errors,
    pinn_projection_error,
    projection_weight_constants,
    quadrature_coefficient_errors,
    quadrature_refinement,
    truncation_fit_bound,
    truncation_tail,
)
from pinnpce.analysis.field_functions import (
    reference_field_function,
    strided_grid,
    subsample,
    surrogate_components_function,
)
from pinnpce.analysis.mc_validation import (
    MonteCarloComparison,
    MonteCarloRuns,
    compare_moments,
    run_monte_carlo,
)
from pinnpce.analysis.settings import ValidationSettings
from pinnpce.analysis.spacetime_norms import (
    NORM_DESCRIPTION,
    domain_measure,
    per_time_relative_error,
    spacetime_weights,
)
from pinnpce.analysis.stage_support import case_components
from pinnpce.analysis.xi_interpolation import CHECK_DRAWS, chebyshev_interpolant
from pinnpce.pdes.base import AmplitudeMode

__all__ = [
    "ROUNDOFF",
    "BudgetTerms",
    "MomentAccuracy",
    "MonteCarloCheck",
    "MonteCarloEvaluation",
    "NodeAccuracy",
    "ValidationResult",
    "budget_terms",
    "moment_accuracy",
    "monte_carlo_check",
    "monte_carlo_function",
    "node_accuracy",
    "validate_surrogate",
]

#: Coefficient norms / quadrature errors at or below ROUNDOFF × ‖c_0‖ are round-off of the
#: Gauss sums: left out of the fitted rates.
ROUNDOFF = 1e-12
#: The seed offset of the interpolants' check draws (:data:`CHECK_DRAWS` of them, seeded by
#: the stage seed + CHECK_SEED_OFFSET; the PINN runs use seed.., the reference seed+1000..).
CHECK_SEED_OFFSET = 2000

FieldFunction = Callable[[np.ndarray], np.ndarray]


def _space_weight(grid: Mapping[str, np.ndarray], names: Sequence[str]) -> float:
    """Π Δx_i of the periodic trapezoid rule (it cancels in per-time ratios)."""
    return float(np.prod([grid[n][1] - grid[n][0] for n in names]))


def _time_label(when: float) -> str:
    """``1.5`` -> ``"1p5"`` (the metric-key spelling of a report time)."""
    return f"{float(when):g}".replace(".", "p")


# --------------------------------------------------------------------------- E_p

@dataclass(frozen=True)
class NodeAccuracy:
    """PINN against the reference at the N_s Gauss nodes and the N_f fine-rule nodes.

    Attributes:
        nodes ``(N_s, 1)``, abs_l2, rel_l2 ``(N_s,)`` (‖e‖_{L²(D)}, and over ‖w‖), rel_l2_t
        ``(N_s, nt)`` (per time, L²(Ω)); fine_nodes ``(N_f, 1)``, fine_abs_l2, fine_rel_l2
        ``(N_f,)``; component_Ep: E_p of each component alone (name -> value).
    """

    nodes: np.ndarray
    abs_l2: np.ndarray
    rel_l2: np.ndarray
    rel_l2_t: np.ndarray
    fine_nodes: np.ndarray
    fine_abs_l2: np.ndarray
    fine_rel_l2: np.ndarray
    component_Ep: dict[str, float]

    def datasets(self) -> dict[str, np.ndarray]:
        """The node arrays by dataset name (shapes as in the attributes, e.g. ``(N_s,)``)."""
        return {"nodes": self.nodes, "node_abs_l2": self.abs_l2, "node_rel_l2": self.rel_l2,
                "node_rel_l2_t": self.rel_l2_t, "validation_nodes": self.fine_nodes,
                "validation_abs_l2": self.fine_abs_l2, "validation_rel_l2": self.fine_rel_l2}

    def metrics(self, case: str) -> dict[str, float]:
        out = {f"{case}.pinn.Ep_{name}": value for name, value in self.component_Ep.items()}
        return out | {f"{case}.pinn.Ep": float(self.abs_l2.max()),
                      f"{case}.pinn.Ep_rel": float(self.rel_l2.max()),
                      f"{case}.pinn.Ep_validation": float(self.fine_abs_l2.max()),
                      f"{case}.pinn.val_rel_l2": float(self.fine_rel_l2.max())}


def node_accuracy(rule: pce.QuadratureRule, fine: pce.QuadratureRule, pinn_nodes: np.ndarray,
                  reference_nodes: np.ndarray, pinn_fine: np.ndarray, reference_fine: np.ndarray,
                  weights: np.ndarray, space_weight: float,
                  all_pinn_nodes: np.ndarray, all_reference_nodes: np.ndarray,
                  components: Sequence[int], names: Sequence[str]) -> NodeAccuracy:
    """E_p and its per-time, per-component and fine-rule versions (Assumption
    assume:pinn_accuracy).

    Args:
        rule, fine: the N_s-node and N_f-node Gauss rules.
        pinn_nodes, reference_nodes: ``(N_s, n_sel, nt, *space)`` (selected components).
        pinn_fine, reference_fine: ``(N_f, n_sel, nt, *space)``.
        weights: ``(nt, *space)`` :func:`spacetime_weights` of the grid; space_weight: Π Δx_i.
        all_pinn_nodes, all_reference_nodes: ``(N_s, n_comp, nt, *space)``, every component.
        components, names: indices and names of the selected components.
    """
    node_abs, node_rel = node_errors(reference_nodes, pinn_nodes, weights)
    val_abs, val_rel = node_errors(reference_fine, pinn_fine, weights)
    per_time = np.stack([per_time_relative_error(p, r, space_weight)
                         for p, r in zip(pinn_nodes, reference_nodes, strict=True)])
    component_Ep = {}
    for i, name in zip(components, names, strict=True):
        per_component = node_errors(all_reference_nodes[:, [i]], all_pinn_nodes[:, [i]],
                                    weights)[0]
        component_Ep[name] = float(per_component.max())
    return NodeAccuracy(rule.nodes, node_abs, node_rel, per_time, fine.nodes, val_abs, val_rel,
                        component_Ep)


# --------------------------------------------------------------------------- PCE moments

@dataclass(frozen=True)
class MomentAccuracy:
    """PINN-PCE mean/std against the reference moments by the fine rule, per output time.

    Attributes:
        mean_rel_l2_t, std_rel_l2_t: ``(nt,)`` ‖m̂(t) − m(t)‖_{L²(Ω)}/‖m(t)‖ (NaN where the
            reference norm is below the skip level); at: ``{label: (mean, std)}`` at the
            report times; late_max: ``{"mean"|"std": max over t >= the first report time}``
            and its label ``late_label`` (None without report times).
    """

    mean_rel_l2_t: np.ndarray
    std_rel_l2_t: np.ndarray
    at: dict[str, tuple[float, float]]
    late_max: dict[str, float]
    late_label: str | None

    def datasets(self) -> dict[str, np.ndarray]:
        """The per-time errors by dataset name, each ``(nt,)``."""
        return {"mean_rel_l2_t": self.mean_rel_l2_t, "std_rel_l2_t": self.std_rel_l2_t}

    def metrics(self, case: str) -> dict[str, float]:
        out = {f"{case}.pce.mean_rel_l2_max": float(np.nanmax(self.mean_rel_l2_t)),
               f"{case}.pce.std_rel_l2_max": float(np.nanmax(self.std_rel_l2_t))}
        for label, (mean, std) in self.at.items():
            out[f"{case}.pce.mean_rel_l2_at_t{label}"] = mean
            out[f"{case}.pce.std_rel_l2_at_t{label}"] = std
        for name, value in self.late_max.items():
            out[f"{case}.pce.{name}_rel_l2_max_from_t{self.late_label}"] = value
        return out


def moment_accuracy(pce_mean: np.ndarray, pce_std: np.ndarray, true_mean: np.ndarray,
                    true_std: np.ndarray, t: np.ndarray, space_weight: float,
                    settings: ValidationSettings) -> MomentAccuracy:
    """Per-time relative errors of the PCE moments ``(n_sel, nt, *space)`` against the
    reference moments of the same shape; std times below ``settings.std_floor`` × max are
    skipped; report times ``settings.times`` (nearest output time).

    Args:
        pce_mean, pce_std: ``(n_sel, nt, *space)`` PINN-PCE moments.
        true_mean, true_std: ``(n_sel, nt, *space)`` reference moments.
        t: ``(nt,)`` output times; space_weight: Π Δx_i.
    """
    mean_t = per_time_relative_error(pce_mean, true_mean, space_weight)
    std_t = per_time_relative_error(pce_std, true_std, space_weight,
                                    skip=float(settings.std_floor))
    at: dict[str, tuple[float, float]] = {}
    for when in settings.times or []:
        i = int(np.argmin(np.abs(t - float(when))))
        at[_time_label(when)] = (float(mean_t[i]), float(std_t[i]))
    late_max: dict[str, float] = {}
    late_label = None
    if settings.times:
        first = min(float(when) for when in settings.times)
        late_label = _time_label(first)
        late = t >= first - 1e-9 * max(1.0, abs(first))
        for name, per_time in (("mean", mean_t), ("std", std_t)):
            values = per_time[late]
            late_max[name] = (float(np.nanmax(values)) if np.any(np.isfinite(values))
                              else float("nan"))
    return MomentAccuracy(mean_t, std_t, at, late_max, late_label)


# --------------------------------------------------------------------------- Monte Carlo

def _per_time_discrepancy(estimate: np.ndarray, runs: np.ndarray) -> np.ndarray:
    """Per seed and time: ‖est(t) − run(t)‖₂ / ‖run(t)‖₂ over components × space.

    ``estimate (n_comp, nt, *space)``, ``runs (S, n_comp, nt, *space)`` -> ``(S, nt)``.
    """
    return np.stack([per_time_relative_error(estimate, run, 1.0) for run in runs])


def _with_amplitude(field_fn: FieldFunction, sub_grid: Mapping[str, np.ndarray],
                    velocity: list[int], case: AmplitudeMode) -> FieldFunction:
    """ξ -> concatenated [fields.ravel(), A(t)] per sample (one evaluation, both moments)."""

    def fn(xi: np.ndarray) -> np.ndarray:
        values = field_fn(xi)
        amplitude = case.mode_amplitude(values[:, velocity], sub_grid)
        return np.concatenate([values.reshape(len(values), -1), amplitude], axis=1)

    return fn


def _split_runs(runs: MonteCarloRuns, field_shape: tuple[int, ...], nt: int
                ) -> tuple[MonteCarloRuns, np.ndarray, np.ndarray]:
    """The field runs and the amplitude means/stds ``(S, nt)`` of :func:`_with_amplitude` runs."""
    size = int(np.prod(field_shape))
    fields = MonteCarloRuns(runs.means[:, :size].reshape(-1, *field_shape),
                            runs.stds[:, :size].reshape(-1, *field_shape), runs.seeds,
                            runs.n_samples, runs.seconds)
    return fields, runs.means[:, size:size + nt], runs.stds[:, size:size + nt]


def _amplitude_moments(coefficients: np.ndarray, grid: Mapping[str, np.ndarray],
                       velocity: list[int], case: AmplitudeMode
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of A(t) from PCE coefficients ``(N_P, n_comp, nt, *space)`` (A is linear)."""
    a = case.mode_amplitude(coefficients[:, velocity], grid)  # (N_P, nt)
    return a[0], np.sqrt(np.sum(a[1:] ** 2, axis=0))


@dataclass(frozen=True)
class MonteCarloEvaluation:
    """How the Monte Carlo runs evaluated a model at the draws of ξ.

    Attributes:
        method: ``"interpolant"`` (its Chebyshev interpolant in ξ,
            :mod:`pinnpce.analysis.xi_interpolation`) or ``"direct"``.
        degree: the interpolant's degree N; max_deviation: its measured max |p_N − w| /
            max |w| at :data:`CHECK_DRAWS` independent draws; model_evaluations: the
            model's evaluations it took (N + 1 + the check draws). None for ``direct``.
    """

    method: str
    degree: int | None = None
    max_deviation: float | None = None
    model_evaluations: int | None = None

    def metrics(self, case: str, label: str) -> dict[str, float]:
        """``<case>.validate.mc_<label>_interpolation_degree`` / ``_deviation`` (interpolant)."""
        if self.method != "interpolant":
            return {}
        g = f"{case}.validate.mc_{label}_interpolation_"
        return {g + "degree": float(self.degree), g + "deviation": float(self.max_deviation)}

    def describe(self) -> str:
        if self.method != "interpolant":
            return "direct: every draw evaluated by the model"
        return (f"Chebyshev interpolant in xi of degree {self.degree} ({self.model_evaluations} "
                f"model evaluations), max deviation {self.max_deviation:.2e} of max |w| from "
                f"the model at {CHECK_DRAWS} independent draws")


def monte_carlo_function(fn: FieldFunction, family: str, settings: ValidationSettings,
                         check_seed: int, label: str
                         ) -> tuple[FieldFunction, MonteCarloEvaluation]:
    """The field function the Monte Carlo runs of one model evaluate, and how.

    With ``settings.mc_evaluation == "interpolant"`` and a bounded support of ξ's
    ``family``: the Chebyshev interpolant of ``fn`` (:func:`chebyshev_interpolant`,
    tolerance 1e-12), checked against ``fn`` itself at :data:`CHECK_DRAWS` draws of the
    family's sampler seeded ``check_seed``; otherwise, or when it does not converge by
    degree 256 (logged), ``fn`` itself. The Monte Carlo draws are the same either way.

    Args:
        fn: ξ ``(b, 1)`` -> ``(b, *field)``, the model on the Monte Carlo grid.
        label: ``"pinn"`` or ``"reference"`` (messages).

    Returns:
        ``(field function, how it evaluates the model)``.
    """
    if settings.mc_evaluation == "direct":
        return fn, MonteCarloEvaluation("direct")
    distribution = pce.get_family(family)
    low, high = (float(v) for v in distribution.support)
    if not (np.isfinite(low) and np.isfinite(high)):
        return fn, MonteCarloEvaluation("direct")
    check_xi = distribution.sampler(np.random.default_rng(check_seed), (CHECK_DRAWS, 1))
    interpolant = chebyshev_interpolant(fn, low, high, check_xi)
    if interpolant is None:
        logging.getLogger("pinnpce").warning(
            "validate: the %s's Chebyshev interpolant in xi did not reach 1e-12 by degree 256;"
            " its Monte Carlo evaluates it directly", label)
        return fn, MonteCarloEvaluation("direct")
    return interpolant, MonteCarloEvaluation("interpolant", interpolant.degree,
                                             interpolant.max_deviation,
                                             interpolant.evaluations)


@dataclass(frozen=True)
class MonteCarloCheck:
    """PCE moments against seeded Monte Carlo of one model (the PINN, or the reference).

    Attributes:
        label: ``"pinn"`` or ``"reference"``.
        pce_mean, pce_std: ``(n_sel, nt_mc, *space_mc)`` the PCE moments on the MC grid.
        runs: the Monte Carlo runs (means/stds ``(S, n_sel, nt_mc, *space_mc)``).
        comparison: the discrepancies per seed.
        amplitude: for an :class:`AmplitudeMode` case, ``{"pce_mean", "pce_std" (nt_mc,),
            "mc_mean", "mc_std" (S, nt_mc)}`` and its comparison; else empty / None.
    """

    label: str
    pce_mean: np.ndarray
    pce_std: np.ndarray
    runs: MonteCarloRuns
    comparison: MonteCarloComparison
    amplitude: dict[str, np.ndarray] = field(default_factory=dict)
    amplitude_comparison: MonteCarloComparison | None = None
    evaluation: MonteCarloEvaluation = MonteCarloEvaluation("direct")

    @property
    def tag(self) -> str:
        return "" if self.label == "pinn" else "reference_"

    def datasets(self, amplitude_t: np.ndarray | None) -> dict[str, np.ndarray]:
        """The Monte Carlo arrays by dataset name, e.g. ``(n_sel, nt_mc, *space_mc)``.

        Shapes as in the attributes; ``amplitude_t``: ``(nt_mc,)`` the Monte Carlo times,
        written with the amplitude (None: not written).
        """
        tag = self.tag
        out = {f"mc_{tag}pce_mean": self.pce_mean, f"mc_{tag}pce_std": self.pce_std,
               f"mc_{self.label}_mean": self.runs.means, f"mc_{self.label}_std": self.runs.stds,
               f"mc_{tag}mean_rel": self.comparison.mean_rel,
               f"mc_{tag}std_rel": self.comparison.std_rel}
        if self.label == "pinn":
            out["mc_mean_rel_t"] = _per_time_discrepancy(self.pce_mean, self.runs.means)
            out["mc_std_rel_t"] = _per_time_discrepancy(self.pce_std, self.runs.stds)
        if self.amplitude:
            a = self.amplitude
            out |= {f"{tag}amplitude_pce_mean": a["pce_mean"],
                    f"{tag}amplitude_pce_std": a["pce_std"],
                    f"{tag}amplitude_mc_mean": a["mc_mean"].mean(axis=0),
                    f"{tag}amplitude_mc_std": a["mc_std"].mean(axis=0),
                    f"{tag}amplitude_mc_mean_runs": a["mc_mean"],
                    f"{tag}amplitude_mc_std_runs": a["mc_std"]}
            if amplitude_t is not None:
                out["amplitude_t"] = amplitude_t
        return out

    def attrs(self) -> dict[str, Any]:
        return {f"mc_{self.tag}mean_rel": float(np.mean(self.comparison.mean_rel)),
                f"mc_{self.tag}std_rel": float(np.mean(self.comparison.std_rel)),
                f"mc_{self.label}_evaluation": self.evaluation.describe()}

    def metrics(self, case: str) -> dict[str, float]:
        group = f"{case}.mc.{self.tag}"
        out = {f"{case}.validate.mc_{self.label}_seconds": self.runs.seconds}
        out |= self.evaluation.metrics(case, self.label)
        if self.amplitude_comparison is None:
            return out | self.comparison.summary(group)
        out |= self.amplitude_comparison.summary(group)
        return out | {k: v for k, v in self.comparison.summary(group + "field_").items()
                      if not k.endswith("mean_noise")}


def monte_carlo_check(label: str, field_fn: FieldFunction, pce_mean: np.ndarray,
                      pce_std: np.ndarray, coefficients: np.ndarray,
                      seeds: Sequence[int], n_samples: int, chunk: int, family: str,
                      sub_grid: Mapping[str, np.ndarray], index: tuple[np.ndarray, ...],
                      components: Sequence[int], velocity: list[int], case: Any,
                      checkpoint: Path | None = None, checkpoint_key: str = "",
                      progress: bool = False, name: str = "",
                      evaluation: MonteCarloEvaluation | None = None) -> MonteCarloCheck:
    """Seeded Monte Carlo of ``field_fn`` (ξ ``(b, 1)`` -> ``(b, n_sel, nt_mc, *space_mc)``
    on ``sub_grid``) against the PCE moments.

    Args:
        pce_mean, pce_std: ``(n_comp, nt, *space)`` on the output grid (subsampled here).
        coefficients: ``(N_P, n_comp, nt, *space)`` the PCE coefficients (the amplitude's
            moments for an :class:`AmplitudeMode` case with ``velocity``).
        seeds, n_samples, chunk, family: the runs (:func:`run_monte_carlo`).
        sub_grid, index: the Monte Carlo grid ``{"t": (nt_mc,), "x": (nx_mc,)[, "y": (ny_mc,)]}``
            and its indices ``((nt_mc,), (nx_mc,)[, (ny_mc,)])`` (:func:`strided_grid`).
        components: the component indices compared; velocity: positions of the mode
            components among them (empty: no amplitude).
        checkpoint, checkpoint_key: resume finished runs (:func:`run_monte_carlo`).
        evaluation: how ``field_fn`` evaluates the model (recorded in the result).
    """
    evaluation = evaluation or MonteCarloEvaluation("direct")
    comp = list(components)
    m_hat = subsample(pce_mean[comp], index)
    s_hat = subsample(pce_std[comp], index)
    options = {"progress": progress, "label": f"validate {name} MC {label}",
               "checkpoint": checkpoint, "checkpoint_key": checkpoint_key}
    if velocity:
        shape = (len(comp), *(len(sub_grid[k]) for k in sub_grid))
        runs_all = run_monte_carlo(_with_amplitude(field_fn, sub_grid, velocity, case),
                                   n_samples, seeds, chunk, family, **options)
        runs, a_mean, a_std = _split_runs(runs_all, shape, len(sub_grid["t"]))
    else:
        runs = run_monte_carlo(field_fn, n_samples, seeds, chunk, family, **options)
    comparison = compare_moments(m_hat, s_hat, runs)
    if not velocity:
        return MonteCarloCheck(label, m_hat, s_hat, runs, comparison, evaluation=evaluation)
    pa_mean, pa_std = _amplitude_moments(subsample(coefficients[:, comp], index), sub_grid,
                                         velocity, case)
    amplitude_runs = MonteCarloRuns(a_mean[:, None], a_std[:, None], runs.seeds, n_samples,
                                    runs.seconds)
    return MonteCarloCheck(
        label, m_hat, s_hat, runs, comparison,
        {"pce_mean": pa_mean, "pce_std": pa_std, "mc_mean": a_mean, "mc_std": a_std},
        compare_moments(pa_mean[None], pa_std[None], amplitude_runs), evaluation)


# --------------------------------------------------------------------------- error budget

@dataclass(frozen=True)
class BudgetTerms:
    """The error budget and the arrays behind it.

    Attributes:
        budget: every term of eq. total_error_simplified (:class:`ErrorBudget`).
        extra: ``budget_degree``, ``budget_reference_degree_norms (K+1,)``,
            ``budget_truncation_by_order (K,)``, ``budget_quadrature_*`` (the N_s sweep),
            ``budget_geometric_rate`` (0-d).
    """

    budget: ErrorBudget
    extra: dict[str, np.ndarray]

    def metrics(self, case: str, order: int, n_nodes: int) -> dict[str, float]:
        budget = self.budget
        b = f"{case}.budget."
        out = {b + k: v for k, v in budget.as_dict().items()}
        return out | {
            b + "epsilon_P": budget.bound,
            b + "bound_holds": float(budget.bound >= budget.measured),
            b + "bound_paper_holds": float(budget.bound_paper >= budget.measured),
            b + "l1_bound_holds": float(budget.l1_bound >= budget.measured_l1),
            b + "bound_ratio": (budget.bound / budget.measured if budget.measured > 0
                                else float("nan")),
            f"{case}.assume.aliasing_safe": float(aliasing_safe(order, n_nodes)),
            f"{case}.assume.r": budget.r,
            f"{case}.assume.geometric_rate": float(self.extra["budget_geometric_rate"]),
        }

    def datasets(self) -> dict[str, np.ndarray]:
        """The budget terms (each ``()``) and the extra arrays (shapes in the attributes)."""
        return {f"budget_{k}": np.asarray(v) for k, v in self.budget.as_dict().items()} | self.extra


def _rows_of(basis: pce.Basis, larger: pce.Basis) -> np.ndarray:
    """Row of each multi-index of ``basis`` in ``larger`` (both total-degree sets)."""
    position = {tuple(a): i for i, a in enumerate(np.asarray(larger.multi_indices))}
    return np.array([position[tuple(a)] for a in np.asarray(basis.multi_indices)])


def budget_terms(grid: Mapping[str, np.ndarray], weights: np.ndarray, family: str, order: int,
                 rule: pce.QuadratureRule, basis: pce.Basis, fine: pce.QuadratureRule,
                 exact: pce.PolynomialChaos, fine_basis: pce.Basis, reference_nodes: np.ndarray,
                 pinn_nodes: np.ndarray, reference_fine: np.ndarray,
                 surrogate_coefficients: np.ndarray, reference_fn: FieldFunction,
                 settings: ValidationSettings) -> BudgetTerms:
    """Every term of eq. total_error_simplified (see :mod:`pinnpce.analysis.error_budget`).

    Args:
        grid: ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}`` the output grid; weights
            ``(nt, *space)`` its :func:`spacetime_weights`.
        exact: the reference's projection on ``fine_basis`` by the fine rule.
        reference_nodes, pinn_nodes: ``(N_s, n_sel, nt, *space)``; reference_fine
            ``(N_f, n_sel, nt, *space)``; surrogate_coefficients ``(N_P, n_sel, nt, *space)``.
        reference_fn: ξ ``(n, 1)`` -> reference ``(n, n_sel, nt, *space)`` (the N_s sweep).
    """
    exact_coefficients = np.asarray(exact.coefficients)
    degrees, norms = coefficient_norms_by_degree(exact_coefficients, fine_basis, weights)
    resolved = np.where(norms > ROUNDOFF * norms[0], norms, 0.0)
    min_degree = int(settings.fit_min_degree)
    algebraic = fit_algebraic_decay(degrees, resolved, min_degree)
    geometric = fit_geometric_decay(degrees, resolved, min_degree)
    truncation = truncation_tail(norms, order)
    truncation_fit, c_r = truncation_fit_bound(norms, order, algebraic.rate)
    rows = _rows_of(basis, fine_basis)
    exact_p = exact_coefficients[rows]
    per_alpha = quadrature_coefficient_errors(exact_p, reference_nodes, rule, basis, weights)
    sweep = sorted({*map(int, settings.quadrature_sweep), rule.n_nodes})
    refinement = quadrature_refinement(
        reference_fn, lambda n: pce.gauss_rule([family], n=n), sweep, exact_p, basis, weights,
        floor=ROUNDOFF * float(norms[0]))
    m_alpha, lam = projection_weight_constants(rule, basis)
    e_p = float(node_errors(reference_nodes, pinn_nodes, weights)[0].max())
    projection = pinn_projection_error(reference_nodes, pinn_nodes, rule, basis, weights)
    measured, measured_l1, reference_norm, coefficient_error = _measured_surrogate_errors(
        reference_fine, surrogate_coefficients, exact_p, basis, fine, weights, truncation)
    budget = ErrorBudget.assemble(
        order=order, n_nodes=rule.n_nodes, n_terms=len(basis), truncation=truncation,
        truncation_fit=truncation_fit, c_r=c_r, r=algebraic.rate, refinement=refinement,
        quadrature_max=float(per_alpha.max()),
        quadrature_total=float(np.sqrt(np.sum(per_alpha**2))), Ep=e_p, M_alpha=m_alpha,
        Lambda=lam, pinn_projection=projection, measured=measured,
        measured_coefficients=float(coefficient_error), reference_norm=reference_norm,
        measured_l1=measured_l1, domain_measure=domain_measure(grid))
    return BudgetTerms(budget, _budget_datasets(degrees, norms, refinement, geometric.rate))


def _measured_surrogate_errors(
    reference_fine: np.ndarray, surrogate_coefficients: np.ndarray, exact_p: np.ndarray,
    basis: pce.Basis, fine: pce.QuadratureRule, weights: np.ndarray, truncation: float,
) -> tuple[float, float, float, float]:
    """``(measured, measured_l1, reference_norm, measured_coefficients)``: the surrogate
    expansion ``surrogate_coefficients (N_P, n_sel, nt, *space)`` against the reference
    ``reference_fine (N_f, n_sel, nt, *space)`` at the fine rule's nodes
    (:func:`~pinnpce.analysis.error_budget.measured_surrogate_error`), and the coefficient
    error sqrt(truncation² + Σ_α ‖c_α − ĉ_α‖²) against the reference's coefficients
    ``exact_p`` (same shape as the surrogate's; ``weights (nt, *space)``)."""
    surrogate_fine = evaluate_expansion(surrogate_coefficients, basis, fine.nodes)
    measured, measured_l1, reference_norm = measured_surrogate_error(
        reference_fine, surrogate_fine, fine, weights)
    coefficient_error = np.sqrt(truncation**2 + np.sum(
        np.sum((exact_p - surrogate_coefficients) ** 2 * weights,
               axis=tuple(range(1, exact_p.ndim)))))
    return measured, measured_l1, reference_norm, coefficient_error


def _budget_datasets(degrees: np.ndarray, norms: np.ndarray, refinement: Any,
                     geometric_rate: float) -> dict[str, np.ndarray]:
    """The budget's arrays for ``validation.h5``: the reference's coefficient norms
    ``norms (n_deg,)`` per degree ``degrees (n_deg,)``, the truncation tail per order, the
    quadrature refinement sweep and the geometric decay rate."""
    return {
        "budget_degree": degrees, "budget_reference_degree_norms": norms,
        "budget_truncation_by_order": np.array([truncation_tail(norms, p)
                                                for p in range(len(norms) - 1)]),
        "budget_quadrature_n_nodes": refinement.n_nodes,
        "budget_quadrature_max_error": refinement.max_error,
        "budget_quadrature_total_error": refinement.total_error,
        "budget_geometric_rate": np.asarray(geometric_rate),
    }


# --------------------------------------------------------------------------- the whole check

@dataclass(frozen=True)
class ValidationResult:
    """Everything the validate stage writes (definitions: :mod:`pinnpce.stages.validate`).

    Attributes:
        case: the case name (metric keys ``<case>.<group>.<name>``).
        nodes, moments, monte_carlo (``{"pinn", "reference"}``), budget: the pieces.
        grid, sub_grid: the output grid and the Monte Carlo grid; seeds: the PINN runs'.
        info: the attributes that describe the run (order, nodes, samples, components).
        mc_seconds: wall time of the Monte Carlo part.
    """

    case: str
    nodes: NodeAccuracy
    moments: MomentAccuracy
    monte_carlo: dict[str, MonteCarloCheck]
    budget: BudgetTerms
    grid: dict[str, np.ndarray]
    sub_grid: dict[str, np.ndarray]
    seeds: np.ndarray
    info: dict[str, Any]
    mc_seconds: float

    def metrics(self) -> dict[str, float]:
        """Every metric except the stage's own wall time ``validate.seconds``."""
        case = self.case
        out = self.nodes.metrics(case) | self.moments.metrics(case)
        for check in self.monte_carlo.values():
            out |= check.metrics(case)
        out[f"{case}.validate.mc_seconds"] = self.mc_seconds
        return out | self.budget.metrics(case, self.info["order"], self.info["n_nodes"])

    def datasets(self) -> dict[str, np.ndarray]:
        """Every dataset of ``validation.h5``: the grid axes (``(nt,)``, ``(nx,)``, ...) and the
        arrays of the pieces (shapes in their classes)."""
        out: dict[str, np.ndarray] = {k: np.asarray(v) for k, v in self.grid.items()}
        out |= self.nodes.datasets() | self.moments.datasets()
        out |= {f"mc_{k}": np.asarray(v) for k, v in self.sub_grid.items()}
        out["mc_seeds"] = np.asarray(self.seeds)
        for check in self.monte_carlo.values():
            out |= check.datasets(self.sub_grid["t"])
        return out | self.budget.datasets()

    def attrs(self) -> dict[str, Any]:
        """Every attribute of ``validation.h5``."""
        budget = self.budget.budget
        out: dict[str, Any] = {}
        for check in self.monte_carlo.values():
            out |= check.attrs()
        return out | {
            "case": self.case, "epsilon_P": budget.bound,
            "epsilon_P_rms": budget.bound / np.sqrt(budget.domain_measure),
            "epsilon_P_measured": budget.measured, "budget": budget.as_dict(),
            "verdict": bound_verdict(budget), "budget_table": budget_table(budget, self.case),
            "norm": NORM_DESCRIPTION, **self.info}


def _selected_components(field_fn: FieldFunction, comp: list[int]) -> FieldFunction:
    """``field_fn`` (ξ ``(n, 1)`` -> ``(n, n_comp, nt, *space)``) restricted to the components
    ``comp`` -> ``(n, len(comp), nt, *space)``."""
    def selected(xi: np.ndarray) -> np.ndarray:
        return field_fn(xi)[:, comp]

    return selected


def _velocity_components(case: Any, mc_names: list[str]) -> list[int]:
    """Positions in ``mc_names`` of an amplitude-mode case's velocity components (the
    amplitude is then checked too), or ``[]`` (not such a case, or not all of them
    sampled)."""
    if isinstance(case, AmplitudeMode) and set(case.mode_components) <= set(mc_names):
        return [mc_names.index(c) for c in case.mode_components]
    return []


def _mc_components(case: Any, wanted: Sequence[str] | None, where: str) -> list[int]:
    """Monte Carlo components: ``wanted``, or all but the pressure ``p`` when ``None``."""
    if wanted is None:
        return [i for i, c in enumerate(case.components) if c != "p"]
    return case_components(case, wanted, where)


def validate_surrogate(
    case: str, surrogate: Any, grid: Mapping[str, np.ndarray], settings: ValidationSettings, *,
    order: int, rule: pce.QuadratureRule, basis: pce.Basis, seed: int,
    fields: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray],
    reference_settings: Any, checkpoints: Mapping[str, tuple[Path, str]] | None = None,
    progress: bool = False,
) -> ValidationResult:
    """The whole validation of one trained surrogate (module docstring).

    Args:
        case: the case name (metric keys, messages).
        surrogate: the trained PINN (``.case``, ``.evaluate(grid, xi)``, ``.evaluate_points``).
        grid: the output grid ``{"t", "x"[, "y"]}``; settings: ``<case>.validate``.
        order, rule, basis: P, the N_s-node Gauss rule and the total-degree basis of ξ's
            family (``fields.h5`` and ``reference.h5`` are at ``rule.nodes``).
        seed: the stage seed (PINN runs seed, seed+1, ...; reference runs seed+1000, ...).
        fields: ``node_fields (N_s, n_comp, nt, *space)``, ``coefficients
            (N_P, n_comp, nt, *space)``, ``mean``, ``std`` ``(n_comp, nt, *space)``.
        reference: ``node_fields (N_s, n_comp, nt, *space)``, ``mean``, ``std``.
        reference_settings: the reference solver's settings (those of ``reference.h5``).
        checkpoints: ``{"pinn"|"reference": (npz path, key)}`` to resume Monte Carlo runs.
        progress: tqdm bars over the Monte Carlo samples.
    """
    pde_case = surrogate.case
    family = pde_case.parameter.pce_family
    fine_nodes, max_degree = int(settings.fine_nodes), int(settings.max_degree)
    comp = case_components(pde_case, settings.components, f"{case}.validate.components")
    names = [pde_case.components[i] for i in comp]
    ref_fn_full = reference_field_function(pde_case, grid, reference_settings)
    weights = spacetime_weights(grid)
    space_w = _space_weight(grid, pde_case.space_names)

    # --- PINN vs reference at the N_s nodes (E_p) and at the fine-rule nodes
    pinn_nodes = fields["node_fields"][:, comp]
    ref_nodes = reference["node_fields"][:, comp]
    fine = pce.gauss_rule([family], n=fine_nodes)
    ref_fine = ref_fn_full(fine.nodes)[:, comp]
    pinn_fine = surrogate.evaluate(grid, fine.nodes)[:, comp]
    nodes = node_accuracy(rule, fine, pinn_nodes, ref_nodes, pinn_fine, ref_fine, weights,
                          space_w, fields["node_fields"], reference["node_fields"], comp, names)

    # --- PINN-PCE moments against the reference moments (fine rule) per time
    fine_basis = pce.total_degree([family], order=max_degree)
    exact = pce.project(ref_fine, fine, fine_basis)
    moments = moment_accuracy(fields["mean"][comp], fields["std"][comp], exact.mean(),
                              exact.std(), grid["t"], space_w, settings)

    # --- PCE vs Monte Carlo (the PINN's own MC; the reference's own MC)
    mc = _monte_carlo_checks(case, surrogate, grid, settings, rule, seed, fields, reference,
                             reference_settings, checkpoints, progress)

    # --- the error budget of Theorem lem:pce_truncation
    budget = budget_terms(grid, weights, family, order, rule, basis, fine, exact, fine_basis,
                          ref_nodes, pinn_nodes, ref_fine, fields["coefficients"][:, comp],
                          _selected_components(ref_fn_full, comp), settings)
    info = {"components": names, "order": order, "n_nodes": rule.n_nodes,
            "fine_nodes": fine_nodes, "mc_samples": mc.n_samples,
            "reference_mc_samples": mc.n_reference_samples, "mc_components": mc.components}
    return ValidationResult(case, nodes, moments, mc.checks, budget, dict(grid), mc.sub_grid,
                            np.asarray(mc.seeds), info, mc.seconds)


@dataclass
class _MonteCarloRuns:
    """The PCE-vs-Monte-Carlo checks of :func:`validate_surrogate` and what describes them."""

    checks: dict[str, MonteCarloCheck]
    sub_grid: dict[str, np.ndarray]
    seeds: list[int]
    components: list[str]
    n_samples: int
    n_reference_samples: int
    seconds: float


def _monte_carlo_checks(
    case: str, surrogate: Any, grid: Mapping[str, np.ndarray], settings: ValidationSettings,
    rule: pce.QuadratureRule, seed: int, fields: Mapping[str, np.ndarray],
    reference: Mapping[str, np.ndarray], reference_settings: Any,
    checkpoints: Mapping[str, tuple[Path, str]] | None, progress: bool,
) -> _MonteCarloRuns:
    """The PINN's and the reference's own Monte Carlo runs on the strided grid against their
    PCE (:func:`~pinnpce.analysis.mc_validation.monte_carlo_check`); arguments as in
    :func:`validate_surrogate` (``fields``/``reference``: ``node_fields (N_s, n_comp, nt,
    *space)``, ``mean``, ``std`` ``(n_comp, nt, *space)``, ``fields`` also ``coefficients
    (N_P, n_comp, nt, *space)``)."""
    mc_start = time.perf_counter()
    pde_case = surrogate.case
    family = pde_case.parameter.pce_family
    stride = {k: int(v) for k, v in dict(settings.mc_stride).items() if k in grid}
    seeds = [seed + i for i in range(int(settings.mc_seeds))]
    ref_seeds = [seed + 1000 + i
                 for i in range(int(settings.reference_mc_seeds or settings.mc_seeds))]
    n_mc = int(settings.mc_samples)
    n_ref_mc = int(settings.reference_mc_samples or settings.mc_samples)
    sub_grid, index = strided_grid(grid, stride)
    mc_comp = _mc_components(pde_case, settings.mc_components,
                             f"{case}.validate.mc_components")
    mc_names = [pde_case.components[i] for i in mc_comp]
    velocity = _velocity_components(pde_case, mc_names)
    ref_sub = _selected_components(
        reference_field_function(pde_case, sub_grid, reference_settings), mc_comp)
    reference_coefficients = pce.project(reference["node_fields"], rule, pce.total_degree(
        [family], order=rule.n_nodes - 1)).coefficients
    models = {  # the model on the Monte Carlo grid, its runs and its PCE
        "pinn": (surrogate_components_function(surrogate, sub_grid, mc_comp), seeds, n_mc,
                 fields["mean"], fields["std"], fields["coefficients"]),
        "reference": (ref_sub, ref_seeds, n_ref_mc, reference["mean"], reference["std"],
                      reference_coefficients),
    }
    checks = {}
    for label, (model_fn, run_seeds, n, mean_full, std_full, coefficients) in models.items():
        fn, evaluation = monte_carlo_function(model_fn, family, settings,
                                              seed + CHECK_SEED_OFFSET, label)
        path, key = (checkpoints or {}).get(label, (None, ""))
        checks[label] = monte_carlo_check(
            label, fn, mean_full, std_full, coefficients, run_seeds, n, int(settings.mc_chunk),
            family, sub_grid, index, mc_comp, velocity, pde_case, checkpoint=path,
            checkpoint_key=key, progress=progress, name=case, evaluation=evaluation)
    return _MonteCarloRuns(checks, sub_grid, seeds, mc_names, n_mc, n_ref_mc,
                           time.perf_counter() - mc_start)
