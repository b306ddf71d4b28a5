"""Prediction maps at the posterior's nodes, and the correction of a map by a state estimate.

The learning loop (:mod:`pinnpce.smpc.loops.loop`) predicts with the N_s-point Gauss
rule of the posterior p(ξ | y_0:k) (:mod:`pinnpce.smpc.estimation.xi_posterior`). Its node states
come from the surrogate, a PCE in the prior's orthonormal basis ψ_α,

    z^(j)_k = Σ_α c_{α,k} ψ_α(ξ_post^(j))
    (:func:`~pinnpce.smpc.prediction.reprojection.node_values`),

and a new one-step map is built on them at every update (the node states are
re-evaluated at the new nodes), one :class:`MapAtNodes` per kind of map:

* :class:`ShiftMapAtNodes` (the ``surrogate`` map of a uniform input, Burgers/KdV):
  the uncontrolled PINN-PCE node fields ũ(x, t; ξ) at the new nodes over the window
  t_k..t_{k+N} the horizon reaches, with the offset s_k and translation X_k of the inputs
  applied so far (they do not depend on ξ, eq. of :mod:`pinnpce.smpc.prediction.shift_map`);
* :class:`AmplitudeMapAtNodes` (Taylor–Green): the uncontrolled PINN-PCE amplitude
  Ã(t; ξ) at the new nodes plus the forced response F^(j)_k of the applied inputs at
  ν(ξ^(j)), F_{l+1} = φ_j F_l + γ_j a_l (eq. NS_amplitude,
  :mod:`pinnpce.smpc.prediction.amplitude_map`);
* :class:`AmplitudeODEAtNodes` (the ``discretized`` amplitude map): as the spectral one
  below, with the exact amplitude step; its likelihood model is the PINN-PCE amplitude map
  (:attr:`MapAtNodes.likelihood_map`), so ξ is learned through the surrogate;
* :class:`SpectralMapAtNodes` (the ``discretized`` map): the prior-node states of the
  open-loop model (the PINN-PCE initial state stepped with the applied inputs) projected
  on the prior basis, evaluated at the new nodes and re-anchored to the state estimate
  (:func:`~pinnpce.smpc.prediction.reprojection.anchor_node_states`), stepped at ν(ξ^(j)).

The model map (the prior nodes, advanced open loop with the inputs applied to the plant)
also gives the likelihood's model of the measurement: :meth:`MapAtNodes.model_coefficients`,
the prior-basis PCE coefficients (N_P, n) of its current node states.

A state estimate ẑ corrects the prediction (eq. smpc_initial: μ_{k|t} from the estimate) by
:attr:`MapAtNodes.correction`: ``"offset"`` for the surrogate maps (d = ẑ − μ_k added to every
predicted state of the horizon, the offset-free estimate) or ``"anchor"`` for the discretized
map (its node states shifted so that their mean is ẑ; the correction then evolves with the
dynamics). Shapes: node states (N_s, n); coefficients (N_P, n).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pinnpce.pdes.base import PDECase
from pinnpce.smpc.estimation.xi_posterior import XiPosterior
from pinnpce.smpc.estimation.xi_posterior_nd import TensorXiPosterior
from pinnpce.smpc.prediction.amplitude_map import AmplitudeODEMap, TaylorGreenAmplitudeMap
from pinnpce.smpc.prediction.moments import PCEMoments
from pinnpce.smpc.prediction.reprojection import anchor_node_states
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap

__all__ = ["MapAtNodes", "ShiftMapAtNodes", "AmplitudeMapAtNodes", "AmplitudeODEAtNodes",
           "SpectralMapAtNodes", "coefficient_moments",
           "first_parameter_nodes", "map_at_nodes", "posterior_moments"]


def posterior_moments(posterior: XiPosterior | TensorXiPosterior) -> PCEMoments:
    """The posterior's moment map: its Gauss rule and orthonormal basis (eq. smpc_coeff_dyn).

    M = 2 (:class:`~pinnpce.smpc.estimation.xi_posterior_nd.TensorXiPosterior`): the joint
    rule's weights with its basis in the whitened coordinates, evaluated at the nodes η_j
    (``moment_nodes (N_s, 2)``; the conditional rule's basis transformed by
    ``basis_transform``); the node states are taken at the same nodes in ξ (``rule.nodes``)."""
    if isinstance(posterior, TensorXiPosterior):
        return PCEMoments(posterior.moment_nodes, posterior.rule.weights,
                          posterior.basis.multi_indices, list(posterior.families),
                          transform=posterior.basis_transform)
    return PCEMoments(posterior.rule.nodes, posterior.rule.weights,
                      posterior.basis.multi_indices, [posterior.family])


def first_parameter_nodes(posterior: XiPosterior | TensorXiPosterior) -> np.ndarray:
    """``(N_s,)`` the first coordinate ξ_1 of the posterior's nodes (the parameter the step
    maps take, ν; M = 2 Burgers: the second, a, and M = 2 Navier–Stokes: the second, the
    initial amplitude A_0, enter only the initial state, which the node states carry: their
    PCE in the prior basis evaluated at the posterior's nodes in both coordinates)."""
    return posterior.rule.nodes[:, 0]


