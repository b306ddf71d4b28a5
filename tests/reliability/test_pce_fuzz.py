"""Fuzz tests of pinnpce.pce: random valid input never crashes, random invalid input is a PCEError.

Random valid inputs never crash and give finite, correctly shaped results;
random invalid inputs always raise the documented :class:`pinnpce.pce.PCEError`
(never a bare numpy/scipy error, never a silent NaN) with a message naming the
argument at fault.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pinnpce import pce

SETTINGS = settings(max_examples=80, deadline=None, derandomize=True)
FAMILY_NAMES = ["legendre", "hermite", "jacobi(alpha=1.5,beta=-0.5)", "laguerre(shape=2.5)"]
BOUNDED = ("legendre", "jacobi(alpha=1.5,beta=-0.5)")
FIELDS = [(), (1,), (4,), (2, 3)]


@st.composite
def valid_setups(draw):
    """Families (M in 1..3), order P in 0..4, N_s >= P + 1, a field shape and seeded values."""
    dimension = draw(st.integers(1, 3))
    families = draw(st.lists(st.sampled_from(FAMILY_NAMES), min_size=dimension,
                             max_size=dimension))
    order = draw(st.integers(0, 4))
    n_nodes = draw(st.integers(order + 1, order + 3))
    q = draw(st.sampled_from([1.0, 0.5, 0.8]))
    field = draw(st.sampled_from(FIELDS))
    scale = draw(st.sampled_from([1e-200, 1e-6, 1.0, 1e6, 1e100]))
    seed = draw(st.integers(0, 2**31 - 1))
    return families, order, n_nodes, q, field, scale, seed


def _xi_inside(rng: np.random.Generator, families: list[str], n: int) -> np.ndarray:
    columns = [rng.uniform(-1.0, 1.0, n) if f in BOUNDED else
               5 * rng.gamma(2.5, size=n) if f.startswith("laguerre") else
               3 * rng.standard_normal(n) for f in families]
    xi = np.stack(columns, axis=1)
    xi[0] = [1.0 if f in BOUNDED else 0.0 for f in families]  # a support end point
    return xi


@SETTINGS
@given(valid_setups())
def test_random_valid_inputs_never_crash(setup) -> None:
    families, order, n_nodes, q, field, scale, seed = setup
    rng = np.random.default_rng(seed)
    rule = pce.gauss_rule(families, n=n_nodes)
    basis = pce.total_degree(families, order, q=q)
    values = scale * rng.standard_normal((rule.n_nodes, *field))
    pc = pce.project(values, rule, basis)
    assert pc.coefficients.shape == (len(basis), *field)
    for moment in (pc.mean(), pc.var(), pc.std()):
        assert moment.shape == field and np.all(np.isfinite(moment))
    assert np.all(pc.var() >= 0)
    flat_size = int(np.prod(field))
    assert pc.cov().shape == (flat_size, flat_size)
    assert np.isfinite(pc.cov_trace()) and pc.cov_trace() >= 0
    xi = _xi_inside(rng, families, 9)
    assert pc(xi).shape == (9, *field) and np.all(np.isfinite(pc(xi)))
    sample_xi, sample_values = pc.sample(5, rng)
    assert sample_xi.shape == (5, len(families)) and sample_values.shape == (5, *field)
    indices = pc.sobol()
    assert indices["first"].shape == indices["total"].shape == (len(families), *field)
    if len(families) >= 2 and order >= 1:
        sparse = pce.smolyak_rule(families, level=order + 1)
        again = pce.project(pc(sparse.nodes), sparse, basis)
        np.testing.assert_allclose(again.coefficients, pc.coefficients,
                                   atol=1e-9 * max(np.abs(pc.coefficients).max(), 1e-300))
    samples = _xi_inside(rng, families, 3 * len(basis) + 3)
    try:
        fitted = pce.regress(samples, pc(samples), basis)
    except pce.PCEError as exc:  # the one documented failure of valid-shaped samples
        assert "rank-deficient" in str(exc)
    else:
        assert np.all(np.isfinite(fitted.coefficients))


# -- invalid inputs -------------------------------------------------------------------------

_ident = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12)


@st.composite
def invalid_calls(draw):
    """A zero-argument callable that must raise PCEError, and a regex its message must match."""
    kind = draw(st.sampled_from([
        "family", "xi_outside", "xi_non_finite", "xi_shape", "values_non_finite",
        "values_shape", "too_few_nodes", "order", "n_nodes", "q", "level", "coefficients",
        "sample_n", "families_type",
    ]))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    dimension = draw(st.integers(1, 3))
    families = draw(st.lists(st.sampled_from(FAMILY_NAMES), min_size=dimension,
                             max_size=dimension))
    order = draw(st.integers(1, 4))
    field = draw(st.sampled_from(FIELDS))
    basis = pce.total_degree(families, order)
    rule = pce.gauss_rule(families, n=order + 1)
    values = rng.standard_normal((rule.n_nodes, *field))

    if kind == "family":
        name = draw(_ident.filter(lambda s: s not in pce.FAMILIES
                                  and s not in pce.families.FAMILY_FACTORIES))
        spot = draw(st.integers(0, dimension - 1))
        names = list(families)
        names[spot] = name
        builder = draw(st.sampled_from([pce.total_degree, pce.gauss_rule]))
        return (lambda: builder(names, 2)), rf"unknown polynomial family '{name}'"
    if kind in ("xi_outside", "xi_non_finite"):
        xi = _xi_inside(rng, families, 6)
        row = draw(st.integers(0, 5))
        if kind == "xi_outside":
            bounded_dims = [i for i, f in enumerate(families) if f != "hermite"]
            if not bounded_dims:  # Hermite has no finite support: make it non-finite instead
                kind = "xi_non_finite"
            else:
                dim = draw(st.sampled_from(bounded_dims))
                if families[dim] in BOUNDED:
                    xi[row, dim] = draw(st.sampled_from([-1.0, 1.0])) * draw(
                        st.floats(1.0 + 1e-9, 1e30))
                else:  # Laguerre: below 0
                    xi[row, dim] = -draw(st.floats(1e-9, 1e30))
                pc = pce.PolynomialChaos(rng.standard_normal(len(basis)), basis)
                target = draw(st.sampled_from([basis.evaluate, pc, pce.regress]))
                if target is pce.regress:
                    return (lambda: pce.regress(xi, np.ones(6), basis)), "outside the support"
                return (lambda: target(xi)), rf"dimension {dim} lie outside the support"
        dim = draw(st.integers(0, dimension - 1))
        xi[row, dim] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return (lambda: basis.evaluate(xi)), rf"non-finite value\(s\) in dimension {dim}"
    if kind == "xi_shape":
        bad_m = draw(st.integers(1, 5).filter(lambda m: m != dimension))
        xi = np.zeros((draw(st.integers(1, 4)), bad_m))
        return (lambda: basis.evaluate(xi)), rf"xi: expected shape \(n, M={dimension}\)"
    if kind == "values_non_finite":
        flat = values.reshape(rule.n_nodes, -1)
        count = draw(st.integers(1, flat.size))
        picks = rng.choice(flat.size, size=count, replace=False)
        flat.ravel()[picks] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
        return (lambda: pce.project(values, rule, basis)), rf"values: {count} non-finite entr"
    if kind == "values_shape":
        wrong = draw(st.integers(0, 3 * rule.n_nodes).filter(lambda k: k != rule.n_nodes))
        bad = np.ones((wrong, *field))
        return (lambda: pce.project(bad, rule, basis)), "values: leading axis must index"
    if kind == "too_few_nodes":
        n_s = draw(st.integers(1, order))
        small = pce.gauss_rule(families, n=n_s)
        return (lambda: pce.project(np.ones(small.n_nodes), small, basis)), (
            rf"order P={order}.* needs 2P={2 * order} <= 2N_s-1.*got N_s={n_s}")
    if kind == "order":
        bad = draw(st.one_of(st.integers(-100, -1), st.floats(0.1, 9.9).filter(
            lambda f: not f.is_integer()), st.just("3"), st.just(True)))
        return (lambda: pce.total_degree(families, bad)), r"order: polynomial order P must be"
    if kind == "n_nodes":
        bad = draw(st.one_of(st.integers(-100, 0), st.just(2.0), st.just(None)))
        return (lambda: pce.gauss_rule(families, n=bad)), r"^n: "
    if kind == "q":
        bad = draw(st.one_of(st.floats(-10, 0), st.floats(1.0 + 1e-9, 10),
                             st.just(float("nan"))))
        return (lambda: pce.total_degree(families, order, q=bad)), r"q: hyperbolic truncation"
    if kind == "level":
        bad = draw(st.one_of(st.integers(-5, 0), st.just(1.5)))
        return (lambda: pce.smolyak_rule(families, bad)), r"level: Smolyak level"
    if kind == "coefficients":
        if draw(st.booleans()):
            bad = np.ones((len(basis) + draw(st.integers(1, 3)), *field))
            return (lambda: pce.PolynomialChaos(bad, basis)), "coefficients: leading axis"
        bad = np.ones((len(basis), *field))
        bad.ravel()[draw(st.integers(0, bad.size - 1))] = np.nan
        return (lambda: pce.PolynomialChaos(bad, basis)), "coefficients: 1 non-finite entry"
    if kind == "sample_n":
        pc = pce.PolynomialChaos(np.ones(len(basis)), basis)
        bad = draw(st.one_of(st.integers(-50, -1), st.just(2.5), st.just("4")))
        return (lambda: pc.sample(bad, 0)), r"n: number of samples"
    bad = draw(st.sampled_from([3, 2.5, None, []]))
    return (lambda: pce.total_degree(bad, 2)), r"families: "


@SETTINGS
@given(invalid_calls())
def test_random_invalid_inputs_raise_the_documented_error(case) -> None:
    call, pattern = case
    with pytest.raises(pce.PCEError, match=pattern):
        call()
