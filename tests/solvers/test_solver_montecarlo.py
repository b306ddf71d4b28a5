"""Monte Carlo engine: Welford streaming = two-pass moments; MC vs PCE for the TG amplitude."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.pdes import get_case
from pinnpce.solvers import monte_carlo_moments, taylor_green_amplitude
from pinnpce.solvers.montecarlo import StreamingMoments

T_GRID = np.linspace(0.0, 5.0, 51)
NU_MAP = get_case("ns").parameter


def amplitude_of(xi: np.ndarray) -> np.ndarray:
    """ξ (b, 1) -> A(t; ν(ξ)) (b, nt), the unforced Taylor–Green amplitude on T_GRID."""
    return taylor_green_amplitude(T_GRID[None, :], NU_MAP.from_standard(xi[:, :1]))


def test_streaming_equals_two_pass_for_any_chunk() -> None:
    rng = np.random.default_rng(0)
    values = 3.0 + rng.standard_normal((1003, 4, 5))
    for chunk in (1, 7, 1003):
        acc = StreamingMoments()
        for start in range(0, 1003, chunk):
            acc.update(values[start:start + chunk])
        res = acc.result()
        np.testing.assert_allclose(res.mean, values.mean(axis=0), rtol=1e-13)
        np.testing.assert_allclose(res.var, values.var(axis=0, ddof=1), rtol=1e-12)


def test_seeded_and_chunk_independent() -> None:
    a = monte_carlo_moments(amplitude_of, 2000, seed=5, chunk=300)
    b = monte_carlo_moments(amplitude_of, 2000, seed=5, chunk=2000)
    c = monte_carlo_moments(amplitude_of, 2000, seed=6, chunk=300)
    np.testing.assert_allclose(a.mean, b.mean, rtol=1e-14)
    np.testing.assert_allclose(a.std, b.std, rtol=1e-12)
    assert np.abs(a.mean - c.mean).max() > 0
    xi = np.random.default_rng(5).uniform(-1, 1, (2000, 1))
    np.testing.assert_allclose(a.mean, amplitude_of(xi).mean(axis=0), rtol=1e-13)


def test_hermite_family_samples_standard_normal() -> None:
    res = monte_carlo_moments(lambda xi: xi, 20000, seed=1, chunk=4096, family="hermite", dim=2)
    assert np.abs(res.mean).max() < 4 / np.sqrt(20000)
    assert np.abs(res.var - 1).max() < 0.05


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="n_samples"):
        monte_carlo_moments(amplitude_of, 1, seed=0)
    with pytest.raises(ValueError, match="family"):
        monte_carlo_moments(amplitude_of, 10, seed=0, family="beta")
    with pytest.raises(ValueError, match="b=4 samples"):
        monte_carlo_moments(lambda xi: xi[:2], 10, seed=0, chunk=4)


def relative_discrepancy(estimate: np.ndarray, reference: np.ndarray) -> float:
    """‖estimate − reference‖₂/‖reference‖₂ over the time grid."""
    return float(np.linalg.norm(estimate - reference) / np.linalg.norm(reference))


def test_mc_vs_pce_taylor_green_amplitude_is_monte_carlo_noise() -> None:
    """5·10⁴ samples, 20 seeds: the PCE (P = 3, 5 Gauss nodes) mean/std of A(t) differ from Monte
    Carlo by its own noise: mean over seeds of the discrepancy within a factor 2 of the CLT value
    (mean: ‖σ/√N‖₂/‖m‖₂; std: √((κ+2)/(4N)) with the excess kurtosis κ ≈ −1.2 of a uniform)."""
    rule = pce.gauss_rule(["legendre"], n=5)
    pc = pce.project(amplitude_of(rule.nodes), rule, pce.total_degree(["legendre"], order=3))
    n = 50_000
    runs = [monte_carlo_moments(amplitude_of, n, seed=s, chunk=10_000) for s in range(20)]
    mean_rel = np.array([relative_discrepancy(pc.mean(), r.mean) for r in runs])
    std_rel = np.array([relative_discrepancy(pc.std(), r.std) for r in runs])
    clt_mean = np.linalg.norm(pc.std() / np.sqrt(n)) / np.linalg.norm(pc.mean())
    clt_std = np.sqrt((-1.2 + 2) / (4 * n))
    assert 0.5 < mean_rel.mean() / clt_mean < 2.0, (mean_rel.mean(), clt_mean)
    assert 0.5 < std_rel.mean() / clt_std < 2.0, (std_rel.mean(), clt_std)
