"""The learning core on the paper's cases: the exact-node PCE as surrogate, measured plants.

For each case the surrogate is the order-P PCE projected from exact node solutions
(spectral solver / Taylor–Green closed form, tests/smpc/conftest.py), the plants are exact
solutions at true ξ off the nodes, measured with 1 % noise (σ_y = 0.01 × the plants' RMS)
through the case's sensors. Issue 12's learning target: posterior std of ξ at the end
≤ 0.1 × the prior std, with the true ξ inside the posterior's ±4σ (the likelihood carries
the surrogate's own error as σ_m, measured against the plants: ε_P as the pipeline measures it).
"""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.pdes import get_case
from pinnpce.pdes.navier_stokes import taylor_green_mode_amplitude
from pinnpce.smpc.estimation.measurement import (
    FullStateSensors,
    PointSensors,
    TaylorGreenSensors,
    default_noise_std,
    plant_rng,
)
from pinnpce.smpc.estimation.xi_posterior import (
    PosteriorSettings,
    prior_posterior,
    update_posterior,
)
from pinnpce.solvers.spectral1d import SpectralSolver1D

TRUE_XI = np.array([-0.7, 0.1, 0.8])


def surrogate(fields: dict, values: np.ndarray) -> pce.PolynomialChaos:
    rule = pce.gauss_rule(["legendre"], fields["nodes"].shape[0])
    np.testing.assert_allclose(rule.nodes, fields["nodes"], atol=1e-15)
    basis = pce.Basis.from_multi_indices(["legendre"], fields["multi_indices"])
    return pce.project(values, rule, basis)


def learn(coefficients: np.ndarray, truth: np.ndarray, measure, sigma: float, sigma_m: float,
          order: int, stride: int) -> list:
    """Posteriors of the plants after measuring every ``stride``-th time (k >= 1)."""
    posteriors = []
    for plant, states in enumerate(truth):
        post = prior_posterior(PosteriorSettings(noise_std=sigma, n_nodes=5, order=order,
                                                 model_error_std=sigma_m))
        rng = plant_rng(12, plant)
        for k in range(1, states.shape[0], stride):
            y, model = measure(states[k], rng, coefficients[:, k])
            post = update_posterior(post, y, model)
        posteriors.append(post)
    return posteriors


def check(posteriors: list) -> None:
    prior_std = 1 / np.sqrt(3)
    for xi, post in zip(TRUE_XI, posteriors, strict=True):
        assert post.n_fallbacks == 0 and post.n_skipped == 0
        assert post.std <= 0.1 * prior_std
        assert abs(post.mean - xi) <= 4 * post.std, (xi, post.mean, post.std)


@pytest.mark.parametrize(("name", "fixture"), [("burgers", "burgers_fields"),
                                               ("kdv", "kdv_fields")])
@pytest.mark.parametrize("sensor_kind", ["full", "points"])
def test_learning_on_the_1d_cases(name: str, fixture: str, sensor_kind: str, request) -> None:
    fields = request.getfixturevalue(fixture)
    case = get_case(name)
    x, t = fields["x"], fields["t"]
    nu = case.parameter.from_standard(TRUE_XI)
    u0 = np.array([case.initial_condition(x, nu=n)["u"] for n in nu])
    truth = SpectralSolver1D(case, x.size, 0.005).solve(u0, nu, t)        # (3, nt, nx)
    pc = surrogate(fields, fields["node_fields"][:, 0])                     # (N_P, nt, nx)
    if sensor_kind == "full":
        sensors = FullStateSensors(x.size)
    else:
        length = x[1] * x.size
        sensors = PointSensors(x, length, np.linspace(0.05, 0.95, 8) * length)
    sigma = default_noise_std(sensors.observe(truth))
    model_error = np.max(np.abs(sensors.observe(pc(TRUE_XI[:, None]) - truth)))

    def measure(state, rng, coefficients):
        return (sensors.measure(state, sigma, rng),
                sensors.output_coefficients(coefficients))

    posteriors = learn(pc.coefficients, truth, measure, sigma, model_error,
                       int(fields["multi_indices"].max()), stride=5)
    check(posteriors)


def test_learning_on_navier_stokes_from_the_velocity_field(ns_fields) -> None:
    case = get_case("ns")
    x, y, t = ns_fields["x"], ns_fields["y"], ns_fields["t"]
    velocity = ns_fields["node_fields"][:, :2]                                 # (5, 2, nt, nx, ny)
    amplitude = taylor_green_mode_amplitude(velocity, x, y)                    # (5, nt)
    pc = surrogate(ns_fields, amplitude)                                       # (N_P, nt)
    nu = case.parameter.from_standard(TRUE_XI)
    truth = np.exp(-2 * nu[:, None] * t[None])[..., None]                      # (3, nt, 1)
    sensors = TaylorGreenSensors(x, y)
    sigma = default_noise_std(sensors.velocity(truth[..., 0]))
    model_error = np.max(np.abs(pc(TRUE_XI[:, None]) - truth[..., 0]))

    def measure(state, rng, coefficients):
        return sensors.measure(state, sigma, rng), coefficients[:, None]

    sigma_amplitude = sensors.output_noise_std(sigma)
    posteriors = learn(pc.coefficients, truth, measure, sigma_amplitude, model_error,
                       int(ns_fields["multi_indices"].max()), stride=1)
    check(posteriors)
