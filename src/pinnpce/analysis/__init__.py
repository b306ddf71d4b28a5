"""Evidence that the surrogate is trustworthy (paper section "Error Analysis and Convergence").

* :mod:`~pinnpce.analysis.spacetime_norms`: the L²(D)/L¹(D) quadrature every number uses;
* :mod:`~pinnpce.analysis.coefficient_decay`: ‖c_k‖ by degree, r_fit and the geometric fit
  (fig:pce_decay, Assumption assume:pce_regular);
* :mod:`~pinnpce.analysis.mc_validation`: PCE moments against Monte Carlo of the same model;
* :mod:`~pinnpce.analysis.error_budget`: the terms of eq. total_error_simplified, the bound
  against the measured error, the L¹ bound of Corollary cor:pinn_pce_l1_error;
* :mod:`~pinnpce.analysis.field_functions`: ξ ↦ w(·, ξ) from solvers or surrogates;
* :mod:`~pinnpce.analysis.settings`: the frozen settings of the decay and validate stages;
* :mod:`~pinnpce.analysis.validation_study`, :mod:`~pinnpce.analysis.decay_study`,
  :mod:`~pinnpce.analysis.reference_checks`: the numerics of the validate, decay and
  reference stages (settings and arrays in, result dataclasses out; the stages only read
  inputs, call them and write artifacts and metrics).

A mode amplitude (Taylor–Green) is the case's own
(:meth:`pinnpce.pdes.base.AmplitudeMode.mode_amplitude`).

Everything works on plain arrays and callables, so it is tested on closed forms.
"""

from __future__ import annotations

from pinnpce.analysis.coefficient_decay import (
    DecayFit,
    aliasing_safe,
    coefficient_norms_by_degree,
    fit_algebraic_decay,
    fit_geometric_decay,
    noise_floor_degree,
    project_coefficients,
)
from pinnpce.analysis.decay_study import DecayStudy, decay_study, degree_norms
from pinnpce.analysis.error_budget import (
    ErrorBudget,
    QuadratureRefinement,
    bound_verdict,
    budget_table,
    evaluate_expansion,
    measured_surrogate_error,
    node_errors,
    pinn_projection_error,
    projection_weight_constants,
    quadrature_coefficient_errors,
    quadrature_refinement,
    quadrature_sum,
    truncation_fit_bound,
    truncation_tail,
)
from pinnpce.analysis.field_functions import (
    FieldFunction,
    component_indices,
    reference_field_function,
    select_components,
    strided_grid,
    subsample,
    surrogate_components_function,
    surrogate_field_function,
)
from pinnpce.analysis.mc_validation import (
    MonteCarloComparison,
    MonteCarloRuns,
    compare_moments,
    relative_discrepancy,
    run_monte_carlo,
)
from pinnpce.analysis.reference_checks import ReferenceAtNodes, node_moments, reference_at_nodes
from pinnpce.analysis.settings import DecaySettings, ValidationSettings
from pinnpce.analysis.spacetime_norms import (
    NORM_DESCRIPTION,
    AnalysisError,
    domain_measure,
    l1_norm,
    l2_norm,
    l2_norm_squared,
    per_time_relative_error,
    spacetime_weights,
)
from pinnpce.analysis.validation_study import ValidationResult, validate_surrogate

__all__ = [
    "NORM_DESCRIPTION", "AnalysisError", "DecayFit", "DecaySettings", "DecayStudy",
    "ErrorBudget", "FieldFunction", "ReferenceAtNodes", "ValidationResult",
    "ValidationSettings", "decay_study", "degree_norms", "node_moments",
    "per_time_relative_error", "reference_at_nodes", "surrogate_components_function",
    "validate_surrogate",
    "MonteCarloComparison", "MonteCarloRuns", "QuadratureRefinement", "aliasing_safe",
    "bound_verdict", "budget_table", "coefficient_norms_by_degree", "compare_moments",
    "component_indices",
    "domain_measure", "evaluate_expansion", "fit_algebraic_decay", "fit_geometric_decay",
    "l1_norm", "l2_norm", "l2_norm_squared", "measured_surrogate_error", "node_errors",
    "noise_floor_degree", "pinn_projection_error", "project_coefficients",
    "projection_weight_constants", "quadrature_coefficient_errors", "quadrature_refinement",
    "quadrature_sum", "reference_field_function", "relative_discrepancy", "run_monte_carlo",
    "select_components", "spacetime_weights", "strided_grid", "subsample",
    "surrogate_field_function", "truncation_fit_bound",
    "truncation_tail",
]
