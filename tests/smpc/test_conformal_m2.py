"""``epsilon_p: conformal`` with M = 2 uncertain parameters: the calibration draws are prior
draws of every parameter and each calibration plant runs at all of them (Taylor–Green:
(ν, A_0)); M = 1 keeps its one-parameter draws bitwise."""

from __future__ import annotations

import numpy as np
from paper_sections import paper_smpc

from pinnpce import pce
from pinnpce.pdes import get_case, output_grid
from pinnpce.pdes.base import exact_fields, parameter_values, uncertain_parameters
from pinnpce.smpc.experiments.conformal_margin import (
    CALIBRATION_STREAM,
    calibration_draws,
    calibration_scores,
)

NS_M2 = {"amplitude_range": [0.9, 1.1]}


def ns_m2_fields(scale: float) -> dict:
    """pce_fields of Taylor–Green M = 2 on 4 x 4 Gauss nodes (order 3): ``scale`` times the
    closed form A_0 e^{−2νt} at each node's (ν, A_0)."""
    case = get_case("ns", **NS_M2)
    grid = output_grid(case, {"nx": 8, "ny": 8})
    rule = pce.gauss_rule(["legendre", "legendre"], n=4)
    nu, extra = parameter_values(uncertain_parameters(case), rule.nodes)
    return {**grid, "nodes": rule.nodes, "weights": rule.weights,
            "multi_indices": pce.total_degree(["legendre", "legendre"], 3).multi_indices,
            "node_fields": scale * exact_fields(case, grid, nu, **extra)}


def test_m2_scores_of_a_biased_surrogate_are_the_bias_at_each_draws_amplitude() -> None:
    """Node fields 2 % low: e(ξ, t) = A_0 e^{−2νt} − 0.98 A_PCE(ξ, t) ≈ 0.02 A_0 e^{−2νt} at
    each draw's (ν, A_0): with A_0 dropped from the plants or from the expansion's draws the
    scores would be |A_0 − 0.98| e^{−2νt} or |1 − 0.98 A_0| e^{−2νt} instead."""
    case = get_case("ns", **NS_M2)
    fields = ns_m2_fields(0.98)
    settings = paper_smpc("ns", {"chance": {"epsilon_p": "conformal", "calibration_draws": 60}})
    margin = calibration_scores(case, fields, settings, seed=3)
    assert margin.xi.shape == (60, 2) and np.all(np.abs(margin.xi) <= 1.0)
    assert abs(np.corrcoef(margin.xi.T)[0, 1]) < 0.4  # two independent prior columns
    nu, extra = parameter_values(uncertain_parameters(case), margin.xi)
    t = np.asarray(fields["t"])
    expected = 0.02 * extra["amplitude"][:, None] * np.exp(-2.0 * nu[:, None] * t)
    np.testing.assert_allclose(margin.scores[:, :, 0], expected, atol=1e-6)
    assert np.ptp(extra["amplitude"]) > 0.1
    again = calibration_scores(case, fields, settings, seed=3)
    np.testing.assert_array_equal(again.scores, margin.scores)              # seeded


def test_m2_margin_gives_a_tightening_and_m1_draws_are_unchanged() -> None:
    case = get_case("ns", **NS_M2)
    settings = paper_smpc("ns", {"chance": {"epsilon_p": "conformal", "calibration_draws": 60}})
    margin = calibration_scores(case, ns_m2_fields(0.98), settings, seed=0)
    epsilon = margin.epsilon(0.2)                          # f = 0.5: the 0.9 conformal quantile
    assert epsilon.shape == (np.atleast_2d(margin.scores).shape[-1],)
    assert np.all(epsilon > 0.0) and np.all(epsilon <= 0.02 * 1.1 + 1e-6)
    one = get_case("ns")
    rng = np.random.default_rng([7, CALIBRATION_STREAM])
    np.testing.assert_array_equal(calibration_draws(one, 25, 7),
                                  pce.get_family("legendre").sampler(rng, (25,)))
