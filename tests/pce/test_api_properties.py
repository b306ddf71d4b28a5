"""Property tests over the public pinnpce.pce API: a PCEError or a correct result, nothing else.

Each test draws arguments that mix valid values (random families, sizes, expansions)
with junk (None, strings, NaN/inf, negative or absurd sizes, complex, ragged lists,
wrong shapes) and calls the API. The call must either raise a one-line
:class:`pinnpce.pce.PCEError` that starts with the name of an argument it was given, or
return a result that passes a closed-form check: weights summing to 1, exactness of
Gauss (degree 2n - 1) and sparse rules on orthonormal products, orthonormality of
bases, the mean and variance of a known expansion, moments of a grid measure. Any
other exception fails the test. Derandomized: the same examples on every run.
"""

from __future__ import annotations

import re
from math import comb

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pinnpce import pce

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None)
FEW = settings(max_examples=30, deadline=None, derandomize=True, database=None)


class _Junk:
    """An object numpy cannot make a number of."""

    def __repr__(self) -> str:
        return "<junk>"


#: Values no argument of the API accepts (sizes among them are absurd, >= 10^8).
JUNK = st.one_of(
    st.none(), st.text(max_size=4), st.sampled_from([float("nan"), float("inf"), -float("inf")]),
    st.floats(-50, 50).filter(lambda x: not x.is_integer()), st.integers(-10**20, -1),
    st.integers(10**8, 10**20), st.booleans(), st.just([1, [2, 3]]), st.just(1 + 2j),
    st.just(_Junk()), st.just({}), st.just(np.ones((2, 2))),
)


def pce_error_or(call, *arguments: str):
    """``call()``'s result, or ``None`` after checking a PCEError names one of ``arguments``."""
    try:
        return call()
    except pce.PCEError as exc:
        message = str(exc)
        assert "\n" not in message, message
        assert message.split(":")[0].strip() and any(
            re.match(rf"^{re.escape(name)}\b", message) for name in arguments), message
        return None


def _grid_family(draw) -> pce.OrthonormalFamily:
    """The family of a random weighted grid measure: narrow or wide, shifted, skewed."""
    width = draw(st.sampled_from([1e-9, 1e-4, 1.0, 30.0]))
    centre = draw(st.sampled_from([0.0, 0.0, 1e-10, 0.3, -5.0]))
    power = draw(st.sampled_from([0.0, 1.0, 2.0, 5.0]))
    t = np.linspace(0.0, 1.0, 200)
    weights = t**power + (1e-3 if power else 0.0)
    if draw(st.booleans()):
        t, weights = np.concatenate([-t[::-1], t[1:]]), np.concatenate([weights[::-1], weights[1:]])
    nodes = centre + width * t
    a, b = pce.stieltjes_recurrence(nodes, weights, 16)
    return pce.family_from_recurrence(a, b, f"grid(w={width},c={centre},p={power})", "grid",
                                      (float(nodes.min()), float(nodes.max())),
                                      lambda rng, shape: rng.choice(nodes, size=shape))


@st.composite
def families(draw) -> pce.OrthonormalFamily:
    kind = draw(st.sampled_from(["legendre", "hermite", "jacobi", "laguerre", "grid"]))
    if kind == "jacobi":
        alpha = draw(st.floats(-0.95, 6.0))
        beta = draw(st.one_of(st.just(alpha), st.floats(-0.95, 6.0)))
        return pce.jacobi_family(alpha, beta)
    if kind == "laguerre":
        return pce.laguerre_family(draw(st.sampled_from([1e-12, 1e-3, 0.5, 1.0, 2.5, 9.0])))
    if kind == "grid":
        return _grid_family(draw)
    return pce.get_family(kind)


