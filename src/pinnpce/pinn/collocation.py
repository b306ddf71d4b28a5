"""Collocation pools for eq. loss_terms: Latin-hypercube points in (x[, y], t, ξ).

The pool holds, per quadrature node, the paper's counts (``n_interior`` = N_q,
``n_ic`` = N_IC, ``n_bc`` = N_BC), so its size is N_s × (N_q, N_IC, N_BC) and
the mean of a loss over the whole pool is the paper's realisation average
(1/N_s) Σ_j L^(j). How ξ is chosen (``xi_sampling``):

* ``"mixed"`` (default): a fraction ``node_fraction`` of the points sits at the
  N_s Gauss nodes (equal counts per node, (x, t) from one Latin hypercube),
  the rest draws ξ jointly with (x, t) from a Latin hypercube over the whole
  support, so the network is usable between the nodes (Monte Carlo, refined
  quadrature) while still being trained hardest where the PCE reads it;
* ``"nodes"``: the paper's nodes-only training: every (x, t) point is used at
  every node.

Free ξ are the family's inverse CDF of the hypercube's uniform column; for an
unbounded family (Hermite, Laguerre, the log-normal's Hermite ξ) the uniforms are
clipped to [1e-12, 1 - 1e-12], so the PINN is trained on ξ ∈ [q_1e-12, q_{1-1e-12}]
(±7.03 for Hermite) plus the Gauss nodes, and :func:`build_pools` warns when a node
lies outside the interval on which the hard-IC series is fitted.

Columns of every point array: ``[x, (y), t, ξ]``; with M > 1 uncertain parameters
(:func:`pinnpce.pdes.base.uncertain_parameters`) ``[x, (y), t, ξ_1..ξ_M]``: the nodes are
points of R^M and a free point draws every ξ_k from its own hypercube column (M = 1: the
one-parameter pools, draw for draw).
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import norm, qmc

from pinnpce import pce
from pinnpce.pdes.base import PDECase, parameter_values, uncertain_parameters
from pinnpce.pinn.config import PinnConfigError

__all__ = ["CollocationPools", "build_pools", "XI_SAMPLING"]

XI_SAMPLING = ("mixed", "nodes")

#: Largest number of points of one pool (interior, IC or boundary), refused before allocation.
MAX_POOL_POINTS = 10**8


@dataclass(frozen=True)
class CollocationPools:
    """Point pools (float64 numpy).

    Attributes:
        interior: ``(N_s·N_q, n_space + 1 + M)`` interior points (M uncertain parameters).
        ic: ``(N_s·N_IC, n_space + 1 + M)`` points with t = 0.
        ic_targets: ``(N_s·N_IC, len(case.ic_components))`` w_0 at ``ic``.
        bc_low, bc_high: ``(N_s·N_BC, n_space + 1 + M)`` paired points on opposite
            faces (coordinate s = 0 and s = L_s, equal counts per space dimension),
            used only by the penalty boundary loss.
        bc_face: ``(N_s·N_BC,)`` int, the space coordinate that is on its face.
    """

    interior: np.ndarray
    ic: np.ndarray
    ic_targets: np.ndarray
    bc_low: np.ndarray
    bc_high: np.ndarray
    bc_face: np.ndarray


#: Probability clipped from each unbounded tail when mapping uniforms to ξ.
XI_TAIL = 1e-12


def _xi_from_unit(u: np.ndarray, family: str) -> np.ndarray:
    """Map U(0, 1) samples to the standard variable of the pce ``family`` (inverse CDF)."""
    if family == "legendre":
        return 2.0 * u - 1.0
    if family == "hermite":
        return norm.ppf(np.clip(u, XI_TAIL, 1.0 - XI_TAIL))
    fam = pce.get_family(family)
    if fam.quantile is None:
        raise ValueError(f"polynomial family {family!r} has no quantile function: the PINN "
                         "cannot draw collocation points from it")
    lower, upper = fam.support
    bounded = np.isfinite(lower) and np.isfinite(upper)
    return fam.quantile(u if bounded else np.clip(u, XI_TAIL, 1.0 - XI_TAIL))


def _sample(
    n_total: int, n_coords: int, nodes: np.ndarray, xi_sampling: str, node_fraction: float,
    family: str | list[str], rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """(unit coordinates (n_total, n_coords) in [0, 1), ξ (n_total,) or (n_total, M)).

    ``nodes``: ``(N_s,)`` with one ``family`` name, ``(N_s, M)`` with a list of M names.
    """
    if n_total == 0:  # e.g. n_bc = 0 (bc: fourier needs no boundary points)
        n_xi = 1 if isinstance(family, str) else len(family)
        return np.empty((0, n_coords)), np.empty((0,) if n_xi == 1 else (0, n_xi))
    n_at_nodes = n_total if xi_sampling == "nodes" else int(round(node_fraction * n_total))
    n_free = n_total - n_at_nodes
    parts_u, parts_xi = [], []
    if n_at_nodes:
        if xi_sampling == "nodes":
            per_node = n_total // len(nodes)
            base = qmc.LatinHypercube(d=n_coords, seed=rng).random(per_node)
            parts_u.append(np.tile(base, (len(nodes), 1)))
            parts_xi.append(np.repeat(nodes, per_node, axis=0))
            n_rest = n_total - per_node * len(nodes)
            if n_rest:
                parts_u.append(qmc.LatinHypercube(d=n_coords, seed=rng).random(n_rest))
                parts_xi.append(nodes[np.arange(n_rest) % len(nodes)])
        else:
            parts_u.append(qmc.LatinHypercube(d=n_coords, seed=rng).random(n_at_nodes))
            parts_xi.append(nodes[np.arange(n_at_nodes) % len(nodes)])
    if n_free:
        families = [family] if isinstance(family, str) else family
        sample = qmc.LatinHypercube(d=n_coords + len(families), seed=rng).random(n_free)
        parts_u.append(sample[:, :n_coords])
        if isinstance(family, str):
            parts_xi.append(_xi_from_unit(sample[:, n_coords], family))
        else:
            parts_xi.append(np.column_stack([_xi_from_unit(sample[:, n_coords + k], name)
                                             for k, name in enumerate(families)]))
    return np.concatenate(parts_u), np.concatenate(parts_xi)


def build_pools(
    case: PDECase,
    nodes: np.ndarray,
    n_interior: int,
    n_ic: int,
    n_bc: int,
    xi_sampling: str = "mixed",
    node_fraction: float = 0.5,
    seed: int = 0,
) -> CollocationPools:
    """Latin-hypercube pools (module docstring).

    Args:
        case: the PDE case (domain, T, parameter map, initial condition).
        nodes: ``(N_s,)`` or ``(N_s, M)`` standard quadrature nodes ξ^(j) (M = the case's
            number of uncertain parameters).
        n_interior, n_ic, n_bc: N_q, N_IC, N_BC per node.
        xi_sampling: ``"mixed"`` or ``"nodes"``.
        node_fraction: share of points at the nodes for ``"mixed"`` (0..1).
        seed: seed of the Latin hypercubes.
    """
    _check_xi_sampling(xi_sampling, node_fraction)
    _check_pool_arguments(nodes, {"n_interior": n_interior, "n_ic": n_ic, "n_bc": n_bc}, seed)
    parameters = uncertain_parameters(case)
    if len(parameters) > 1:
        return _build_pools_multi(case, nodes, n_interior, n_ic, n_bc, xi_sampling,
                                  node_fraction, seed)
    nodes = _single_parameter_nodes(case, nodes)
    rng = np.random.default_rng(seed)
    lengths = np.asarray(case.lengths, dtype=np.float64)
    n_space = len(lengths)
    family = case.parameter.pce_family
    n_s = len(nodes)
    _warn_outside_fitted_interval(nodes, family)

    u, xi = _sample(n_s * n_interior, n_space + 1, nodes, xi_sampling, node_fraction, family, rng)
    interior = np.column_stack([u[:, :n_space] * lengths, u[:, n_space] * case.T, xi])

    u, xi = _sample(n_s * n_ic, n_space, nodes, xi_sampling, node_fraction, family, rng)
    coords = u * lengths
    ic = np.column_stack([coords, np.zeros(len(u)), xi])
    w0 = case.initial_condition(*coords.T, nu=case.parameter.from_standard(xi))
    ic_targets = np.column_stack([np.broadcast_to(w0[c], xi.shape) for c in case.ic_components])

    u, xi = _sample(n_s * n_bc, n_space + 1, nodes, xi_sampling, node_fraction, family, rng)
    low, high, face = _boundary_pairs(u, xi, lengths, case.T)
    return CollocationPools(interior, ic, ic_targets.astype(np.float64), low, high, face)


def _single_parameter_nodes(case: PDECase, nodes: Any) -> np.ndarray:
    """Nodes ``(N_s,)`` or ``(N_s, 1)`` of a one-parameter case as a float64 ``(N_s,)``."""
    nodes = np.asarray(nodes, dtype=np.float64)
    if nodes.ndim == 2 and nodes.shape[1] != 1:
        raise PinnConfigError(f"nodes must have shape (N_s,) or (N_s, 1) for the one uncertain "
                              f"parameter of case {case.name!r}, got {nodes.shape}")
    return nodes.reshape(-1)


def _check_xi_sampling(xi_sampling: str, node_fraction: float) -> None:
    """Raise a one-line PinnConfigError naming ``pinn.xi_sampling`` / ``pinn.node_fraction``."""
    if not isinstance(xi_sampling, str) or xi_sampling not in XI_SAMPLING:
        raise PinnConfigError(f"pinn.xi_sampling: {xi_sampling!r:.40} is not one of "
                              f"{XI_SAMPLING}")
    if (isinstance(node_fraction, bool) or not isinstance(node_fraction, numbers.Real)
            or not 0.0 <= node_fraction <= 1.0):
        raise PinnConfigError(f"pinn.node_fraction must be in [0, 1], got "
                              f"{node_fraction!r:.40}")


def _check_pool_arguments(nodes: Any, counts: dict[str, Any], seed: Any) -> None:
    """Raise a one-line PinnConfigError for nodes that are not finite reals ``(N_s,)`` or
    ``(N_s, M)`` with N_s >= 1, counts that are not integers (``n_interior``, ``n_ic`` >= 1,
    ``n_bc`` >= 0) or above :data:`MAX_POOL_POINTS` points, or a seed that is not >= 0."""
    try:
        array = np.asarray(nodes)
        ok = array.dtype.kind in "biuf" and array.ndim in (1, 2) and array.shape[0] >= 1
        ok = ok and bool(np.all(np.isfinite(array.astype(np.float64))))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise PinnConfigError(f"nodes must be finite quadrature nodes (N_s,) or (N_s, M) with "
                              f"N_s >= 1, got {' '.join(repr(nodes).split())[:60]}")
    for name, count in counts.items():
        least = 0 if name == "n_bc" else 1
        if not isinstance(count, numbers.Integral) or isinstance(count, bool) or count < least:
            raise PinnConfigError(f"pinn.{name} must be an integer >= {least}, got {count!r:.40}")
        if count * array.shape[0] > MAX_POOL_POINTS:
            raise PinnConfigError(
                f"pinn.{name} = {count} at {array.shape[0]} nodes gives {count * array.shape[0]} "
                f"points, above the pool budget of {MAX_POOL_POINTS} "
                "(pinnpce.pinn.collocation.MAX_POOL_POINTS)")
    if not isinstance(seed, numbers.Integral) or isinstance(seed, bool) or seed < 0:
        raise PinnConfigError(f"seed must be an integer >= 0, got {seed!r:.40}")


def _boundary_pairs(u: np.ndarray, xi: np.ndarray, lengths: np.ndarray, T: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Periodic boundary point pairs from unit samples ``u`` (P, n_space + 1) and ξ (P,):
    ``(low (P, n_space + 2), high (P, n_space + 2), face (P,))``, point p on face p mod n_space."""
    n_space = len(lengths)
    low = np.column_stack([u[:, :n_space] * lengths, u[:, n_space] * T, xi])
    face = np.arange(len(u)) % n_space  # which coordinate sits on its boundary
    low[np.arange(len(u)), face] = 0.0
    high = low.copy()
    high[np.arange(len(u)), face] = lengths[face]
    return low, high, face


