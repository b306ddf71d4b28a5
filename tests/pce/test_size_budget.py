"""The size budget of pinnpce.pce.limits: absurd rules and bases are refused before allocation."""

from __future__ import annotations

import itertools
import threading
import time
from math import comb, prod

import numpy as np
import pytest

from pinnpce import pce
from pinnpce.pce import limits


@pytest.mark.parametrize(("call", "size"), [
    (lambda: pce.total_degree(["legendre"] * 20, order=20), f"{comb(40, 20):,} points/terms"),
    (lambda: pce.total_degree(["legendre"] * 20, order=20, q=0.5), f"{comb(40, 20):,}"),
    (lambda: pce.smolyak_rule(["legendre"] * 8, level=30), "points/terms"),
    (lambda: pce.gauss_rule(["legendre"] * 12, n=10), f"{10**12:,} points/terms"),
    (lambda: pce.gauss_rule_1d("hermite", 10**6), "7.45e+03 GiB"),
    (lambda: pce.tensor_rule([(np.zeros(1000), np.ones(1000))] * 4), f"{10**12:,}"),
    (lambda: pce.get_family("hermite").evaluate(np.zeros(3), 10**9), "1,000,000,001"),
    (lambda: pce.monomial_matrix(pce.get_family("hermite"), 10**5), "GiB"),
    (lambda: pce.PolynomialChaos(np.ones(2), pce.total_degree(["hermite"], 1)).sample(10**12),
     f"{10**12:,}"),
])
def test_absurd_sizes_fail_fast_with_the_size_and_the_way_to_raise_the_budget(call, size) -> None:
    start = time.perf_counter()
    with pytest.raises(pce.PCEError) as exc:
        call()
    assert time.perf_counter() - start < 0.5
    message = str(exc.value)
    assert "\n" not in message and size in message
    assert "pinnpce.pce.limits.size_budget(" in message and "set_size_budget" in message


def test_the_default_budget_is_documented_and_in_force() -> None:
    assert limits.DEFAULT_BUDGET == limits.SizeBudget(max_points=10**7, max_bytes=2 * 2**30)
    assert limits.current_budget() == limits.DEFAULT_BUDGET
    assert "10^7" in limits.__doc__ and "2 GiB" in limits.__doc__


def test_a_with_block_raises_the_budget_and_restores_it() -> None:
    with pytest.raises(pce.PCEError, match=r"^n: the tensor rule .* 16,777,216 points/terms"):
        pce.gauss_rule(["legendre"] * 8, n=8)
    with limits.size_budget(max_points=2**24) as budget:
        assert budget.max_points == 2**24 and budget.max_bytes == limits.DEFAULT_BUDGET.max_bytes
        with limits.size_budget(max_points=10):  # nested blocks: the innermost is in force
            with pytest.raises(pce.PCEError, match="max_points=10;"):
                pce.total_degree(["legendre"] * 2, order=4)
        assert limits.current_budget() is budget
    assert limits.current_budget() == limits.DEFAULT_BUDGET


def test_set_size_budget_is_process_wide_and_returns_the_previous_one() -> None:
    previous = limits.set_size_budget(max_points=5)
    try:
        assert previous == limits.DEFAULT_BUDGET
        with pytest.raises(pce.PCEError, match=r"^order: .* 6 points/terms"):
            pce.total_degree(["legendre"], order=5)
        seen = []
        thread = threading.Thread(target=lambda: seen.append(limits.current_budget()))
        thread.start()
        thread.join()
        assert seen == [limits.SizeBudget(5, limits.DEFAULT_BUDGET.max_bytes)]
    finally:
        limits.set_size_budget(**vars(limits.DEFAULT_BUDGET))
    assert limits.current_budget() == limits.DEFAULT_BUDGET


def test_a_block_budget_is_private_to_its_thread() -> None:
    seen = []
    with limits.size_budget(max_points=7):
        thread = threading.Thread(target=lambda: seen.append(limits.current_budget()))
        thread.start()
        thread.join()
    assert seen == [limits.DEFAULT_BUDGET]


