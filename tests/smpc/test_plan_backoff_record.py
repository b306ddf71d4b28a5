"""The loop record's back-off rows of the solved plan equal those of the full prediction.

The record takes C d_{α,i} from what the solve already formed (the shift map's spectral rows,
the discretized map's last linearized rollout) instead of a fresh ``predict(v)``: the same
numbers to round-off, and the fresh prediction where the rollout is of another plan.
"""

from __future__ import annotations

import numpy as np
import pytest
from paper_sections import paper_smpc

from pinnpce.pdes import get_case
from pinnpce.smpc.experiments.builders import build_setup
from pinnpce.smpc.experiments.settings import ActuatorSettings
from pinnpce.smpc.loops import loop
from pinnpce.smpc.prediction.moments import SampleMoments
from pinnpce.smpc.prediction.predictor import MomentPredictor
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap


def _full(predictor: MomentPredictor, v: np.ndarray, rows: np.ndarray) -> np.ndarray:
    return predictor.moments.deviations(predictor.map.predict(v)) @ rows.T


def test_shift_map_rows_equal_the_prediction_rows() -> None:
    rng = np.random.default_rng(11)
    fields = rng.normal(size=(5, 20, 48))
    rows = rng.normal(size=(3, 48))
    step_map = GalileanShiftMap(fields, 2.0 * np.pi, 6.0, 0.01)
    step_map.advance(rng.normal(size=(3, 1)) * 0.2)
    predictor = MomentPredictor(step_map, SampleMoments(5))
    v = rng.normal(size=(9, 1)) * 0.3
    expected = _full(predictor, v, rows)
    got = loop._plan_row_deviations(predictor, v, rows)
    assert got.shape == expected.shape == (9, 5, 3)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * np.abs(expected).max())


def test_shift_map_pce_rows_on_the_case(burgers_fields: dict) -> None:
    setup = build_setup(get_case("burgers"), burgers_fields, paper_smpc("burgers",
                                                                          {"horizon": 10}))
    rows = np.random.default_rng(3).normal(size=(2, setup.predictor.map.n_state))
    v = np.random.default_rng(5).uniform(-1, 1, (10, 1))
    expected = _full(setup.predictor, v, rows)
    got = loop._plan_row_deviations(setup.predictor, v, rows)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * np.abs(expected).max())


def test_shift_map_prediction_phases_equal_the_exponentials(burgers_fields: dict) -> None:
    """predict's phases by repeated doubling equal e^{−iκX} to round-off."""
    setup = build_setup(get_case("burgers"), burgers_fields, paper_smpc("burgers",
                                                                          {"horizon": 12}))
    step_map = setup.predictor.map
    step_map.advance(np.full((2, 1), 0.4))
    v = np.random.default_rng(2).uniform(-1, 1, (12, 1))
    s, x = step_map._offsets_translations(v[:, 0])
    shifted = step_map._window(12) * step_map._phases(x)[:, None, :]
    expected = s[:, None, None] + np.fft.irfft(shifted, n=step_map.n_state, axis=-1)
    got = step_map.predict(v)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * np.abs(expected).max())


def test_discretized_map_rows_from_the_last_rollout(allen_cahn_fields: dict) -> None:
    settings = paper_smpc("allen_cahn", {"horizon": 6, "chance": {"enabled": False},
                                         "n_true": 2})
    setup = build_setup(get_case("allen_cahn"), allen_cahn_fields, settings,
                        actuators=ActuatorSettings("fourier", 5, None))
    predictor = setup.predictor
    step_map = predictor.map
    rng = np.random.default_rng(4)
    rows = rng.normal(size=(2, step_map.n_state))
    v = 0.3 * rng.standard_normal((6, step_map.n_inputs))
    lin = step_map.linearize(v)
    expected = _full(predictor, v, rows)
    got = loop._plan_row_deviations(predictor, v.copy(), rows)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_array_equal(got, predictor.moments.deviations(lin.states) @ rows.T)
    other = v + 0.1  # not the rollout's plan: the fresh prediction
    np.testing.assert_array_equal(loop._plan_row_deviations(predictor, other, rows),
                                  _full(predictor, other, rows))


def test_shift_map_at_posterior_nodes_from_the_coefficient_spectra() -> None:
    """The learning loop's map at the posterior nodes, built from the PCE coefficients'
    spectra, equals the map of the node fields (ψ(ξ)ᵀ c) to round-off."""
    from pinnpce import pce
    from pinnpce.smpc.estimation import posterior_maps, xi_posterior
    from pinnpce.smpc.prediction.moments import PCEMoments

    rule = pce.gauss_rule(["legendre"], n=5)
    basis = pce.total_degree(["legendre"], order=3)
    moments = PCEMoments(rule.nodes, rule.weights, basis.multi_indices, ["legendre"])
    rng = np.random.default_rng(21)
    fields = rng.normal(size=(5, 30, 64)) * np.exp(-0.2 * np.arange(64))
    at_nodes = posterior_maps.ShiftMapAtNodes(moments, fields)
    model = GalileanShiftMap(fields, 2.0 * np.pi, 1.0, 0.02)
    model.advance(np.full((4, 1), 0.3))
    post = xi_posterior.prior_posterior(xi_posterior.PosteriorSettings(
        noise_std=0.05, n_nodes=5, order=3))
    built = at_nodes.build(post, model, np.full((4, 1), 0.3), 10, None)
    coefficients = moments.coefficients(fields.transpose(1, 0, 2))[4:15]
    node_fields = np.einsum("sa,tan->stn", at_nodes.psi_at(post), coefficients)
    expected = GalileanShiftMap(node_fields, 2.0 * np.pi, 1.0, 0.02)
    expected.offset, expected.translation = model.offset, model.translation
    v = rng.uniform(-1, 1, (10, 1))
    np.testing.assert_allclose(built.predict(v), expected.predict(v), rtol=0,
                               atol=1e-14 * np.abs(fields).max())
    np.testing.assert_allclose(built._hat, expected._hat, rtol=0,
                               atol=1e-13 * np.abs(expected._hat).max())
    with pytest.raises(ValueError, match="spectra must be complex"):
        GalileanShiftMap.from_spectra(built._hat.real, 64, 2.0 * np.pi, 1.0, 0.02)
