"""Polynomial chaos: orthonormal families, Gauss and Smolyak rules, projection, moments.

Usage (the README snippet)::

    from pinnpce import pce
    rule = pce.gauss_rule(["legendre"], n=5)          # rule.nodes (5, 1), rule.weights (5,)
    basis = pce.total_degree(["legendre"], order=3)   # 4 terms
    pc = pce.project(values, rule, basis)             # values: (5, *field)
    pc.mean(), pc.std(), pc.cov(), pc(xi), pc.sobol()

Families: ``"legendre"``, ``"hermite"``, ``"jacobi(alpha=…,beta=…)"`` and
``"laguerre(shape=…)"`` (:mod:`pinnpce.pce.askey`), names case-insensitive;
sparse grids with Gauss or nested (Clenshaw–Curtis, Gauss–Patterson/Genz–Keister)
rules (:mod:`pinnpce.pce.sparse_grids`, :mod:`pinnpce.pce.nested`); the orthonormal
family of any weighted grid measure by discretized Stieltjes
(:mod:`pinnpce.pce.discrete_measure`), a family's polynomials in monomial form and their
derivatives (:mod:`pinnpce.pce.family_polynomials`).

Every public function validates its arguments (a one-line :class:`PCEError` naming the
argument and the fix) and refuses, before allocating, a rule or basis larger than the
size budget of :mod:`pinnpce.pce.limits` (10^7 points/terms, 2 GiB per array by
default; ``with pce.limits.size_budget(max_points=...)`` raises it).

numpy float64 throughout; a leaf of the package (imports only ``pinnpce.io``,
lazily, in save/load).
"""

from __future__ import annotations

from . import limits
from .askey import jacobi_family, laguerre_family
from .basis import Basis, total_degree
from .chaos import ARTIFACT_KIND, PolynomialChaos
from .discrete_measure import (
    effective_sample_size,
    family_from_recurrence,
    normalised_weights,
    stieltjes_recurrence,
)
from .errors import PCEError
from .families import (
    FAMILIES,
    FamilyFactory,
    OrthonormalFamily,
    family_key,
    get_family,
    register_family,
    register_family_factory,
)
from .family_polynomials import evaluate_with_derivative, monomial_matrix
from .multi_index import hyperbolic_indices, total_degree_indices
from .projection import check_exactness, project, regress
from .quadrature import QuadratureRule, gauss_rule, gauss_rule_1d, tensor_rule
from .sparse_grids import smolyak_rule

__all__ = [
    "ARTIFACT_KIND",
    "FAMILIES",
    "Basis",
    "FamilyFactory",
    "OrthonormalFamily",
    "PCEError",
    "PolynomialChaos",
    "QuadratureRule",
    "check_exactness",
    "effective_sample_size",
    "evaluate_with_derivative",
    "family_from_recurrence",
    "family_key",
    "gauss_rule",
    "gauss_rule_1d",
    "get_family",
    "hyperbolic_indices",
    "jacobi_family",
    "laguerre_family",
    "limits",
    "monomial_matrix",
    "normalised_weights",
    "project",
    "register_family",
    "register_family_factory",
    "regress",
    "smolyak_rule",
    "stieltjes_recurrence",
    "tensor_rule",
    "total_degree",
    "total_degree_indices",
]
