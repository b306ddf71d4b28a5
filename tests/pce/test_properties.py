"""Property tests: coefficient moments equal quadrature moments; Sobol indices are bounded.

Random valid/invalid input fuzzing is in tests/reliability/test_pce_fuzz.py.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pinnpce import pce

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)


@st.composite
def expansions(draw):
    """A random PolynomialChaos: M in 1..3, mixed families, order 0..4, field (F,) or (2, F)."""
    dimension = draw(st.integers(1, 3))
    families = draw(st.lists(st.sampled_from(["legendre", "hermite"]), min_size=dimension,
                             max_size=dimension))
    order = draw(st.integers(0, 4))
    q = draw(st.sampled_from([1.0, 1.0, 0.6]))
    basis = pce.total_degree(families, order, q=q)
    field = draw(st.sampled_from([(), (3,), (2, 4)]))
    seed = draw(st.integers(0, 2**32 - 1))
    coefficients = np.random.default_rng(seed).standard_normal((len(basis), *field))
    return pce.PolynomialChaos(coefficients, basis), seed


@SETTINGS
@given(expansions())
def test_coefficient_moments_equal_quadrature_moments(expansion) -> None:
    pc, _ = expansion
    # P + 1 Gauss points integrate products of two order-P polynomials exactly
    rule = pce.gauss_rule(list(pc.families), n=pc.basis.order + 1)
    values = pc(rule.nodes)                                            # (N, *field)
    mean_q = rule.integrate(values)
    centred = (values - mean_q).reshape(rule.n_nodes, -1)
    cov_q = centred.T @ (rule.weights[:, None] * centred)
    scale = 1.0 + np.abs(pc.coefficients).max() ** 2
    np.testing.assert_allclose(pc.mean(), mean_q, atol=1e-11 * scale)
    np.testing.assert_allclose(pc.var(), rule.integrate((values - mean_q) ** 2), atol=1e-11 * scale)
    np.testing.assert_allclose(pc.cov(), cov_q, atol=1e-11 * scale)
    assert np.isclose(pc.cov_trace(), np.trace(cov_q), rtol=1e-11, atol=1e-11 * scale)
    np.testing.assert_allclose(pc.std() ** 2, pc.var(), rtol=1e-13)
    # projection of the evaluated expansion gives the coefficients back
    again = pce.project(values, rule, pc.basis)
    np.testing.assert_allclose(again.coefficients, pc.coefficients, atol=1e-11 * scale)


@SETTINGS
@given(expansions(), st.integers(1, 50))
def test_samples_match_evaluation_and_sobol_indices_are_bounded(expansion, n) -> None:
    pc, seed = expansion
    xi, values = pc.sample(n, np.random.default_rng(seed))
    assert xi.shape == (n, pc.dimension) and values.shape == (n, *pc.field_shape)
    assert np.all(np.isfinite(values))
    np.testing.assert_allclose(pc(xi), values)
    indices = pc.sobol()
    for key in ("first", "total"):
        assert indices[key].shape == (pc.dimension, *pc.field_shape)
    defined = ~np.isnan(indices["total"])
    assert np.all(indices["first"][defined] <= indices["total"][defined] + 1e-12)
    assert np.all(indices["first"][defined] >= 0)
    first_sum = np.nansum(indices["first"], axis=0)
    assert np.all(first_sum <= 1 + 1e-12)
    if n >= len(pc):
        pce.regress(xi, values, pc.basis)  # full-rank or a documented PCEError
