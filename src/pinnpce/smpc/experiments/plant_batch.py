"""The batch of plants an SMPC experiment runs, shared by the measured and the verification one.

The plants are simulated at B seeded true draws of ξ (:func:`true_parameter_batch`) followed
by the N_s Gauss nodes of the PCE; :class:`PlantBatchViews` reads their states
(K + 1, B + N_s, n) as true-draw states, node states and quadrature moments. The
chance-constrained runs are labelled (suffix :data:`CONSTRAINED_SUFFIX` of their metrics and
datasets) and the risk sweep runs one closed loop per δ of :func:`sweep_deltas`.
"""

from __future__ import annotations

import numpy as np

from pinnpce import pce
from pinnpce.pdes.base import PDECase, parameter_values, uncertain_parameters
from pinnpce.smpc.experiments.builders import SMPCSetup
from pinnpce.smpc.experiments.settings import SMPCSettings

__all__ = ["CONSTRAINED_SUFFIX", "PlantBatchViews", "physical_parameters", "sweep_deltas",
           "true_parameter_batch"]

#: closed-loop label -> suffix of its metrics and closed_loop.h5 datasets
CONSTRAINED_SUFFIX = {"tightened": "", "untightened": "_untightened", "tightened_eps0": "_eps0"}


def true_parameter_batch(case: PDECase, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(ξ (n,), ν(ξ) (n,)): seeded true draws of the standard variable from its family's
    sampler (U[−1, 1]: ``rng.uniform(-1, 1, n)``; N(0, 1): ``rng.standard_normal(n)``);
    M > 1 (:func:`~pinnpce.pdes.base.uncertain_parameters`): (ξ (n, M), values (n, M))."""
    rng = np.random.default_rng(seed)
    parameters = uncertain_parameters(case)
    if len(parameters) > 1:  # M > 1: ξ (n, M) and the physical values (n, M), each in turn
        xi = np.stack([pce.get_family(p.pce_family).sampler(rng, (int(n),))
                       for p in parameters], axis=1)
        return xi, physical_parameters(case, xi)
    xi = pce.get_family(case.parameter.pce_family).sampler(rng, (int(n),))
    return xi, case.parameter.from_standard(xi)


def physical_parameters(case: PDECase, xi: np.ndarray) -> np.ndarray:
    """The plants' parameters: ν(ξ) ``(n,)`` of ``xi (n,)`` (M = 1), or the M physical values
    ``(n, M)`` of ``xi (n, M)`` in ``uncertain_parameters`` order (the plant's input)."""
    xi = np.asarray(xi, dtype=np.float64)
    if xi.ndim == 1:
        return case.parameter.from_standard(xi)
    first, further = parameter_values(uncertain_parameters(case), xi)
    return np.column_stack([first, *further.values()])


class PlantBatchViews:
    """Views of plant states simulated at the B true draws followed by the N_s Gauss nodes.

    Needs ``setup``, ``weights`` (N_s,) and ``xi_true`` (B,); states are (K + 1, B + N_s, n).
    """

    setup: SMPCSetup
    weights: np.ndarray
    xi_true: np.ndarray

    @property
    def n_true(self) -> int:
        return int(self.xi_true.shape[0])

    def reference_series(self) -> np.ndarray:
        """(K + 1, n) the tracking target at t_0..t_K."""
        return self.setup.reference(np.arange(self.setup.n_steps + 1))

    def node_states(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, N_s, n) plant states at the Gauss nodes (the last N_s of the batch)."""
        return states[:, self.n_true:]

    def true_states(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, B, n) plant states at the true draws."""
        return states[:, : self.n_true]

    def quadrature_mean(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, n) E over the nodes of ``states`` (K + 1, B + N_s, n)."""
        return np.einsum("kjn,j->kn", self.node_states(states), self.weights)

    def quadrature_std(self, states: np.ndarray) -> np.ndarray:
        """(K + 1, n) the standard deviation over the nodes of ``states`` (K + 1, B + N_s, n)."""
        mean = self.quadrature_mean(states)
        var = np.einsum("kjn,j->kn", (self.node_states(states) - mean[:, None]) ** 2,
                        self.weights)
        return np.sqrt(np.maximum(var, 0.0))


def sweep_deltas(settings: SMPCSettings) -> list[float]:
    """The sorted distinct δ of ``smpc.chance.delta_sweep`` (each in (0, 1)); [] = no sweep."""
    values = settings.chance.delta_sweep
    out = sorted({float(d) for d in values})
    bad = [d for d in out if not 0.0 < d < 1.0]
    if bad:
        raise ValueError(f"smpc.chance.delta_sweep: every δ must lie in (0, 1), got {bad}; "
                         "e.g. delta_sweep: [0.01, 0.05, 0.1, 0.2]")
    return out