class MapAtNodes:
    """Builds the controller's map at the posterior nodes from the model map (module docstring).

    Args:
        prior_moments: the prior's :class:`~pinnpce.smpc.prediction.moments.PCEMoments` (nodes,
        basis).
    """

    #: how a state estimate corrects the map: "offset" (d = ẑ − μ) or "anchor" (node states)
    correction = "offset"
    #: the likelihood's model map when it is not the prior map (the discretized amplitude
    #: map learns ξ through the PINN-PCE amplitude map); None: the prior map
    likelihood_map: Any = None

    def __init__(self, prior_moments: PCEMoments) -> None:
        self.prior_moments = prior_moments
        self.prior_basis = prior_moments.basis

    def psi_at(self, posterior: XiPosterior) -> np.ndarray:
        """ψ_α(ξ_post^(j)) of the prior basis at the posterior nodes, (N_s, N_P)."""
        return self.prior_basis.evaluate(posterior.rule.nodes)

    def model_coefficients(self, model_map: Any) -> np.ndarray:
        """Prior-basis PCE coefficients (N_P, n) of the model map's current node states."""
        return self.prior_moments.coefficients(np.asarray(model_map.current()))

    def node_states(self, posterior: XiPosterior, model_map: Any) -> np.ndarray:
        """The model map's current state as its PCE at the posterior nodes, (N_s, n)."""
        return self.psi_at(posterior) @ self.model_coefficients(model_map)

    def build(self, posterior: XiPosterior, model_map: Any, applied: np.ndarray,
              horizon: int, estimate: np.ndarray | None,
              moments: PCEMoments | None = None) -> Any:
        """The map at the posterior's nodes at the model map's time.

        Args:
            posterior: the current posterior (its ``rule`` gives the nodes).
            model_map: the prior-node map advanced open loop with ``applied``.
            applied: (k, m) the inputs applied to the plant so far.
            horizon: N, the steps the map must cover from now (at most what the model map
                covers).
            estimate: ẑ (n,) (``anchor`` maps), None for ``offset`` maps.
            moments: the posterior's moment map the controller takes with the map
                (:func:`posterior_moments`); a map that can form its moments from the PCE
                it is built of keeps them (None, or a map that cannot: taken from its node
                states when first asked).
        """
        raise NotImplementedError


class ShiftMapAtNodes(MapAtNodes):
    """The Galilean shift map at new nodes (module docstring).

    Args:
        prior_moments: the prior moments.
        uncontrolled: (N_s, nt, nx) the uncontrolled PINN-PCE node fields at the prior nodes.
    """

    def __init__(self, prior_moments: PCEMoments, uncontrolled: np.ndarray) -> None:
        super().__init__(prior_moments)
        fields = np.asarray(uncontrolled, dtype=np.float64)
        coefficients = prior_moments.coefficients(fields.transpose(1, 0, 2))  # (nt, N_P, nx)
        self.n_state = fields.shape[-1]
        # their spectra (nt, N_P, nx//2+1), once: a node field's spectrum is ψ(ξ)ᵀ of them
        self.coefficient_spectra = np.fft.rfft(coefficients, axis=-1)

    def build(self, posterior: XiPosterior | TensorXiPosterior, model_map: GalileanShiftMap,
              applied: np.ndarray, horizon: int, estimate: np.ndarray | None,
              moments: PCEMoments | None = None) -> GalileanShiftMap:
        """:meth:`MapAtNodes.build`: ``applied`` (k, 1) (its effect is the model map's
        offset and translation, copied); ``estimate`` ẑ (n,) unused (an ``offset`` map: None).

        ŵ^(j) = Σ_α ψ_α(ξ^(j)) ĉ_α (rfft is linear: equal to the spectra of the node fields
        to round-off), on the real view of the spectra, stored time-major (nt, N_s, nk) so
        that the map's moment sums read them without a transposed copy. M = 1: the node
        sums of ``np.einsum`` (bitwise the node-by-node products). M = 2
        (:class:`~pinnpce.smpc.estimation.xi_posterior_nd.TensorXiPosterior`, N_s = 25
        nodes of N_P = 10 coefficients): one matrix product, and with ``moments`` the map's
        mean and deviation spectra from the coefficients (:func:`coefficient_moments`)
        rather than from the 25 node spectra (equal to round-off)."""
        k = model_map.time_index
        window = self.coefficient_spectra[k : k + horizon + 1].view(np.float64)
        psi = self.psi_at(posterior)                                      # (N_s, N_P)
        hat = np.empty((window.shape[0], psi.shape[0], self.coefficient_spectra.shape[-1]),
                       dtype=np.complex128)                               # (nt, N_s, nk)
        tensor = isinstance(posterior, TensorXiPosterior)
        if tensor:
            np.matmul(psi, window, out=hat.view(np.float64))
        else:
            np.einsum("sa,tan->tsn", psi, window, out=hat.view(np.float64))
        out = GalileanShiftMap.from_spectra(hat.transpose(1, 0, 2), self.n_state,
                                            model_map.length, model_map.speed, model_map.dt)
        out.offset, out.translation = model_map.offset, model_map.translation
        if tensor and moments is not None:
            out.preset_moments(moments, *coefficient_moments(moments, psi, window,
                                                             self.n_state))
        return out