def _build_pools_multi(
    case: PDECase, nodes: np.ndarray, n_interior: int, n_ic: int, n_bc: int,
    xi_sampling: str, node_fraction: float, seed: int,
) -> CollocationPools:
    """:func:`build_pools` for M > 1 parameters: nodes ``(N_s, M)``, ξ columns ξ_1..ξ_M."""
    parameters = uncertain_parameters(case)
    m = len(parameters)
    nodes = np.asarray(nodes, dtype=np.float64)
    if nodes.ndim != 2 or nodes.shape[1] != m:
        raise PinnConfigError(f"nodes must have shape (N_s, {m}) for the {m} uncertain "
                              f"parameters of case {case.name!r}, got {nodes.shape}")
    rng = np.random.default_rng(seed)
    lengths = np.asarray(case.lengths, dtype=np.float64)
    n_space = len(lengths)
    families = [p.pce_family for p in parameters]
    n_s = len(nodes)
    for k, family in enumerate(families):
        _warn_outside_fitted_interval(nodes[:, k], family)

    u, xi = _sample(n_s * n_interior, n_space + 1, nodes, xi_sampling, node_fraction, families,
                    rng)
    interior = np.column_stack([u[:, :n_space] * lengths, u[:, n_space] * case.T, xi])

    u, xi = _sample(n_s * n_ic, n_space, nodes, xi_sampling, node_fraction, families, rng)
    coords = u * lengths
    ic = np.column_stack([coords, np.zeros(len(u)), xi])
    first, extra = parameter_values(parameters, xi)
    w0 = case.initial_condition(*coords.T, nu=first, **extra)
    ic_targets = np.column_stack([np.broadcast_to(w0[c], (len(xi),))
                                  for c in case.ic_components])

    u, xi = _sample(n_s * n_bc, n_space + 1, nodes, xi_sampling, node_fraction, families, rng)
    low = np.column_stack([u[:, :n_space] * lengths, u[:, n_space] * case.T, xi])
    face = np.arange(len(u)) % n_space
    low[np.arange(len(u)), face] = 0.0
    high = low.copy()
    high[np.arange(len(u)), face] = lengths[face]
    return CollocationPools(interior, ic, ic_targets.astype(np.float64), low, high, face)


def _warn_outside_fitted_interval(nodes: np.ndarray, family: str) -> None:
    """Warn when Gauss nodes lie outside the ξ interval of the hard-IC series / free points."""
    from pinnpce.pinn.initial import xi_range_for

    lo, hi = xi_range_for(family)
    outside = nodes[(nodes < lo) | (nodes > hi)]
    if outside.size:
        warnings.warn(
            f"xi: {outside.size} Gauss node(s) (max |xi| = {np.abs(outside).max():.4g}) lie "
            f"outside [{lo:.4g}, {hi:.4g}], where the PINN's free collocation points and its "
            f"hard initial condition live (tails of probability {XI_TAIL:g} clipped); use "
            "fewer quadrature nodes or expect extrapolation there", stacklevel=3)
