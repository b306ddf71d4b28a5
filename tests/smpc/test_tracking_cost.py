"""The one tracking cost (pinnpce.smpc.tracking_cost) and the shift map's SQP pieces that use it."""

from __future__ import annotations

import numpy as np

from pinnpce import pce
from pinnpce.smpc.control.chance_quantile import pce_quantile, quantile_rule
from pinnpce.smpc.control.controller import blocking_matrix
from pinnpce.smpc.control.problem import MoveBlocking
from pinnpce.smpc.control.problem import TrackingCost as ProblemTrackingCost
from pinnpce.smpc.prediction.shift_map import GalileanShiftMap
from pinnpce.smpc.tracking_cost import TrackingCost


def _cost_and_point(seed: int = 0) -> tuple[TrackingCost, tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(seed)
    n_steps, n_dev, n, m = 6, 3, 4, 2
    cost = TrackingCost(rng.uniform(0.5, 2.0, n), rng.uniform(0.1, 1.0, m), 1.3, 2.5)
    point = (rng.normal(size=(n_steps, n)), rng.normal(size=(n_steps, n_dev, n)),
             rng.normal(size=(n_steps, n)), rng.normal(size=(n_steps, m)))
    return cost, point


def test_the_problem_module_hands_out_the_one_cost() -> None:
    assert ProblemTrackingCost is TrackingCost


def test_gauss_newton_residual_reproduces_the_cost_and_its_gradient() -> None:
    """J = ‖[√W(μ − r); √(ρ'W) d; R½ B θ]‖² and ∂J/∂(μ, d, v) = 2 (residual scales) ⊙ r."""
    cost, (mean, dev, ref, v) = _cost_and_point()
    n_steps, n = mean.shape
    m = v.shape[1]
    value, g_mean, g_dev, g_v = cost.evaluate(mean, dev, ref, v)
    scale_mean, scale_dev = cost.residual_scales(n_steps, n)
    b = blocking_matrix(MoveBlocking(), n_steps, m)
    r_v = cost.input_residual(n_steps, m, b) @ v.reshape(-1)
    res_mean, res_dev = scale_mean * (mean - ref), scale_dev[:, None, :] * dev
    np.testing.assert_allclose(np.sum(res_mean**2) + np.sum(res_dev**2) + r_v @ r_v, value,
                               rtol=1e-13)
    np.testing.assert_allclose(2.0 * scale_mean * res_mean, g_mean, rtol=1e-13)
    np.testing.assert_allclose(2.0 * scale_dev[:, None, :] * res_dev, g_dev, rtol=1e-13)
    np.testing.assert_allclose(2.0 * cost.input_weights(m) * v, g_v, rtol=1e-13)
    np.testing.assert_array_equal(cost.state_weights(n_steps, n),
                                  cost.time_weights(n_steps)[:, None] * cost.state_weight)


def test_run_value_is_the_cost_with_terminal_factor_one() -> None:
    cost, (mean, dev, ref, v) = _cost_and_point(1)
    flat = TrackingCost(cost.state_weight, cost.input_weight, cost.variance_weight, 1.0)
    np.testing.assert_allclose(cost.run_value(mean, dev, ref, v),
                               flat.evaluate(mean, dev, ref, v)[0], rtol=1e-13)
    d = cost.coefficient_weights(4, 0)
    np.testing.assert_array_equal(d, [1.0, 1.3, 1.3, 1.3])


def test_shift_map_phase_table_and_rows_match_the_direct_forms() -> None:
    """The doubled powers z^m equal e^{−iκ_m X} and the fused row product C z to round-off."""
    rng = np.random.default_rng(3)
    nx, nt, length = 64, 30, 2 * np.pi
    x = np.arange(nx) * length / nx
    fields = np.array([[np.sin(x - 0.1 * k) * (1 + 0.1 * j) + 0.3 * np.cos(3 * x)
                        for k in range(nt)] for j in range(3)])
    smap = GalileanShiftMap(fields, length, 1.0, 0.05)
    shifts = rng.uniform(-4.0, 4.0, 12)
    np.testing.assert_allclose(smap._phase_table(shifts), smap._phases(shifts), atol=1e-13)
    rows = np.zeros((2, nx))
    rows[0, 5], rows[1, 40] = 1.0, -1.0
    v = rng.uniform(-1, 1, (12, 1))
    values, _ = smap.rows_linearization(v, rows)
    np.testing.assert_allclose(values, smap.predict(v) @ rows.T, atol=1e-12)


class _SkewedLaw:
    """ξ = 2U² − 1 on [−1, 1] (U uniform): a measure unlike the uniform prior."""

    support = (-1.0, 1.0)

    def inverse_cdf(self, probabilities: np.ndarray) -> np.ndarray:
        return 2.0 * np.asarray(probabilities, dtype=np.float64) ** 2 - 1.0


def test_kept_quantile_basis_follows_the_rule() -> None:
    """The basis kept for the last rule and levels is not reused under another measure:
    D = d ψ_1(ξ) = d √3 ξ is increasing for d > 0, so q_{1−δ}(D) = d √3 F⁻¹(1 − δ)."""
    basis = pce.total_degree(["legendre"], 3)
    prior, skewed = quantile_rule("legendre", basis), quantile_rule(_SkewedLaw(), basis)
    dev = np.array([[0.5, 0.0, 0.0]])
    for rule, xi in ((prior, 2 * 0.9 - 1), (skewed, 2 * 0.9**2 - 1), (prior, 2 * 0.9 - 1)):
        for _ in range(2):  # the second call reads the kept basis
            quantile, gradient = pce_quantile(dev, 0.1, rule)
            np.testing.assert_allclose(quantile, [0.5 * np.sqrt(3.0) * xi], rtol=1e-12)
            np.testing.assert_allclose(gradient[0, 0], np.sqrt(3.0) * xi, rtol=1e-12)