def coefficient_moments(moments: PCEMoments, psi: np.ndarray, coefficient_spectra: np.ndarray,
                        n_state: int) -> tuple[np.ndarray, np.ndarray]:
    """The mean and deviation spectra of node spectra ŵ^(j) = Σ_α ψ_α(ξ^(j)) ĉ_α from the
    coefficients' spectra: with Π (N_P', N_s) the moments' projection (eq. smpc_coeff_dyn),
    the posterior coefficients of the node fields are (Π ψ) ĉ, so μ̂ = (Π ψ)_0 ĉ and the
    deviations d̂_α = (Π ψ)_α ĉ, |α| > 0 (eq. smpc_cov_dyn), an (N_P' × N_P) combination
    in place of N_s node sums (equal to the moments of the node spectra to round-off).

    Args:
        moments: the moment map (``projection`` (N_P', N_s), ``basis.zero_index``).
        psi: (N_s, N_P) the spectra's basis at the nodes.
        coefficient_spectra: (nt, N_P, 2·nk) the real view of the coefficients' spectra.
        n_state: nx (even: the Nyquist mode is set to 0, as the map drops it).

    Returns:
        μ̂ (nt, nk) and d̂ (nt, N_P' − 1, nk), complex, C-contiguous.
    """
    combination = moments.projection @ psi                              # (N_P', N_P)
    zero = moments.basis.zero_index
    mean = np.matmul(combination[zero], coefficient_spectra).view(np.complex128)
    deviations = np.matmul(np.delete(combination, zero, axis=0),
                           coefficient_spectra).view(np.complex128)
    if n_state % 2 == 0:
        mean[..., -1] = 0.0
        deviations[..., -1] = 0.0
    return mean, deviations


class AmplitudeMapAtNodes(MapAtNodes):
    """The Taylor–Green amplitude map at new nodes (module docstring).

    Args:
        prior_moments: the prior moments.
        uncontrolled: (N_s, nt) the uncontrolled PINN-PCE amplitudes at the prior nodes.
        case: the case (its ξ → ν map).
        scheme: the amplitude step (``smpc.amplitude_scheme``).
    """

    def __init__(self, prior_moments: PCEMoments, uncontrolled: np.ndarray, case: PDECase,
                 scheme: str) -> None:
        super().__init__(prior_moments)
        amp = np.asarray(uncontrolled, dtype=np.float64)
        self.coefficients = prior_moments.coefficients(amp.T[:, :, None])[:, :, 0]  # (nt, N_P)
        self.case = case
        self.scheme = scheme

    def build(self, posterior: XiPosterior, model_map: TaylorGreenAmplitudeMap,
              applied: np.ndarray, horizon: int, estimate: np.ndarray | None,
              moments: PCEMoments | None = None) -> TaylorGreenAmplitudeMap:
        """:meth:`MapAtNodes.build`: the forced response of ``applied`` (k, 1) at the new
        nodes; ``estimate`` ẑ (1,) unused (an ``offset`` map: None); ``moments`` unused."""
        k = model_map.time_index
        amplitude = self.psi_at(posterior) @ self.coefficients[k:].T          # (N_s, nt - k)
        nu = self.case.parameter.from_standard(first_parameter_nodes(posterior))
        out = TaylorGreenAmplitudeMap(amplitude, nu, model_map.dt, self.scheme)
        forced = np.zeros(nu.size)
        for a in np.asarray(applied, dtype=np.float64).reshape(-1):
            forced = out.phi * forced + out.gamma * a
        out.forced = forced
        return out