def _tolerance(family: pce.OrthonormalFamily, n: int) -> float:
    """Attainable accuracy of an n-point rule in ξ: nodes carry an absolute error of
    ~ε·max|a_k|, so a measure of width √b_1 far from 0 (relative to its width) loses
    digits in ψ_k(ξ) = (ξ − a_0)/√b_1 ... (gauss_rule_1d's docstring)."""
    a, b = family.recurrence_coefficients(max(n, 2))
    centre_over_width = float(np.max(np.abs(a))) / float(np.sqrt(np.min(b[1:])))
    return 1e-9 + 100 * n * np.finfo(np.float64).eps * centre_over_width


def _orthonormality_error(family: pce.OrthonormalFamily, nodes: np.ndarray,
                          weights: np.ndarray, degree: int) -> float:
    """max |Σ_j ω_j ψ_k ψ_l − δ_kl| over k, l <= degree."""
    psi = family.evaluate(nodes, degree)
    gram = psi.T @ (weights[:, None] * psi)
    return float(np.abs(gram - np.eye(degree + 1)).max())


# -- univariate Gauss rules ---------------------------------------------------------------

@SETTINGS
@given(families(), st.one_of(st.integers(1, 14), st.integers(-3, 0), JUNK))
def test_gauss_rule_1d_is_refused_or_exact_to_degree_2n_minus_1(family, n) -> None:
    rule = pce_error_or(lambda: pce.gauss_rule_1d(family, n), "n")
    if rule is None:
        assert not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 14)
        return
    nodes, weights = rule
    assert nodes.shape == weights.shape == (n,)
    assert np.all(weights > 0) and abs(weights.sum() - 1.0) < 1e-13
    assert np.all(np.diff(nodes) > 0)
    lower, upper = family.support
    assert np.all(nodes >= lower) and np.all(nodes <= upper)
    # ψ_k ψ_l, k + l <= 2n - 1 (k, l <= n - 1 and ψ_{n-1} ψ_n): orthonormality
    tolerance = _tolerance(family, n)
    assert _orthonormality_error(family, nodes, weights, n - 1) < tolerance
    psi = family.evaluate(nodes, n)
    assert abs(weights @ (psi[:, n - 1] * psi[:, n])) < tolerance


@SETTINGS
@given(st.floats(-12, 2), st.sampled_from([0.0, 1e-10, -1e-7, 0.5]), st.floats(0.0, 6.0),
       st.booleans(), st.integers(1, 8))
def test_gauss_rules_of_grid_measures_reproduce_the_grid_s_moments(log_width, centre, power,
                                                                 mirrored, n) -> None:
    """E[((ξ − m)/s)^k] of the n-point rule equals the grid's for k <= 2n − 1, on any scale."""
    width = 10.0**log_width
    t = np.linspace(0.0, 1.0, 300)
    weights = t**power + 1e-3
    if mirrored:
        t, weights = np.concatenate([-t[::-1], t[1:]]), np.concatenate([weights[::-1], weights[1:]])
    grid, weights = centre + width * t, weights / weights.sum()
    a, b = pce.stieltjes_recurrence(grid, weights, n + 1)
    family = pce.family_from_recurrence(a, b, "grid", "grid", (float(grid[0]), float(grid[-1])),
                                        lambda rng, shape: rng.choice(grid, size=shape))
    nodes, rule_weights = pce.gauss_rule_1d(family, n)
    mean = float(weights @ grid)
    spread = float(np.sqrt(weights @ (grid - mean) ** 2))
    tolerance = _tolerance(family, n) * 10
    for k in range(2 * n):
        exact = float(weights @ ((grid - mean) / spread) ** k)
        rule = float(rule_weights @ ((nodes - mean) / spread) ** k)
        assert abs(rule - exact) <= tolerance * max(1.0, abs(exact)), (k, rule, exact)


@FEW
@given(st.one_of(st.sampled_from(["legendre", "Hermite ", "jacobi(alpha=0.5,beta=2)",
                                  "laguerre(shape=3)"]), JUNK, st.text(max_size=8)),
       st.integers(1, 6))
