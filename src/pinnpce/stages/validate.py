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

The numerics are :func:`pinnpce.analysis.validate_surrogate` (module
:mod:`pinnpce.analysis.validation_study`); this stage reads and checks the inputs, calls
it and writes the artifact and the metrics.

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
from pinnpce.analysis import AnalysisError, aliasing_safe
from pinnpce.analysis.multi_amplitude import amplitude_moments
from pinnpce.analysis.multi_validation import validate_multi_parameter
from pinnpce.analysis.settings import ValidationSettings
from pinnpce.analysis.sobol_study import sobol_for_validation
from pinnpce.analysis.stage_support import load_checked_surrogate
from pinnpce.analysis.validation_study import ROUNDOFF, validate_surrogate
from pinnpce.config import check_stage_paths, fill_section, global_param
from pinnpce.io import read_artifact, remove_stale_temporaries, write_artifact, write_json
from pinnpce.pdes import output_grid
from pinnpce.pdes.base import AmplitudeMode, uncertain_parameters
from pinnpce.pinn.xi_rules import quadrature_rule

__all__ = ["ROUNDOFF", "run"]

_FIELDS_REQUIRED = ("t", "nodes", "weights", "node_fields", "coefficients", "mean", "std")
_REFERENCE_REQUIRED = ("t", "nodes", "weights", "node_fields", "mean", "std")


def _check_grid(artifact: Any, grid: Mapping[str, np.ndarray], label: str) -> None:
    for name, axis in grid.items():
        stored = artifact.datasets.get(name)
        if stored is None or stored.shape != axis.shape or not np.allclose(stored, axis):
            raise AnalysisError(
                f"validate stage: {artifact.path} ({label}) is on another {name!r} grid than "
                f"the config's grid; rerun the rule that writes it")


def _checkpoint_key(model: Path, params: Mapping[str, Any], ref_settings: Any) -> str:
    """sha256 of the model file, the stage params and the reference settings."""
    digest = hashlib.sha256(Path(model).read_bytes())
    digest.update(json.dumps([params, ref_settings], sort_keys=True, default=str).encode())
    return digest.hexdigest()


def _run_multi_parameter(case: str, params: Mapping[str, Any], inputs: Mapping[str, Path],
                         outputs: Mapping[str, Path], cfg: ValidationSettings, surrogate: Any,
                         seed: int, start: float) -> dict[str, float]:
    """The stage for M > 1 uncertain parameters (:mod:`pinnpce.analysis.multi_validation`;
    the Sobol indices against pick-freeze, metrics ``<case>.sobol.*`` and datasets ``sobol_*``:
    :mod:`pinnpce.analysis.sobol_study`; for an AmplitudeMode case the amplitude moments
    against the closed form, ``<case>.amplitude.*``: :mod:`pinnpce.analysis.multi_amplitude`)."""
    pde_case = surrogate.case
    grid = output_grid(pde_case, params.get("grid"))
    fields = read_artifact(inputs["fields"], "pce_fields", _FIELDS_REQUIRED)
    reference = read_artifact(inputs["reference"], "reference_fields", _REFERENCE_REQUIRED)
    _check_grid(fields, grid, "fields")
    _check_grid(reference, grid, "reference")
    rule = quadrature_rule(pde_case, params.get("pce") or {}, where=f"{case}.quadrature")
    for art, label in ((fields, "fields"), (reference, "reference")):
        if art["nodes"].shape != rule.nodes.shape or not np.allclose(art["nodes"], rule.nodes):
            raise AnalysisError(f"validate stage: {art.path} ({label}) is not at the "
                                f"{rule.n_nodes} nodes of {case}.quadrature; rerun its rule")
    ref_settings = fill_section("reference", reference.attrs.get("settings") or (
        reference.provenance.get("config") or {}).get("reference"), where=f"{case}.reference")
    if ref_settings.get("method") not in ("closed_form", "auto"):
        raise AnalysisError(f"validate stage: {case} has M > 1 uncertain parameters; its "
                            f"reference must be the closed form, got {ref_settings['method']!r}")
    ref_settings = {**ref_settings, "method": "closed_form"}
    key = _checkpoint_key(inputs["model"], params, ref_settings)
    out = Path(outputs["validation"])
    checkpoint = (out.parent / f".{out.name}.mc_pinn.npz", f"{key}|pinn")
    result = validate_multi_parameter(
        case, surrogate, grid, cfg, seed=seed, fields=fields.datasets,
        reference=reference.datasets, reference_settings=ref_settings,
        checkpoints={"pinn": checkpoint}, progress=sys.stderr.isatty())
    sobol = sobol_for_validation(case, pde_case, grid, cfg, fields.datasets,
                                 reference.datasets, rule, ref_settings, seed=seed)
    extra_datasets, extra_metrics = sobol.datasets(), sobol.metrics()
    if isinstance(pde_case, AmplitudeMode):  # Taylor-Green: E and Std of A(t) vs closed form
        amplitude = amplitude_moments(case, pde_case, grid, fields.datasets, ref_settings,
                                      int(cfg.fine_nodes), cfg.times or ())
        extra_datasets |= amplitude.datasets()
        extra_metrics |= amplitude.metrics()
    write_artifact(outputs["validation"], "validation", result.datasets() | extra_datasets,
                   attrs=result.attrs() | sobol.attrs(),
                   provenance={"config": params, "seed": seed})
    metrics = result.metrics() | extra_metrics
    metrics[f"{case}.validate.seconds"] = time.perf_counter() - start
    write_json(outputs["metrics"], metrics)
    checkpoint[0].unlink(missing_ok=True)
    logging.getLogger("pinnpce").info("validate %s: %s", case, result.attrs()["verdict"])
    return metrics


