"""Stage ``validate``: PINN vs reference, PCE vs Monte Carlo, and the error budget.

Paper section "Error Analysis and Convergence": Assumption assume:pinn_accuracy
(E_p), Theorem lem:pce_truncation (eq. total_error_simplified), Corollary
cor:pinn_pce_l1_error, and the PCE-vs-Monte-Carlo check of fig:NS_pce_validation,
for every case.

params: ``{pde, pce, grid, validate, seed}``; inputs ``model`` (the PINN),
``fields`` (``fields.h5``: PINN-PCE at the N_s Gauss nodes) and ``reference``
(``reference.h5``: the solver at the same nodes); outputs ``validation``
(``validation.h5``, kind ``validation``) and ``metrics``. The Monte Carlo runs are
checkpointed beside the output (``.validation.h5.mc_{pinn,reference}.npz``, keyed by the
model file's hash and the params) so a killed job resumes after its last finished run;
the checkpoints are removed once the outputs are written.

The reference w is :func:`pinnpce.solvers.reference_solution` with the solver
settings recorded in ``reference.h5`` (attrs ``settings``, else its provenance),
so every reference value here comes from the same solver as ``reference.h5``.
The integral over Ξ is the ``validate.fine_nodes``-point Gauss rule ("fine
rule", default 15).

Norms (:mod:`pinnpce.analysis.spacetime_norms`): ‖f‖_{L²(D)} = sqrt(Σ_c ∫_0^T ∫_Ω f_c²),
periodic trapezoid in space, composite trapezoid in t on the output grid, summed
over ``validate.components`` (default all the case's components; pressure in the
zero-mean gauge of both the surrogate and the reference); spatial norms at one
time ‖f(t)‖_{L²(Ω)} the same without the t integral.

Metrics (``<case>.<group>.<name>``):

* ``pinn.Ep``: E_p = max_j ‖w(ξ_j) − w_θ(ξ_j)‖_{L²(D)} over the N_s quadrature
  nodes (Assumption assume:pinn_accuracy, absolute); ``pinn.Ep_rel``: max_j of
  that divided by ‖w(ξ_j)‖_{L²(D)};
* ``pinn.Ep_<component>``: E_p of that component alone (e.g. ``ns.pinn.Ep_p``);
* ``pinn.Ep_validation``: the same max over the fine-rule nodes (independent
  validation points); ``pinn.val_rel_l2``: max over the fine-rule nodes of
  ‖w − w_θ‖_{L²(D)} / ‖w‖_{L²(D)};
* ``pce.mean_rel_l2_max``: max over output times t of
  ‖m̂(t) − m(t)‖_{L²(Ω)} / ‖m(t)‖_{L²(Ω)}, m̂ the PINN-PCE mean (``fields.h5``), m the
  reference mean by the fine rule; ``pce.std_rel_l2_max``: the same for the std s
  over the times where ‖s(t)‖_{L²(Ω)} > ``validate.std_floor`` (0.01) × max_t ‖s(t)‖
  (a deterministic initial condition makes s(0) = 0 and its relative error
  meaningless; those times are NaN in ``std_rel_l2_t``);
  ``pce.mean_rel_l2_at_t<time>`` / ``std_...`` at ``validate.times`` (nearest output
  time, '.' written 'p');
  ``pce.mean_rel_l2_max_from_t<time>`` / ``std_rel_l2_max_from_t<time>``: the same maxima
  over the output times t >= the first of ``validate.times`` only (the paper's report
  times; e.g. the Taylor-Green std grows like t, so its relative error at the earliest
  output times, where the std is tiny, dominates the plain maximum);
* ``mc.mean_rel`` / ``mc.std_rel``: ‖m̂ − m_MC‖₂/‖m_MC‖₂ (and for the std) over every
  point of the Monte Carlo grid (``validate.mc_stride`` subset of the output grid,
  components × times × space), m̂ the PINN-PCE moments and m_MC the Monte Carlo
  moments of the *same PINN* with ``mc_samples`` samples, averaged over the
  ``mc_seeds`` runs; ``..._seed_std``, ``..._seed_min``, ``..._seed_max``: their
  spread; ``mc.mean_noise``: ‖σ_MC/√N‖₂/‖m_MC‖₂, the value an exact PCE would
  show. For a case with an :class:`~pinnpce.pdes.base.AmplitudeMode` (Taylor–Green)
  these are the paper's quantity, the amplitude A(t) of (u, v) over the MC times
  (``case.mode_amplitude``), and the field versions
  are ``mc.field_mean_rel`` / ``mc.field_std_rel``;
  (PINN runs use seeds seed, seed+1, ...; reference runs seed+1000, seed+1001, ...)
  ``mc.reference_mean_rel`` / ``mc.reference_std_rel`` (and spread): the reference's
  N_s-node quadrature moments (``reference.h5``: the projection of full degree N_s − 1)
  against Monte Carlo of the reference solver (``reference_mc_samples`` per run,
  ``reference_mc_seeds`` runs);
* ``budget.<term>``: every field of :class:`pinnpce.analysis.ErrorBudget` (unnormalised
  L²(D × Ξ), see :mod:`pinnpce.analysis.error_budget`), ``budget.epsilon_P``
  (= ``budget.bound``, the valid form of eq. total_error_simplified),
  ``budget.bound_holds`` / ``budget.bound_paper_holds`` / ``budget.l1_bound_holds``
  (1 or 0), ``budget.bound_ratio`` (bound / measured);
* ``assume.aliasing_safe``: 1 when 2P ≤ 2N_s − 1; ``assume.r``: the fitted algebraic
  rate of the reference's coefficient norms (degrees ≥ fit_min_degree);
  ``assume.geometric_rate``;
* ``validate.seconds``, ``validate.mc_seconds``: wall times (all; the Monte Carlo part),
  ``validate.mc_pinn_seconds``, ``validate.mc_reference_seconds``: each Monte Carlo
  comparison's runs.

``validation.h5`` datasets (float64; S = mc_seeds, S_r = reference runs):
grid ``t, x[, y]``; ``nodes (N_s, 1)``, ``node_abs_l2 (N_s,)``, ``node_rel_l2 (N_s,)``,
``node_rel_l2_t (N_s, nt)`` (‖e(t)‖_{L²(Ω)}/‖w(t)‖_{L²(Ω)} per node and time);
``validation_nodes (N_f, 1)``, ``validation_abs_l2``, ``validation_rel_l2 (N_f,)``;
``mean_rel_l2_t``, ``std_rel_l2_t (nt,)`` (NaN where skipped); Monte Carlo grid
``mc_t, mc_x[, mc_y]``, ``mc_seeds (S,)``, ``mc_pce_mean``, ``mc_pce_std``
``(n_sel, nt_mc, *space_mc)``, ``mc_pinn_mean``, ``mc_pinn_std (S, n_sel, nt_mc, ...)``,
``mc_mean_rel``, ``mc_std_rel (S,)``, ``mc_mean_rel_t``, ``mc_std_rel_t (S, nt_mc)``
(per time, over components × space), ``mc_reference_pce_mean/std``,
``mc_reference_mean/std (S_r, ...)``, ``mc_reference_mean_rel``,
``mc_reference_std_rel (S_r,)``; Taylor–Green: ``amplitude_pce_mean``,
``amplitude_pce_std (nt_mc,)``, ``amplitude_mc_mean``, ``amplitude_mc_std (S, nt_mc)``,
``reference_amplitude_pce_mean/std``, ``reference_amplitude_mc_mean/std (S_r, nt_mc)``;
budget: ``budget_<term>`` (scalars, the ErrorBudget fields), ``budget_degree (K+1,)``,
``budget_reference_degree_norms (K+1,)``, ``budget_truncation_by_order (K,)``
(T_P for P = 0..K−1), ``budget_quadrature_n_nodes``, ``budget_quadrature_max_error``,
``budget_quadrature_total_error`` (the N_s sweep). Attrs: ``epsilon_P`` (the bound,
unnormalised L²(D × Ξ)), ``epsilon_P_rms`` (epsilon_P / sqrt|D|, an RMS error level
comparable with pointwise state values), ``epsilon_P_measured`` (the measured
‖w − ŵ_P‖), ``budget`` (JSON dict), ``verdict`` (text), ``budget_table`` (Markdown,
:func:`pinnpce.analysis.budget_table`), ``norm``, ``components``,
``order``, ``n_nodes``, ``case``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pinnpce import pce
from pinnpce.analysis import (
    NORM_DESCRIPTION,
    AnalysisError,
    ErrorBudget,
    MonteCarloRuns,
    aliasing_safe,
    bound_verdict,
    budget_table,
    coefficient_norms_by_degree,
    compare_moments,
    domain_measure,
    evaluate_expansion,
    fit_algebraic_decay,
    fit_geometric_decay,
    measured_surrogate_error,
    node_errors,
    pinn_projection_error,
    projection_weight_constants,
    quadrature_coefficient_errors,
    quadrature_refinement,
    reference_field_function,
    run_monte_carlo,
    spacetime_weights,
    strided_grid,
    subsample,
    truncation_fit_bound,
    truncation_tail,
)
from pinnpce.analysis.settings import ValidationSettings
from pinnpce.analysis.stage_support import (
    case_components,
    load_checked_surrogate,
)
from pinnpce.config import fill_section, global_param
from pinnpce.io import read_artifact, write_artifact, write_json
from pinnpce.pdes import output_grid
from pinnpce.pdes.base import AmplitudeMode

__all__ = ["ROUNDOFF", "run", "per_time_relative_error"]

#: Coefficient norms / quadrature errors at or below ROUNDOFF × ‖c_0‖ are round-off of the
#: Gauss sums: left out of the fitted rates.
ROUNDOFF = 1e-12
_SKIP_RELATIVE = 1e-10

_FIELDS_REQUIRED = ("t", "nodes", "weights", "node_fields", "coefficients", "mean", "std")
_REFERENCE_REQUIRED = ("t", "nodes", "weights", "node_fields", "mean", "std")


def per_time_relative_error(estimate: np.ndarray, reference: np.ndarray, space_weights: float,
                            skip: float = _SKIP_RELATIVE) -> np.ndarray:
    """‖e(t)‖_{L²(Ω)} / ‖r(t)‖_{L²(Ω)} per time for ``(n_comp, nt, *space)`` arrays -> ``(nt,)``.

    The periodic trapezoid weight ``space_weights`` (Π Δx_i) cancels in the ratio but is
    kept for clarity; times with ‖r(t)‖ ≤ ``skip`` × max_t ‖r(t)‖ give NaN.
    """
    est = np.asarray(estimate, dtype=np.float64)
    ref = np.asarray(reference, dtype=np.float64)
    axes = (0, *range(2, ref.ndim))
    num = np.sqrt(np.sum((est - ref) ** 2, axis=axes) * space_weights)
    den = np.sqrt(np.sum(ref**2, axis=axes) * space_weights)
    out = np.full(den.shape, np.nan)
    ok = den > skip * den.max() if den.max() > 0 else np.zeros(den.shape, bool)
    out[ok] = num[ok] / den[ok]
    return out


def _per_time_discrepancy(estimate: np.ndarray, runs: np.ndarray) -> np.ndarray:
    """Per seed and time: ‖est(t) − run(t)‖₂ / ‖run(t)‖₂ over components × space.

    ``estimate (n_comp, nt, *space)``, ``runs (S, n_comp, nt, *space)`` -> ``(S, nt)``;
    for a scalar series pass ``(1, nt)`` and ``(S, 1, nt)``.
    """
    return np.stack([per_time_relative_error(estimate, run, 1.0) for run in runs])


def _space_weight(grid: Mapping[str, np.ndarray], names: tuple[str, ...]) -> float:
    return float(np.prod([grid[n][1] - grid[n][0] for n in names]))


def _check_grid(artifact: Any, grid: Mapping[str, np.ndarray], label: str) -> None:
    for name, axis in grid.items():
        stored = artifact.datasets.get(name)
        if stored is None or stored.shape != axis.shape or not np.allclose(stored, axis):
            raise AnalysisError(
                f"validate stage: {artifact.path} ({label}) is on another {name!r} grid than "
                f"the config's grid; rerun the rule that writes it")


def _mc_settings(cfg: ValidationSettings, grid: Mapping[str, np.ndarray], seed: int
                 ) -> tuple[dict[str, int], list[int], list[int], int, int]:
    stride = {k: int(v) for k, v in dict(cfg.mc_stride).items() if k in grid}
    seeds = [seed + i for i in range(int(cfg.mc_seeds))]
    ref_seeds_n = int(cfg.reference_mc_seeds or cfg.mc_seeds)
    ref_seeds = [seed + 1000 + i for i in range(ref_seeds_n)]
    return (stride, seeds, ref_seeds, int(cfg.mc_samples),
            int(cfg.reference_mc_samples or cfg.mc_samples))


def _with_amplitude(field_fn: Any, sub_grid: Mapping[str, np.ndarray], velocity: list[int],
                    case: AmplitudeMode) -> Any:
    """ξ -> concatenated [fields.ravel(), A(t)] per sample (one evaluation, both moments)."""

    def fn(xi: np.ndarray) -> np.ndarray:
        values = field_fn(xi)
        amplitude = case.mode_amplitude(values[:, velocity], sub_grid)
        return np.concatenate([values.reshape(len(values), -1), amplitude], axis=1)

    return fn


def _split_runs(runs: MonteCarloRuns, field_shape: tuple[int, ...], nt: int
                ) -> tuple[MonteCarloRuns, np.ndarray, np.ndarray]:
    size = int(np.prod(field_shape))
    fields = MonteCarloRuns(runs.means[:, :size].reshape(-1, *field_shape),
                            runs.stds[:, :size].reshape(-1, *field_shape), runs.seeds,
                            runs.n_samples, runs.seconds)
    return fields, runs.means[:, size:size + nt], runs.stds[:, size:size + nt]


def _checkpoint_key(model: Path, params: Mapping[str, Any], ref_settings: Any) -> str:
    """sha256 of the model file, the stage params and the reference settings."""
    digest = hashlib.sha256(Path(model).read_bytes())
    digest.update(json.dumps([params, ref_settings], sort_keys=True, default=str).encode())
    return digest.hexdigest()


def _mc_components(case: Any, wanted: Any, where: str) -> list[int]:
    """Monte Carlo components: ``wanted``, or all but the pressure ``p`` when ``None``."""
    if wanted is None:
        return [i for i, c in enumerate(case.components) if c != "p"]
    return case_components(case, wanted, where)


def _surrogate_on(surrogate: Any, grid: Mapping[str, np.ndarray], comp: list[int]) -> Any:
    """ξ ``(b, 1)`` -> PINN ``(b, len(comp), nt, *space)`` on ``grid``.

    Without the pressure, the raw network outputs (``evaluate_points``) are used: the
    same values as ``evaluate`` for those components, without the pressure gauge's
    32^d evaluation per (ξ, t).
    """
    case = surrogate.case
    p = case.components.index("p") if "p" in case.components else None
    if p is not None and p in comp:
        return lambda xi: surrogate.evaluate(grid, xi)[:, comp]
    t = np.asarray(grid["t"], dtype=np.float64)
    space = [np.asarray(grid[n], dtype=np.float64) for n in case.space_names]

    def fn(xi: np.ndarray) -> np.ndarray:
        xi = np.asarray(xi, dtype=np.float64).reshape(-1)
        mesh = np.meshgrid(xi, t, *space, indexing="ij")  # C order (ξ, t, x[, y])
        points = np.stack([m.reshape(-1) for m in (*mesh[2:], mesh[1], mesh[0])], axis=1)
        values = surrogate.evaluate_points(points).reshape(*mesh[0].shape, -1)
        return np.moveaxis(values, -1, 1)[:, comp]

    return fn


def _amplitude_moments(coefficients: np.ndarray, grid: Mapping[str, np.ndarray],
                       velocity: list[int], case: AmplitudeMode
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of A(t) from PCE coefficients ``(N_P, n_comp, nt, *space)`` (A is linear)."""
    a = case.mode_amplitude(coefficients[:, velocity], grid)  # (N_P, nt)
    return a[0], np.sqrt(np.sum(a[1:] ** 2, axis=0))


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Validate the PINN-PCE surrogate of ``case``; writes ``validation`` and ``metrics``."""
    torch.set_num_threads(max(1, int(threads)))
    for key in ("model", "fields", "reference"):
        if key not in inputs:
            raise AnalysisError(f"validate stage: inputs lack {key!r} (need model, fields, "
                                "reference)")
    for key in ("validation", "metrics"):
        if key not in outputs:
            raise AnalysisError(f"validate stage: outputs lack {key!r} (need validation, "
                                "metrics)")
    start = time.perf_counter()
    cfg = ValidationSettings.from_section(
        fill_section("validate", params.get("validate"), where=f"{case}.validate"),
        f"{case}.validate")
    pce_params = dict(params.get("pce") or {})
    for key in ("order", "n_nodes"):
        if pce_params.get(key) is None:
            raise AnalysisError(f"validate stage: pce params lack {key!r} "
                                "(expected {order, family, n_nodes})")
    order, n_nodes = int(pce_params["order"]), int(pce_params["n_nodes"])
    seed = int(global_param(params, "seed"))
    fine_nodes, max_degree = int(cfg.fine_nodes), int(cfg.max_degree)
    if not aliasing_safe(max_degree, fine_nodes):
        raise AnalysisError(f"{case}.validate.max_degree={max_degree} needs fine_nodes >= "
                            f"{max_degree + 1}, got fine_nodes={fine_nodes}")
    if max_degree <= order:
        raise AnalysisError(f"{case}.validate.max_degree={max_degree} must exceed pce.order="
                            f"{order} (the truncation tail needs degrees beyond P)")

    surrogate = load_checked_surrogate(inputs["model"], case, params.get("pde"), "validate")
    pde_case = surrogate.case
    family = str(pce_params.get("family") or pde_case.parameter.family)
    if family != pde_case.parameter.family:
        raise AnalysisError(f"{case}.quadrature.family {family!r} differs from the case's "
                            f"parameter family {pde_case.parameter.family!r}")
    family = pde_case.parameter.pce_family  # the pce family of xi (lognormal: hermite)
    grid = output_grid(pde_case, params.get("grid"))
    fields = read_artifact(inputs["fields"], "pce_fields", _FIELDS_REQUIRED)
    reference = read_artifact(inputs["reference"], "reference_fields", _REFERENCE_REQUIRED)
    _check_grid(fields, grid, "fields")
    _check_grid(reference, grid, "reference")
    rule = pce.gauss_rule([family], n=n_nodes)
    basis = pce.total_degree([family], order=order)
    for art, label in ((fields, "fields"), (reference, "reference")):
        if art["nodes"].shape != rule.nodes.shape or not np.allclose(art["nodes"], rule.nodes):
            raise AnalysisError(f"validate stage: {art.path} ({label}) is not at the "
                                f"{n_nodes} Gauss nodes of {case}.quadrature; rerun its rule")
    if fields["coefficients"].shape[0] != len(basis):
        raise AnalysisError(f"validate stage: {fields.path} has {fields['coefficients'].shape[0]}"
                            f" coefficients, pce.order={order} needs {len(basis)}; rerun project")
    comp = case_components(pde_case, cfg.components, f"{case}.validate.components")
    names = [pde_case.components[i] for i in comp]
    ref_settings = fill_section("reference", reference.attrs.get("settings") or (
        reference.provenance.get("config") or {}).get("reference"), where=f"{case}.reference")
    ref_fn_full = reference_field_function(pde_case, grid, ref_settings)
    weights = spacetime_weights(grid)
    space_w = _space_weight(grid, pde_case.space_names)
    metrics: dict[str, float] = {}
    attrs: dict[str, Any] = {}
    datasets: dict[str, np.ndarray] = {k: np.asarray(v) for k, v in grid.items()}

    # --- PINN vs reference at the N_s nodes (E_p) and at the fine-rule nodes
    pinn_nodes = fields["node_fields"][:, comp]
    ref_nodes = reference["node_fields"][:, comp]
    node_abs, node_rel = node_errors(ref_nodes, pinn_nodes, weights)
    fine = pce.gauss_rule([family], n=fine_nodes)
    ref_fine = ref_fn_full(fine.nodes)[:, comp]
    pinn_fine = surrogate.evaluate(grid, fine.nodes)[:, comp]
    val_abs, val_rel = node_errors(ref_fine, pinn_fine, weights)
    datasets |= {
        "nodes": rule.nodes, "node_abs_l2": node_abs, "node_rel_l2": node_rel,
        "node_rel_l2_t": np.stack([per_time_relative_error(p, r, space_w)
                                   for p, r in zip(pinn_nodes, ref_nodes, strict=True)]),
        "validation_nodes": fine.nodes, "validation_abs_l2": val_abs,
        "validation_rel_l2": val_rel,
    }
    for i, name in zip(comp, names, strict=True):
        per_component = node_errors(reference["node_fields"][:, [i]],
                                    fields["node_fields"][:, [i]], weights)[0]
        metrics[f"{case}.pinn.Ep_{name}"] = float(per_component.max())
    metrics |= {f"{case}.pinn.Ep": float(node_abs.max()),
                f"{case}.pinn.Ep_rel": float(node_rel.max()),
                f"{case}.pinn.Ep_validation": float(val_abs.max()),
                f"{case}.pinn.val_rel_l2": float(val_rel.max())}

    # --- PINN-PCE moments against the reference moments (fine rule) per time
    fine_basis = pce.total_degree([family], order=max_degree)
    exact = pce.project(ref_fine, fine, fine_basis)
    true_mean, true_std = exact.mean(), exact.std()
    mean_t = per_time_relative_error(fields["mean"][comp], true_mean, space_w)
    std_t = per_time_relative_error(fields["std"][comp], true_std, space_w,
                                    skip=float(cfg.std_floor))
    datasets |= {"mean_rel_l2_t": mean_t, "std_rel_l2_t": std_t}
    metrics |= {f"{case}.pce.mean_rel_l2_max": float(np.nanmax(mean_t)),
                f"{case}.pce.std_rel_l2_max": float(np.nanmax(std_t))}
    for when in cfg.times or []:
        i = int(np.argmin(np.abs(grid["t"] - float(when))))
        label = f"{float(when):g}".replace(".", "p")
        metrics[f"{case}.pce.mean_rel_l2_at_t{label}"] = float(mean_t[i])
        metrics[f"{case}.pce.std_rel_l2_at_t{label}"] = float(std_t[i])
    if cfg.times:
        first = min(float(when) for when in cfg.times)
        label = f"{first:g}".replace(".", "p")
        late = grid["t"] >= first - 1e-9 * max(1.0, abs(first))
        for name, per_time in (("mean", mean_t), ("std", std_t)):
            values = per_time[late]
            metrics[f"{case}.pce.{name}_rel_l2_max_from_t{label}"] = (
                float(np.nanmax(values)) if np.any(np.isfinite(values)) else float("nan"))

    # --- PCE vs Monte Carlo (the PINN's own MC; the reference's own MC)
    mc_start = time.perf_counter()
    stride, seeds, ref_seeds, n_mc, n_ref_mc = _mc_settings(cfg, grid, seed)
    sub_grid, index = strided_grid(grid, stride)
    datasets |= {f"mc_{k}": np.asarray(v) for k, v in sub_grid.items()}
    datasets["mc_seeds"] = np.asarray(seeds)
    mc_comp = _mc_components(pde_case, cfg.mc_components, f"{case}.validate.mc_components")
    mc_names = [pde_case.components[i] for i in mc_comp]
    tg = isinstance(pde_case, AmplitudeMode)
    velocity = ([mc_names.index(c) for c in pde_case.mode_components]
                if tg and set(pde_case.mode_components) <= set(mc_names) else [])
    chunk = int(cfg.mc_chunk)

    pinn_sub = _surrogate_on(surrogate, sub_grid, mc_comp)
    ref_fn_sub = reference_field_function(pde_case, sub_grid, ref_settings)

    def ref_sub(xi: np.ndarray) -> np.ndarray:
        return ref_fn_sub(xi)[:, mc_comp]

    shape = (len(mc_comp), *(len(sub_grid[k]) for k in sub_grid))
    nt_mc = len(sub_grid["t"])
    estimates = {
        "pinn": (pinn_sub, seeds, n_mc, fields["mean"], fields["std"],
                 fields["coefficients"]),
        "reference": (ref_sub, ref_seeds, n_ref_mc, reference["mean"], reference["std"],
                      pce.project(reference["node_fields"], rule, pce.total_degree(
                          [family], order=rule.n_nodes - 1)).coefficients),
    }
    key = _checkpoint_key(inputs["model"], params, ref_settings)
    out = Path(outputs["validation"])
    checkpoints = {label: out.parent / f".{out.name}.mc_{label}.npz" for label in estimates}
    for label, (fn, run_seeds, n, mean_full, std_full, coefficients) in estimates.items():
        pinn = label == "pinn"
        m_hat = subsample(mean_full[mc_comp], index)
        s_hat = subsample(std_full[mc_comp], index)
        progress = {"progress": sys.stderr.isatty(), "label": f"validate {case} MC {label}",
                    "checkpoint": checkpoints[label], "checkpoint_key": f"{key}|{label}"}
        if velocity:
            runs_all = run_monte_carlo(_with_amplitude(fn, sub_grid, velocity, pde_case), n,
                                       run_seeds, chunk, family, **progress)
            runs, a_mean, a_std = _split_runs(runs_all, shape, nt_mc)
        else:
            runs = run_monte_carlo(fn, n, run_seeds, chunk, family, **progress)
        comparison = compare_moments(m_hat, s_hat, runs)
        tag = "" if pinn else "reference_"
        metrics[f"{case}.validate.mc_{'pinn' if pinn else 'reference'}_seconds"] = runs.seconds
        attrs[f"mc_{tag}mean_rel"] = float(np.mean(comparison.mean_rel))
        attrs[f"mc_{tag}std_rel"] = float(np.mean(comparison.std_rel))
        datasets |= {
            f"mc_{tag}pce_mean": m_hat, f"mc_{tag}pce_std": s_hat,
            f"mc_{'pinn_' if pinn else 'reference_'}mean": runs.means,
            f"mc_{'pinn_' if pinn else 'reference_'}std": runs.stds,
            f"mc_{tag}mean_rel": comparison.mean_rel, f"mc_{tag}std_rel": comparison.std_rel,
        }
        if pinn:
            datasets["mc_mean_rel_t"] = _per_time_discrepancy(m_hat, runs.means)
            datasets["mc_std_rel_t"] = _per_time_discrepancy(s_hat, runs.stds)
        group = f"{case}.mc.{tag}"
        if not velocity:
            metrics |= comparison.summary(group)
            continue
        pa_mean, pa_std = _amplitude_moments(subsample(coefficients[:, mc_comp], index),
                                             sub_grid, velocity, pde_case)
        amplitude_runs = MonteCarloRuns(a_mean[:, None], a_std[:, None], runs.seeds, n,
                                        runs.seconds)
        datasets |= {f"{tag}amplitude_pce_mean": pa_mean, f"{tag}amplitude_pce_std": pa_std,
                     f"{tag}amplitude_mc_mean": a_mean.mean(axis=0),
                     f"{tag}amplitude_mc_std": a_std.mean(axis=0),
                     f"{tag}amplitude_mc_mean_runs": a_mean,
                     f"{tag}amplitude_mc_std_runs": a_std}
        datasets["amplitude_t"] = sub_grid["t"]
        metrics |= compare_moments(pa_mean[None], pa_std[None], amplitude_runs).summary(group)
        metrics |= {k: v for k, v in comparison.summary(group + "field_").items()
                    if not k.endswith("mean_noise")}
    metrics[f"{case}.validate.mc_seconds"] = time.perf_counter() - mc_start
    cleanup = list(checkpoints.values())

    # --- the error budget of Theorem lem:pce_truncation
    budget, extra = _budget(pde_case, grid, weights, family, order, rule, basis, fine, exact,
                            fine_basis, ref_nodes, pinn_nodes, ref_fine,
                            fields["coefficients"][:, comp], ref_fn_full, comp, cfg)
    verdict = bound_verdict(budget)
    datasets |= {f"budget_{k}": np.asarray(v) for k, v in budget.as_dict().items()}
    datasets |= extra
    b = f"{case}.budget."
    metrics |= {b + k: v for k, v in budget.as_dict().items()}
    metrics |= {
        b + "epsilon_P": budget.bound,
        b + "bound_holds": float(budget.bound >= budget.measured),
        b + "bound_paper_holds": float(budget.bound_paper >= budget.measured),
        b + "l1_bound_holds": float(budget.l1_bound >= budget.measured_l1),
        b + "bound_ratio": (budget.bound / budget.measured if budget.measured > 0
                            else float("nan")),
        f"{case}.assume.aliasing_safe": float(aliasing_safe(order, n_nodes)),
        f"{case}.assume.r": budget.r,
        f"{case}.assume.geometric_rate": float(extra["budget_geometric_rate"]),
    }
    attrs |= {
        "case": case, "epsilon_P": budget.bound,
        "epsilon_P_rms": budget.bound / np.sqrt(budget.domain_measure),
        "epsilon_P_measured": budget.measured, "budget": budget.as_dict(), "verdict": verdict,
        "budget_table": budget_table(budget, case),
        "norm": NORM_DESCRIPTION, "components": names, "order": order, "n_nodes": n_nodes,
        "fine_nodes": fine_nodes, "mc_samples": n_mc, "reference_mc_samples": n_ref_mc,
        "mc_components": mc_names,
    }
    write_artifact(outputs["validation"], "validation", datasets, attrs=attrs,
                   provenance={"config": params, "seed": seed})
    metrics[f"{case}.validate.seconds"] = time.perf_counter() - start
    write_json(outputs["metrics"], metrics)
    for path in cleanup:
        path.unlink(missing_ok=True)
    logging.getLogger("pinnpce").info("validate %s:\n%s", case, attrs["budget_table"])
    return metrics


def _budget(pde_case: Any, grid: Mapping[str, np.ndarray], weights: np.ndarray, family: str,
            order: int, rule: pce.QuadratureRule, basis: pce.Basis, fine: pce.QuadratureRule,
            exact: pce.PolynomialChaos, fine_basis: pce.Basis, ref_nodes: np.ndarray,
            pinn_nodes: np.ndarray, ref_fine: np.ndarray, surrogate_coefficients: np.ndarray,
            ref_fn_full: Any, comp: list[int], cfg: ValidationSettings
            ) -> tuple[ErrorBudget, dict[str, np.ndarray]]:
    """Every term of eq. total_error_simplified (see :mod:`pinnpce.analysis.error_budget`)."""
    exact_coefficients = np.asarray(exact.coefficients)
    degrees, norms = coefficient_norms_by_degree(exact_coefficients, fine_basis, weights)
    resolved = np.where(norms > ROUNDOFF * norms[0], norms, 0.0)
    min_degree = int(cfg.fit_min_degree)
    algebraic = fit_algebraic_decay(degrees, resolved, min_degree)
    geometric = fit_geometric_decay(degrees, resolved, min_degree)
    truncation = truncation_tail(norms, order)
    truncation_fit, c_r = truncation_fit_bound(norms, order, algebraic.rate)
    rows = _rows_of(basis, fine_basis)
    exact_p = exact_coefficients[rows]
    per_alpha = quadrature_coefficient_errors(exact_p, ref_nodes, rule, basis, weights)
    sweep = sorted({*map(int, cfg.quadrature_sweep), rule.n_nodes})

    def ref_selected(xi: np.ndarray) -> np.ndarray:
        return ref_fn_full(xi)[:, comp]

    refinement = quadrature_refinement(
        ref_selected, lambda n: pce.gauss_rule([family], n=n), sweep, exact_p, basis, weights,
        floor=ROUNDOFF * float(norms[0]))
    m_alpha, lam = projection_weight_constants(rule, basis)
    e_p = float(node_errors(ref_nodes, pinn_nodes, weights)[0].max())
    projection = pinn_projection_error(ref_nodes, pinn_nodes, rule, basis, weights)
    surrogate_fine = evaluate_expansion(surrogate_coefficients, basis, fine.nodes)
    measured, measured_l1, reference_norm = measured_surrogate_error(
        ref_fine, surrogate_fine, fine, weights)
    coefficient_error = np.sqrt(truncation**2 + np.sum(
        np.sum((exact_p - surrogate_coefficients) ** 2 * weights,
               axis=tuple(range(1, exact_p.ndim)))))
    budget = ErrorBudget.assemble(
        order=order, n_nodes=rule.n_nodes, n_terms=len(basis), truncation=truncation,
        truncation_fit=truncation_fit, c_r=c_r, r=algebraic.rate, refinement=refinement,
        quadrature_max=float(per_alpha.max()),
        quadrature_total=float(np.sqrt(np.sum(per_alpha**2))), Ep=e_p, M_alpha=m_alpha,
        Lambda=lam, pinn_projection=projection, measured=measured,
        measured_coefficients=float(coefficient_error), reference_norm=reference_norm,
        measured_l1=measured_l1, domain_measure=domain_measure(grid))
    extra = {
        "budget_degree": degrees, "budget_reference_degree_norms": norms,
        "budget_truncation_by_order": np.array([truncation_tail(norms, p)
                                                for p in range(len(norms) - 1)]),
        "budget_quadrature_n_nodes": refinement.n_nodes,
        "budget_quadrature_max_error": refinement.max_error,
        "budget_quadrature_total_error": refinement.total_error,
        "budget_geometric_rate": np.asarray(geometric.rate),
    }
    return budget, extra


def _rows_of(basis: pce.Basis, larger: pce.Basis) -> np.ndarray:
    """Row of each multi-index of ``basis`` in ``larger`` (both total-degree sets)."""
    position = {tuple(a): i for i, a in enumerate(np.asarray(larger.multi_indices))}
    return np.array([position[tuple(a)] for a in np.asarray(basis.multi_indices)])