def test_gauss_rule_1d_of_any_name_is_a_pce_error_or_a_rule(name, n) -> None:
    rule = pce_error_or(lambda: pce.gauss_rule_1d(name, n), "family", "families")
    if rule is not None:
        assert abs(rule[1].sum() - 1.0) < 1e-13


# -- tensor and sparse rules --------------------------------------------------------------

STANDARD = ["legendre", "hermite", "jacobi(alpha=1.5,beta=-0.5)", "laguerre(shape=2.5)"]


def _exact_products_hold(rule: pce.QuadratureRule, names: list[str], seed: int) -> None:
    """Σ_j ω_j Ψ_α Ψ_γ = δ_αγ wherever the rule claims exactness for ξ^(α+γ)."""
    order = min(4, max(1, rule.total_degree // 2))
    basis = pce.total_degree(names, order)
    psi = basis.evaluate(rule.nodes)
    gram = psi.T @ (rule.weights[:, None] * psi)
    alpha = basis.multi_indices
    rng = np.random.default_rng(seed)
    for i in rng.choice(len(basis), size=min(6, len(basis)), replace=False):
        for j in range(len(basis)):
            if rule.is_exact_for(alpha[i] + alpha[j]):
                expected = 1.0 if i == j else 0.0
                assert abs(gram[i, j] - expected) < 1e-9, (alpha[i], alpha[j], gram[i, j])


@SETTINGS
@given(st.lists(st.sampled_from(STANDARD), min_size=1, max_size=3),
       st.one_of(st.integers(1, 5), st.lists(st.integers(1, 5), min_size=1, max_size=3), JUNK),
       st.integers(0, 2**31 - 1))
def test_tensor_gauss_rules_are_refused_or_exact(names, n, seed) -> None:
    rule = pce_error_or(lambda: pce.gauss_rule(names, n), "n")
    if rule is None:
        return
    counts = [n] * len(names) if isinstance(n, int) else list(n)
    assert rule.n_nodes == int(np.prod(counts)) and rule.nodes.shape == (rule.n_nodes, len(names))
    assert abs(rule.weights.sum() - 1.0) < 1e-13
    assert rule.degree_per_dimension == tuple(2 * k - 1 for k in counts)
    _exact_products_hold(rule, names, seed)


@SETTINGS
@given(st.lists(st.sampled_from(["legendre", "hermite", "jacobi(alpha=1.0,beta=1.0)"]),
                min_size=1, max_size=3),
       st.one_of(st.integers(1, 4), JUNK),
       st.one_of(st.sampled_from(["slow", "linear", "odd", "sequence"]), JUNK),
       st.one_of(st.sampled_from(["gauss", "clenshaw_curtis", "patterson"]),
                 st.lists(st.sampled_from(["gauss", "patterson", None]), min_size=1,
                          max_size=3), JUNK),
       st.integers(0, 2**31 - 1))
def test_smolyak_rules_are_refused_or_exact_to_their_stated_degree(names, level, growth, rule,
                                                                   seed) -> None:
    built = pce_error_or(lambda: pce.smolyak_rule(names, level, growth=growth, rule=rule),
                         "level", "growth", "rule")
    if built is None:
        return
    assert built.nodes.shape == (built.n_nodes, len(names)) and built.level == level
    assert abs(built.weights.sum() - 1.0) < 1e-12
    assert built.total_degree >= 2 * level - 1 or growth != "slow"
    _exact_products_hold(built, names, seed)


# -- bases ----------------------------------------------------------------------------------

@SETTINGS
@given(st.lists(st.sampled_from(STANDARD), min_size=1, max_size=4),
       st.one_of(st.integers(0, 5), JUNK),
       st.one_of(st.sampled_from([1.0, 0.8, 0.5, 1]), JUNK))
def test_total_degree_bases_are_refused_or_orthonormal(names, order, q) -> None:
    basis = pce_error_or(lambda: pce.total_degree(names, order, q=q), "order", "q")
    if basis is None:
        return
    alpha = basis.multi_indices
    m = len(names)
    assert alpha.shape[1] == m and np.all(alpha >= 0) and np.all(alpha[0] == 0)
    assert np.all(alpha.sum(axis=1) <= order) and np.all(np.diff(alpha.sum(axis=1)) >= 0)
    assert len({tuple(row) for row in alpha}) == len(basis)
    if q == 1.0:
        assert len(basis) == comb(m + order, order)
    for dim in range(m):  # pure powers are always kept
        assert any(row[dim] == order and row.sum() == order for row in alpha)
    rule = pce.gauss_rule(names, n=order + 1)
    psi = basis.evaluate(rule.nodes)
    np.testing.assert_allclose(psi.T @ (rule.weights[:, None] * psi), np.eye(len(basis)),
                               atol=1e-9)


@FEW
@given(st.one_of(st.just([[0, 0], [1, 0], [0, 2]]), st.just([[0, 0], [1]]),
                 st.just([[0, -1]]), st.just([[0.5, 1]]), st.just(np.zeros((0, 2), int)),
                 st.just([[0, 0, 0]]), JUNK))
def test_basis_from_multi_indices_is_refused_or_built(multi_indices) -> None:
    basis = pce_error_or(lambda: pce.Basis.from_multi_indices(["legendre", "hermite"],
                                                              multi_indices), "multi_indices")
    if basis is not None:
        assert basis.multi_indices.dtype == np.int64
        np.testing.assert_array_equal(basis.multi_indices, np.asarray(multi_indices))


# -- expansions: projection, integration, moments, sampling --------------------------------

@st.composite
def expansions(draw) -> tuple[pce.PolynomialChaos, pce.QuadratureRule]:
    names = draw(st.lists(st.sampled_from(STANDARD), min_size=1, max_size=2))
    order = draw(st.integers(0, 3))
    basis = pce.total_degree(names, order)
    field = draw(st.sampled_from([(), (3,), (2, 2)]))
    scale = draw(st.sampled_from([1e-100, 1.0, 1e100]))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    pc = pce.PolynomialChaos(scale * rng.standard_normal((len(basis), *field)), basis)
    rule = pce.gauss_rule(names, n=order + draw(st.integers(1, 2)))
    return pc, rule


CORRUPTIONS = ["none", "nan", "inf", "complex", "short", "doubled", "ragged", "string",
               "none_entry"]
#: Corruptions that leave valid points ξ (fewer or more rows) but not valid node values.
ROWS_ONLY = ("none", "short", "doubled")


def _corrupt(values: np.ndarray, how: str, index: int) -> object:
    v = values.copy()
    if how in ("nan", "inf"):
        v.reshape(-1)[index % v.size] = np.nan if how == "nan" else -np.inf
        return v
    if how == "complex":
        return v + 1e-3j
    if how == "short":
        return v[:-1]
    if how == "doubled":
        return np.concatenate([v, v])
    if how == "ragged":
        return [np.asarray(row).tolist() for row in v] + [[1.0] * (np.ravel(v[0]).size + 1)]
    if how == "string":
        return np.array(v, dtype=str).tolist()[:-1] + [["x"] * np.ravel(v[-1]).size
                                                       if v.ndim > 1 else "x"]
    if how == "none_entry":
        out = v.astype(object)
        out.reshape(-1)[index % v.size] = None
        return out
    return v


@SETTINGS
@given(expansions(), st.sampled_from(CORRUPTIONS), st.integers(0, 10**6))
def test_projection_recovers_a_known_expansion_or_refuses_corrupt_values(expansion, how,
                                                                         index) -> None:
    pc, rule = expansion
    values = _corrupt(pc(rule.nodes), how, index)
    fitted = pce_error_or(lambda: pce.project(values, rule, pc.basis), "values")
    integral = pce_error_or(lambda: rule.integrate(values), "values")
    if how != "none":  # every corruption of node values is refused, by both
        assert fitted is None and integral is None, how
        return
    scale = max(np.abs(pc.coefficients).max(), 1e-300)
    np.testing.assert_allclose(fitted.coefficients, pc.coefficients, atol=1e-10 * scale)
    np.testing.assert_allclose(fitted.mean(), pc.coefficients[0], atol=1e-10 * scale)
    np.testing.assert_allclose(integral, pc.mean(), atol=1e-10 * scale)
    exact_var = np.sum(pc.coefficients[1:] ** 2, axis=0)
    np.testing.assert_allclose(fitted.var(), exact_var, rtol=1e-9, atol=1e-20 * scale**2)


@SETTINGS
@given(expansions(), st.one_of(st.integers(0, 40), JUNK),
       st.one_of(st.integers(0, 2**31), st.none(), JUNK))
def test_sampling_is_refused_or_consistent_with_evaluation(expansion, n, rng) -> None:
    pc, _ = expansion
    drawn = pce_error_or(lambda: pc.sample(n, rng), "n", "rng")
    if drawn is None:
        valid_n = isinstance(n, int) and not isinstance(n, bool) and 0 <= n <= 40
        valid_rng = rng is None or (isinstance(rng, int) and not isinstance(rng, bool)
                                    and rng >= 0)
        assert not (valid_n and valid_rng)
        return
    xi, values = drawn
    assert xi.shape == (n, pc.dimension) and values.shape == (n, *pc.field_shape)
    for dim, family in enumerate(pc.basis.families):
        lower, upper = family.support
        assert np.all((xi[:, dim] >= lower) & (xi[:, dim] <= upper))
    np.testing.assert_array_equal(pc(xi), values)
    if isinstance(rng, int):
        np.testing.assert_array_equal(pc.sample(n, rng)[0], xi)


@SETTINGS
@given(expansions(), st.sampled_from(CORRUPTIONS), st.integers(0, 10**6))
def test_evaluation_and_regression_are_refused_or_exact(expansion, how, index) -> None:
    pc, rule = expansion
    xi = _corrupt(rule.nodes, how, index)
    at_nodes = pce_error_or(lambda: pc(xi), "xi")
    if at_nodes is None:
        assert how not in ROWS_ONLY, how
        return
    assert how in ROWS_ONLY, how
    flat_field = int(np.prod(pc.field_shape))
    np.testing.assert_allclose(at_nodes.reshape(at_nodes.shape[0], flat_field),
                               pc.basis.evaluate(xi) @ pc.coefficients.reshape(len(pc), -1))
    fitted = pce_error_or(lambda: pce.regress(xi, at_nodes, pc.basis), "xi", "values")
    if fitted is not None:  # the nodes of a rule exact for the basis make full rank
        scale = max(np.abs(pc.coefficients).max(), 1e-300)
        np.testing.assert_allclose(fitted.coefficients, pc.coefficients, atol=1e-8 * scale)


@FEW
@given(expansions(), st.one_of(st.just(None), JUNK, st.just("legendre")),
       st.sampled_from(["rule", "basis", "coefficients"]))
def test_wrong_objects_in_place_of_rules_bases_or_coefficients(expansion, junk, slot) -> None:
    pc, rule = expansion
    values = pc(rule.nodes)
    if slot == "rule":
        assert pce_error_or(lambda: pce.project(values, junk, pc.basis), "rule") is None
    elif slot == "basis":
        assert pce_error_or(lambda: pce.project(values, rule, junk), "basis") is None
        assert pce_error_or(lambda: pce.PolynomialChaos(pc.coefficients, junk), "basis") is None
    else:
        built = pce_error_or(lambda: pce.PolynomialChaos(junk, pc.basis), "coefficients")
        assert built is None or len(pc.basis) == 1


# -- families, recurrences, grid measures --------------------------------------------------

@SETTINGS
@given(families(), st.one_of(st.integers(0, 7), JUNK),
       st.one_of(st.floats(-2, 2), st.lists(st.floats(-2, 2), min_size=1, max_size=4), JUNK))
def test_family_evaluation_is_refused_or_matches_its_polynomial_forms(family, degree, xi) -> None:
    table = pce_error_or(lambda: family.evaluate(xi, degree), "xi", "degree", "n")
    if table is None:
        return
    x = np.asarray(xi, dtype=np.float64)
    assert table.shape == (*x.shape, degree + 1) and np.all(table[..., 0] == 1.0)
    values, slopes = pce.evaluate_with_derivative(family, x, degree)
    np.testing.assert_allclose(values, table, rtol=1e-12, atol=1e-12)
    # ψ'_k by central differences, on the family's own scale
    a, b = family.recurrence_coefficients(2)
    step = 1e-6 * max(float(np.sqrt(b[1])), abs(float(a[0])), 1e-300)
    centre = a[0] + np.sqrt(b[1]) * np.clip(x, -1, 1)
    ahead, behind = family.evaluate(centre + step, degree), family.evaluate(centre - step, degree)
    _, slope_at = pce.evaluate_with_derivative(family, centre, degree)
    size = np.abs(ahead).max() / np.sqrt(b[1])
    np.testing.assert_allclose((ahead - behind) / (2 * step), slope_at, atol=1e-5 * size)


@SETTINGS
@given(st.one_of(st.floats(1e-9, 1e3), st.floats(-1e3, 0.0), JUNK),
       st.one_of(st.floats(-0.99, 10), st.floats(-1e3, -1.0), JUNK),
       st.integers(1, 8))
def test_askey_factories_are_refused_or_give_probability_measures(shape, alpha, n) -> None:
    for build, arguments in ((lambda: pce.laguerre_family(shape), ("shape",)),
                             (lambda: pce.jacobi_family(alpha, 0.5), ("alpha",))):
        family = pce_error_or(build, *arguments)
        if family is None:
            continue
        a, b = family.recurrence_coefficients(n + 1)
        assert b[0] == 1.0 and np.all(b[1:] > 0) and np.all(np.isfinite(a))
        nodes, weights = pce.gauss_rule_1d(family, n)
        assert abs(weights.sum() - 1.0) < 1e-13
        assert _orthonormality_error(family, nodes, weights, n - 1) < _tolerance(family, n)


_bad_recurrences = st.sampled_from(["nan_a", "nan_b", "inf_b", "negative_b", "b0", "short",
                                    "raises", "good"])


@FEW
@given(_bad_recurrences, st.integers(0, 10**9),
       st.one_of(st.just((-1.0, 1.0)), st.just((1.0, -1.0)), st.just((0.0, np.nan)), JUNK))
def test_register_family_is_refused_or_registers_a_usable_family(kind, tag, support) -> None:
    def recurrence(n: int) -> tuple[np.ndarray, np.ndarray]:
        a, b = np.zeros(n), np.r_[1.0, np.full(max(n - 1, 0), 0.25)][:n]
        if kind == "nan_a":
            a[-1] = np.nan
        elif kind in ("nan_b", "inf_b", "negative_b") and n > 1:
            b[-1] = {"nan_b": np.nan, "inf_b": np.inf, "negative_b": -0.25}[kind]
        elif kind == "b0":
            b[0] = 0.5
        elif kind == "short":
            return a[:-1], b[:-1]
        elif kind == "raises":
            raise ZeroDivisionError("bad recurrence")
        return a, b

    name = f"property_family_{tag}"

    def build() -> pce.OrthonormalFamily:
        family = pce.OrthonormalFamily(name, "test", recurrence, support,
                                       lambda rng, shape: rng.uniform(-1, 1, shape))
        return pce.register_family(family)

    try:
        family = pce_error_or(build, "family")
        if family is None:
            assert kind != "good" or support != (-1.0, 1.0)
            return
        assert kind == "good" and pce.get_family(name) is family
        nodes, weights = pce.gauss_rule_1d(name, 4)
        assert abs(weights.sum() - 1.0) < 1e-13
        assert _orthonormality_error(family, nodes, weights, 3) < 1e-12
    finally:
        pce.FAMILIES.pop(pce.family_key(name), None)


@SETTINGS
@given(st.integers(0, 2**31 - 1), st.sampled_from(["ok", "negative", "nan", "zero", "ragged",
                                                   "string", "huge", "shape"]),
       st.one_of(st.integers(1, 6), JUNK))
def test_grid_measures_are_refused_or_have_the_grid_s_moments(seed, how, n) -> None:
    rng = np.random.default_rng(seed)
    nodes = np.sort(rng.uniform(-3, 3, 40)) * 10.0 ** rng.integers(-9, 2)
    weights = rng.random(40)
    bad: object = weights
    if how == "negative":
        bad = weights - 2.0
    elif how == "nan":
        bad = np.where(np.arange(40) == seed % 40, np.nan, weights)
    elif how == "zero":
        bad = np.zeros(40)
    elif how == "ragged":
        bad = [list(weights[:20]), list(weights[20:25])]
    elif how == "string":
        bad = ["w"] * 40
    elif how == "huge":
        bad = np.full(40, 1e308)
    elif how == "shape":
        bad = weights[:, None]
    ess = pce_error_or(lambda: pce.effective_sample_size(bad), "weights")
    if ess is not None:
        assert ess == 0.0 or 1.0 - 1e-12 <= ess <= 40 + 1e-9
    recurrence = pce_error_or(lambda: pce.stieltjes_recurrence(nodes, bad, n), "weights", "n",
                              "nodes")
    if recurrence is None:
        return
    assert how in ("ok", "huge")
    w = np.asarray(bad, dtype=np.float64) / np.sum(np.asarray(bad) / 1e300) / 1e300
    a, b = recurrence
    mean = float(w @ nodes)
    spread = float(np.sqrt(w @ (nodes - mean) ** 2))
    assert abs(a[0] - mean) <= 1e-12 * (abs(mean) + spread)
    if n > 1:
        assert abs(b[1] - spread**2) <= 1e-10 * spread**2


@FEW
@given(st.sampled_from(STANDARD), st.one_of(st.integers(0, 8), JUNK),
       st.floats(-0.9, 0.9))
def test_monomial_form_is_refused_or_equals_the_recurrence(name, degree, x) -> None:
    family = pce.get_family(name)
    table = pce_error_or(lambda: pce.monomial_matrix(family, degree), "degree")
    if table is None:
        return
    assert table.shape == (degree + 1, degree + 1) and np.allclose(np.triu(table, 1), 0.0)
    xi = np.array([x, 0.5 * x + 0.5, 2.0 * x + 2.5]) if name.startswith("laguerre") else \
        np.array([x, -x, 0.3])
    np.testing.assert_allclose(xi[:, None] ** np.arange(degree + 1) @ table.T,
                               family.evaluate(xi, degree), rtol=1e-9, atol=1e-9)


@SETTINGS
@given(st.lists(st.sampled_from(STANDARD), min_size=1, max_size=2), st.integers(1, 5),
       st.integers(0, 5))
def test_check_exactness_refuses_exactly_the_aliased_projections(names, n, order) -> None:
    rule, basis = pce.gauss_rule(names, n), pce.total_degree(names, order)
    accepted = pce_error_or(lambda: pce.check_exactness(rule, basis) or True, "order")
    refused = accepted is None
    assert refused == (2 * order > 2 * n - 1)
    if not refused:  # alias-free: the projection of Ψ_α Ψ_β sums is exact
        psi = basis.evaluate(rule.nodes)
        np.testing.assert_allclose(psi.T @ (rule.weights[:, None] * psi), np.eye(len(basis)),
                                   atol=1e-9)