class AmplitudeODEAtNodes(MapAtNodes):
    """The discretized amplitude map at new nodes: the prior-node states of the open-loop ODE
    model at the posterior nodes, re-anchored to the estimate, stepped by eq. NS_amplitude.

    Args:
        prior_moments: the prior moments.
        case: the case (its ξ → ν map); scheme: the amplitude step.
        likelihood_map: the PINN-PCE amplitude map at the prior nodes (the likelihood's model).
    """

    correction = "anchor"

    def __init__(self, prior_moments: PCEMoments, case: PDECase, scheme: str,
                 likelihood_map: Any) -> None:
        super().__init__(prior_moments)
        self.case, self.scheme = case, scheme
        self.likelihood_map = likelihood_map

    def build(self, posterior: XiPosterior, model_map: AmplitudeODEMap, applied: np.ndarray,
              horizon: int, estimate: np.ndarray | None,
              moments: PCEMoments | None = None) -> AmplitudeODEMap:
        """:meth:`MapAtNodes.build`: ``applied`` (k, 1) unused (the model map's state holds
        it); ``estimate`` ẑ (1,) anchors the node states (None: not anchored); ``moments``
        unused."""
        states = self.node_states(posterior, model_map)[:, 0]              # (N_s,)
        if estimate is not None:
            states = anchor_node_states(states[:, None], posterior.weights, estimate)[:, 0]
        nu = self.case.parameter.from_standard(first_parameter_nodes(posterior))
        return AmplitudeODEMap(states, nu, model_map.dt, self.scheme, n_times=int(horizon) + 1)


class SpectralMapAtNodes(MapAtNodes):
    """The discretized (pseudo-spectral) map at new nodes, anchored to the estimate.

    Args:
        prior_moments: the prior moments.
        case: the case (its spectral model and ξ → ν map).
        shapes: (m, nx) actuator shapes.
        dt, substeps, scheme: as the prior map (``smpc.map_substeps``, ``smpc.map_scheme``).
    """

    correction = "anchor"

    def __init__(self, prior_moments: PCEMoments, case: PDECase, shapes: np.ndarray, dt: float,
                 substeps: int, scheme: str) -> None:
        super().__init__(prior_moments)
        self.case = case
        self.shapes = np.asarray(shapes, dtype=np.float64)
        self.dt, self.substeps, self.scheme = float(dt), int(substeps), scheme

    def build(self, posterior: XiPosterior, model_map: Any, applied: np.ndarray, horizon: int,
              estimate: np.ndarray | None, moments: PCEMoments | None = None) -> Any:
        """:meth:`MapAtNodes.build`: ``applied`` (k, m) unused (the model map's state holds
        it); ``estimate`` ẑ (nx,) anchors the node states (None: not anchored);
        ``moments`` unused."""
        from pinnpce.smpc.prediction.discretized_map import SpectralStepMap  # torch: only here

        states = self.node_states(posterior, model_map)                    # (N_s, nx)
        if estimate is not None:
            states = anchor_node_states(states, posterior.weights, estimate)
        nu = self.case.parameter.from_standard(first_parameter_nodes(posterior))
        return SpectralStepMap(self.case, states, nu, self.shapes, self.dt, self.substeps,
                               n_times=int(horizon) + 1, scheme=self.scheme)


def map_at_nodes(case: PDECase, prior_map: Any, prior_moments: PCEMoments,
                 node_states: np.ndarray, *, amplitude_scheme: str,
                 likelihood_map: Any = None) -> MapAtNodes:
    """The :class:`MapAtNodes` of a prior map (chosen by its type).

    Args:
        case: the case.
        prior_map: the setup's map at the prior nodes.
        prior_moments: its moments.
        node_states: the uncontrolled node states (N_s, nt[, nx]) of
            :func:`~pinnpce.smpc.experiments.builders.node_states`.
        amplitude_scheme: ``smpc.amplitude_scheme``.
        likelihood_map: the surrogate's map at the prior nodes
            (:func:`~pinnpce.smpc.experiments.builders.surrogate_model_map`), the discretized
            amplitude map's likelihood model.

    Raises:
        TypeError: a map this module does not know.
    """
    if isinstance(prior_map, GalileanShiftMap):
        return ShiftMapAtNodes(prior_moments, node_states)
    if isinstance(prior_map, AmplitudeODEMap):
        return AmplitudeODEAtNodes(prior_moments, case, amplitude_scheme, likelihood_map)
    if isinstance(prior_map, TaylorGreenAmplitudeMap):
        return AmplitudeMapAtNodes(prior_moments, node_states, case, amplitude_scheme)
    if type(prior_map).__name__ == "SpectralStepMap":
        return SpectralMapAtNodes(prior_moments, case, prior_map.shapes, prior_map.dt,
                                  prior_map.substeps, prior_map.scheme)
    raise TypeError(f"no posterior-node map for {type(prior_map).__name__}")