@pytest.mark.parametrize("bad", [0, -1, 2.5, "10", True, None])
def test_a_budget_must_be_a_positive_int(bad) -> None:
    if bad is None:  # None keeps the value in force
        with limits.size_budget(max_points=bad) as budget:
            assert budget == limits.DEFAULT_BUDGET
        return
    with pytest.raises(pce.PCEError, match=r"^max_points: the size budget must be an int >= 1"):
        with limits.size_budget(max_points=bad):
            pass


@pytest.mark.parametrize("exact", [True, False])
def test_the_tensor_and_basis_budgets_are_exact_limits(exact) -> None:
    slack = 0 if exact else -1
    with limits.size_budget(max_points=5 * 4 * 3 + slack):
        call = lambda: pce.gauss_rule(["legendre", "hermite", "legendre"], n=[5, 4, 3])  # noqa: E731
        if exact:
            assert call().n_nodes == 60
        else:
            with pytest.raises(pce.PCEError, match="60 points/terms"):
                call()
    with limits.size_budget(max_points=comb(3 + 4, 4) + slack):
        call = lambda: pce.total_degree(["legendre"] * 3, order=4)  # noqa: E731
        if exact:
            assert len(call()) == comb(7, 4)
        else:
            with pytest.raises(pce.PCEError, match=f"{comb(7, 4)} points/terms"):
                call()


def _combination_points(sizes: list[list[int]], level: int) -> int:
    """Σ over level vectors L <= |l| <= L+M-1 of Π n_i(l_i), by brute force."""
    dimension = len(sizes)
    total = 0
    for levels in itertools.product(range(1, level + 1), repeat=dimension):
        if level <= sum(levels) <= level + dimension - 1:
            total += prod(sizes[i][lev - 1] for i, lev in enumerate(levels))
    return total


@pytest.mark.parametrize(("families", "level", "rule", "growth", "sizes"), [
    (["legendre"] * 2, 4, "gauss", "slow", [1, 2, 3, 4]),
    (["legendre", "hermite", "legendre"], 3, "gauss", "odd", [1, 3, 5]),
    (["legendre"] * 3, 3, "clenshaw_curtis", "sequence", [1, 3, 5]),
    (["hermite"] * 2, 3, "patterson", "slow", [1, 3, 3]),
    (["hermite"] * 2, 3, "patterson", "sequence", [1, 3, 9]),
])
def test_the_smolyak_count_is_the_combination_technique_s_and_refused_one_over(
        families, level, rule, growth, sizes) -> None:
    points = _combination_points([sizes] * len(families), level)
    with limits.size_budget(max_points=points):
        built = pce.smolyak_rule(families, level, growth=growth, rule=rule)
    assert np.isclose(built.weights.sum(), 1.0, rtol=1e-13)
    assert built.n_nodes <= points
    with limits.size_budget(max_points=points - 1):
        with pytest.raises(pce.PCEError, match=rf"^level: the Smolyak rule of level L={level} "
                                               rf"in M={len(families)} dimensions \(before "
                                               rf"merging\) would have {points:,} points"):
            pce.smolyak_rule(families, level, growth=growth, rule=rule)


def test_the_gauss_weights_table_is_within_the_byte_budget_by_default() -> None:
    n = int(np.sqrt(limits.DEFAULT_BUDGET.max_bytes / 8))  # 16384
    assert n == 16384
    with pytest.raises(pce.PCEError, match=r"^n: the \(16385, 16385\) table"):
        pce.gauss_rule_1d("legendre", n + 1)
    with limits.size_budget(max_bytes=8 * 40 * 40):
        assert pce.gauss_rule_1d("legendre", 40)[0].shape == (40,)
        with pytest.raises(pce.PCEError, match="max_bytes="):
            pce.gauss_rule_1d("legendre", 41)