def _pce_order_and_nodes(case: str, cfg: ValidationSettings,
                         pce_params: Mapping[str, Any]) -> tuple[int, int]:
    """(P, N_s) of the pce params, after checking ``validate.max_degree`` against the fine
    rule (no aliasing) and P (the truncation tail needs degrees beyond P)."""
    for key in ("order", "n_nodes"):
        if pce_params.get(key) is None:
            raise AnalysisError(f"validate stage: pce params lack {key!r} "
                                "(expected {order, family, n_nodes})")
    order, n_nodes = int(pce_params["order"]), int(pce_params["n_nodes"])
    fine_nodes, max_degree = int(cfg.fine_nodes), int(cfg.max_degree)
    if not aliasing_safe(max_degree, fine_nodes):
        raise AnalysisError(f"{case}.validate.max_degree={max_degree} needs fine_nodes >= "
                            f"{max_degree + 1}, got fine_nodes={fine_nodes}")
    if max_degree <= order:
        raise AnalysisError(f"{case}.validate.max_degree={max_degree} must exceed pce.order="
                            f"{order} (the truncation tail needs degrees beyond P)")
    return order, n_nodes


def _mc_checkpoints(out: Path, key: str) -> dict[str, tuple[Path, str]]:
    """label -> (checkpoint file beside ``out``, its key) of the PINN and reference Monte
    Carlo runs, after removing half-written checkpoints of a killed run."""
    checkpoints = {label: (out.parent / f".{out.name}.mc_{label}.npz", f"{key}|{label}")
                   for label in ("pinn", "reference")}
    for path, _ in checkpoints.values():
        remove_stale_temporaries(path)
    return checkpoints


def _check_at_gauss_rule(case: str, fields: Any, reference: Any, rule: Any, n_basis: int,
                         order: int) -> None:
    """Raise AnalysisError unless both artifacts sit at the (N_s,) Gauss nodes of ``rule`` and
    the fields carry ``n_basis`` coefficients."""
    n_nodes = rule.nodes.shape[0]
    for art, label in ((fields, "fields"), (reference, "reference")):
        if art["nodes"].shape != rule.nodes.shape or not np.allclose(art["nodes"], rule.nodes):
            raise AnalysisError(f"validate stage: {art.path} ({label}) is not at the "
                                f"{n_nodes} Gauss nodes of {case}.quadrature; rerun its rule")
    if fields["coefficients"].shape[0] != n_basis:
        raise AnalysisError(f"validate stage: {fields.path} has {fields['coefficients'].shape[0]}"
                            f" coefficients, pce.order={order} needs {n_basis}; rerun project")


def run(case: str, params: dict[str, Any], inputs: dict[str, Path], outputs: dict[str, Path],
        threads: int = 1, log: Path | None = None) -> dict[str, float]:
    """Validate the PINN-PCE surrogate of ``case``; writes ``validation`` and ``metrics``."""
    torch.set_num_threads(max(1, int(threads)))
    check_stage_paths("validate", inputs, outputs)
    start = time.perf_counter()
    cfg = ValidationSettings.from_section(
        fill_section("validate", params.get("validate"), where=f"{case}.validate"),
        f"{case}.validate")
    pce_params = dict(params.get("pce") or {})
    order, n_nodes = _pce_order_and_nodes(case, cfg, pce_params)
    seed = int(global_param(params, "seed"))

    surrogate = load_checked_surrogate(inputs["model"], case, params.get("pde"), "validate")
    pde_case = surrogate.case
    if len(uncertain_parameters(pde_case)) > 1:
        return _run_multi_parameter(case, params, inputs, outputs, cfg, surrogate, seed, start)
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
    _check_at_gauss_rule(case, fields, reference, rule, len(basis), order)
    ref_settings = fill_section("reference", reference.attrs.get("settings") or (
        reference.provenance.get("config") or {}).get("reference"), where=f"{case}.reference")

    # The Monte Carlo runs resume from checkpoints beside the output (removed at the end).
    checkpoints = _mc_checkpoints(Path(outputs["validation"]),
                                  _checkpoint_key(inputs["model"], params, ref_settings))
    result = validate_surrogate(
        case, surrogate, grid, cfg, order=order, rule=rule, basis=basis, seed=seed,
        fields=fields.datasets, reference=reference.datasets, reference_settings=ref_settings,
        checkpoints=checkpoints, progress=sys.stderr.isatty())
    attrs = result.attrs()
    write_artifact(outputs["validation"], "validation", result.datasets(), attrs=attrs,
                   provenance={"config": params, "seed": seed})
    metrics = result.metrics()
    metrics[f"{case}.validate.seconds"] = time.perf_counter() - start
    write_json(outputs["metrics"], metrics)
    for path, _ in checkpoints.values():
        path.unlink(missing_ok=True)
    logging.getLogger("pinnpce").info("validate %s:\n%s", case, attrs["budget_table"])
    return metrics
