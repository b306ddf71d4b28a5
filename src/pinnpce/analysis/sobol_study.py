"""The Sobol part of the ``validate`` stage for M > 1: PCE indices against pick-freeze.

At each report time t of ``validate.times`` (nearest output times) the space-aggregated
first and total Sobol indices S_i(t), S_{T,i}(t) of the field (:mod:`pinnpce.analysis.sobol`:
the share of Σ_c ∫_Ω Var w(x, t) dx explained by ξ_i, summed over the compared components,
those of ``validate.mc_components``, default all but the pressure, over the spatial points
of the Monte Carlo grid: every ``validate.mc_stride`` x-th (and y-th) point of the output grid,
the same points for all three) are computed three ways:

* ``sobol.first_<p>_t<time>`` / ``sobol.total_<p>_t<time>``: from the PINN-PCE coefficients of
  ``fields.h5`` (<p> the parameter's name, e.g. ``nu``, ``a``; '.' in the time written 'p');
* ``sobol.reference_first_<p>_t<time>`` / ``reference_total_...``: from the projection of the
  closed form at the same rule's nodes (``reference.h5``) on the same basis: the indices with
  the PINN error removed, the projection's own error left;
* ``sobol.mc_first_<p>_t<time>`` / ``mc_total_...`` and their ``..._halfwidth_t<time>``: the
  pick-freeze Monte Carlo estimate of the closed form (N = ``validate.mc_samples``, the size
  of one Monte Carlo run, 50,000 in config.yaml; seed
  seed + SOBOL_SEED_OFFSET, N (M + 2) closed-form evaluations) and its CLT 95 % half-width.

Checks (1 or 0): ``sobol.within_ci`` (every PINN-PCE index, first and total, every parameter
and report time, lies in its pick-freeze 95 % interval), ``sobol.reference_within_ci`` (the
same for the reference's projection), ``sobol.total_ge_first`` (S_{T,i} >= S_i for every i
and time, and Σ_i S_{T,i} >= Σ_i S_i, for the PINN-PCE: true for any PCE up to round-off,
since V_{T,i} sums a superset of non-negative squares; it checks the index bookkeeping) and
``sobol.mc_total_ge_first`` (the same for the Monte Carlo estimates, a statistical check).
Also ``sobol.max_abs_dev`` = max |PINN-PCE − pick-freeze| over all indices and times,
``sobol.max_dev_over_halfwidth`` (> 1 where an index leaves its interval), ``sobol.samples``
and ``validate.sobol_seconds``.

Shapes: indices ``(M, n_times)``; node fields ``(N_s, n_comp, nt, *space)``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinnpce import pce
from pinnpce.analysis.sobol import PickFreezeEstimate, pce_space_sobol, pick_freeze_sobol

__all__ = ["SOBOL_SEED_OFFSET", "SobolComparison", "compare_sobol", "exact_model_at",
           "sobol_for_validation"]

#: The pick-freeze draws use seed + SOBOL_SEED_OFFSET (the closed form's moments use + 1000).
SOBOL_SEED_OFFSET = 2000
#: Round-off allowance of the ``total >= first`` check of the PCE indices.
_ROUNDOFF = 1e-12


@dataclass(frozen=True)
class SobolComparison:
    """What :func:`compare_sobol` measured (module docstring); indices ``(M, n_times)``."""

    case: str
    parameters: tuple[str, ...]
    times: np.ndarray
    pce_first: np.ndarray
    pce_total: np.ndarray
    reference_first: np.ndarray
    reference_total: np.ndarray
    mc: PickFreezeEstimate
    seconds: float

    def _within(self, first: np.ndarray, total: np.ndarray) -> bool:
        return bool(np.all(np.abs(first - self.mc.first) <= self.mc.first_halfwidth)
                    and np.all(np.abs(total - self.mc.total) <= self.mc.total_halfwidth))

    def _deviation(self) -> tuple[float, float]:
        dev = np.abs(np.stack([self.pce_first - self.mc.first, self.pce_total - self.mc.total]))
        widths = np.stack([self.mc.first_halfwidth, self.mc.total_halfwidth])
        return float(np.max(dev)), float(np.max(dev / widths))

    def metrics(self) -> dict[str, float]:
        """``<case>.sobol.*`` (module docstring)."""
        c = self.case
        out: dict[str, float] = {}
        labels = [f"{float(t):g}".replace(".", "p") for t in self.times]
        tables = {"": (self.pce_first, self.pce_total),
                  "reference_": (self.reference_first, self.reference_total),
                  "mc_": (self.mc.first, self.mc.total)}
        for k, name in enumerate(self.parameters):
            for j, label in enumerate(labels):
                for prefix, (first, total) in tables.items():
                    out[f"{c}.sobol.{prefix}first_{name}_t{label}"] = float(first[k, j])
                    out[f"{c}.sobol.{prefix}total_{name}_t{label}"] = float(total[k, j])
                out[f"{c}.sobol.mc_first_{name}_halfwidth_t{label}"] = \
                    float(self.mc.first_halfwidth[k, j])
                out[f"{c}.sobol.mc_total_{name}_halfwidth_t{label}"] = \
                    float(self.mc.total_halfwidth[k, j])
        max_dev, max_ratio = self._deviation()
        out |= {f"{c}.sobol.within_ci": float(self._within(self.pce_first, self.pce_total)),
                f"{c}.sobol.reference_within_ci": float(
                    self._within(self.reference_first, self.reference_total)),
                f"{c}.sobol.total_ge_first": float(_total_ge_first(self.pce_first,
                                                                   self.pce_total, _ROUNDOFF)),
                f"{c}.sobol.mc_total_ge_first": float(_total_ge_first(self.mc.first,
                                                                      self.mc.total, 0.0)),
                f"{c}.sobol.max_abs_dev": max_dev, f"{c}.sobol.max_dev_over_halfwidth": max_ratio,
                f"{c}.sobol.samples": float(self.mc.samples),
                f"{c}.validate.sobol_seconds": self.seconds}
        return out

    def attrs(self) -> dict[str, Any]:
        """``validation.h5`` attributes: ``sobol_parameters`` (the M names in ξ order) and
        ``sobol_quantity`` (what the indices are of)."""
        return {"sobol_parameters": list(self.parameters),
                "sobol_quantity": "space-aggregated Sobol indices: share of sum_c int_Omega "
                                  "Var w_c(x, t) dx at each sobol_times entry"}

    def datasets(self) -> dict[str, np.ndarray]:
        """``validation.h5`` datasets ``sobol_<what> (M, n_times)`` and ``sobol_times``."""
        return {"sobol_times": np.asarray(self.times, dtype=np.float64),
                "sobol_pce_first": self.pce_first, "sobol_pce_total": self.pce_total,
                "sobol_reference_first": self.reference_first,
                "sobol_reference_total": self.reference_total,
                "sobol_mc_first": self.mc.first, "sobol_mc_total": self.mc.total,
                "sobol_mc_first_halfwidth": self.mc.first_halfwidth,
                "sobol_mc_total_halfwidth": self.mc.total_halfwidth}


def _total_ge_first(first: np.ndarray, total: np.ndarray, tol: float) -> bool:
    """S_{T,i} >= S_i for every i and time, and Σ_i S_{T,i} >= Σ_i S_i at every time."""
    return bool(np.all(total >= first - tol)
                and np.all(total.sum(axis=0) >= first.sum(axis=0) - tol))


def compare_sobol(case: str, parameters: Sequence[str], times: np.ndarray, t_index: np.ndarray,
                  compared: Sequence[int], fields: Mapping[str, np.ndarray],
                  reference: Mapping[str, np.ndarray], rule: pce.QuadratureRule,
                  families: Sequence[str], exact_model: Callable[[np.ndarray], np.ndarray],
                  draw: Callable[[np.random.Generator, tuple[int, ...]], np.ndarray], *,
                  n_samples: int, seed: int, chunk: int) -> SobolComparison:
    """Every index of the module docstring at the report times ``t_index`` (``(n_times,)``).

    Args:
        fields: ``fields.h5`` (``coefficients (N_P, n_comp, nt, *space)``,
            ``multi_indices (N_P, M)``); reference: ``reference.h5`` (``node_fields``
            ``(N_s, n_comp, nt, *space)`` at ``rule``'s nodes).
        compared: component indices aggregated; families: the M pce families.
        exact_model: ``xi (b, M) -> (b, n_comp_compared, n_times, *space)`` the closed form
            at the report times; draw: ``(rng, (b, M)) -> xi``.
        n_samples, seed, chunk: the pick-freeze N, its generator seed, draws per call.
    """
    start = time.perf_counter()
    alpha = np.asarray(fields["multi_indices"])
    coefficients = np.asarray(fields["coefficients"])[:, compared][:, :, t_index]
    pce_first, pce_total = pce_space_sobol(coefficients, alpha)
    basis = pce.Basis.from_multi_indices(list(families), alpha)
    ref_nodes = np.asarray(reference["node_fields"])[:, compared][:, :, t_index]
    ref_pc = pce.project(ref_nodes, rule, basis)
    ref_first, ref_total = pce_space_sobol(np.asarray(ref_pc.coefficients), alpha)
    mc = pick_freeze_sobol(exact_model, draw, len(parameters), n_samples, seed, chunk)
    return SobolComparison(case=case, parameters=tuple(parameters), times=np.asarray(times),
                           pce_first=pce_first, pce_total=pce_total,
                           reference_first=ref_first, reference_total=ref_total, mc=mc,
                           seconds=time.perf_counter() - start)


def exact_model_at(pde_case: Any, report_grid: Mapping[str, np.ndarray],
                   reference_settings: Any, compared: Sequence[int]
                   ) -> Callable[[np.ndarray], np.ndarray]:
    """``xi (b, M) -> (b, n_compared, n_times, *space)``: the closed form on ``report_grid``."""
    from pinnpce.pdes.base import parameter_values, uncertain_parameters
    from pinnpce.solvers import reference_solution

    parameters = uncertain_parameters(pde_case)

    def model(xi: np.ndarray) -> np.ndarray:
        first, extra = parameter_values(parameters, np.asarray(xi).reshape(len(xi), -1))
        values = reference_solution(pde_case, first, report_grid, reference_settings,
                                    extra=extra)
        return np.asarray(values, dtype=np.float64)[:, list(compared)]

    return model


def sobol_for_validation(case: str, pde_case: Any, grid: Mapping[str, np.ndarray], cfg: Any,
                         fields: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray],
                         rule: pce.QuadratureRule, reference_settings: Any, *,
                         seed: int) -> SobolComparison:
    """:func:`compare_sobol` with the validate stage's choices (module docstring).

    Args:
        grid: the output grid ``{"t": (nt,), "x": (nx,)[, "y": (ny,)]}``; cfg: the
            :class:`~pinnpce.analysis.settings.ValidationSettings` (times, mc_components,
            mc_stride (its space strides), mc_samples (the pick-freeze N), mc_chunk).
        fields: ``fields.h5`` datasets, ``coefficients (N_P, n_comp, nt, *space)``,
            ``multi_indices (N_P, M)``.
        reference: ``reference.h5`` datasets, ``node_fields (N_s, n_comp, nt, *space)`` at
            ``rule``'s nodes;
            reference_settings: the closed form's settings; seed: the stage seed.
    """
    from pinnpce.analysis.multi_validation import xi_sampler
    from pinnpce.pdes.base import uncertain_parameters

    parameters = uncertain_parameters(pde_case)
    families = [p.pce_family for p in parameters]
    t = np.asarray(grid["t"], dtype=np.float64)
    times = np.asarray(cfg.times if cfg.times else (float(t[-1]),), dtype=np.float64)
    t_index = np.array([int(np.argmin(np.abs(t - when))) for when in times])
    strides = [int(dict(cfg.mc_stride).get(name, 1)) for name in pde_case.space_names]
    space = tuple(slice(None, None, step) for step in strides)
    report_grid = {"t": t[t_index], **{name: np.asarray(grid[name])[::step] for name, step
                                       in zip(pde_case.space_names, strides, strict=True)}}
    compared = [i for i, c in enumerate(pde_case.components)
                if (c in cfg.mc_components if cfg.mc_components else c != "p")]
    fields = {"coefficients": np.asarray(fields["coefficients"])[(..., *space)],
              "multi_indices": fields["multi_indices"]}
    reference = {"node_fields": np.asarray(reference["node_fields"])[(..., *space)]}
    return compare_sobol(
        case, [p.name for p in parameters], t[t_index], t_index, compared, fields, reference,
        rule, families, exact_model_at(pde_case, report_grid, reference_settings, compared),
        xi_sampler(families), n_samples=int(cfg.mc_samples), seed=seed + SOBOL_SEED_OFFSET,
        chunk=int(cfg.mc_chunk))
