"""Latin-hypercube collocation pools: sizes, node placement, stratification, targets."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import get_case
from pinnpce.pinn.collocation import build_pools

NODES = np.polynomial.legendre.leggauss(5)[0]


def test_nodes_only_pool_reuses_every_point_at_every_node():
    case = get_case("burgers")
    pools = build_pools(case, NODES, 100, 20, 10, xi_sampling="nodes", seed=0)
    assert pools.interior.shape == (500, 3)
    assert pools.ic.shape == (100, 3) and pools.ic_targets.shape == (100, 1)
    assert pools.bc_low.shape == (50, 3)
    xt = pools.interior[:, :2].reshape(5, 100, 2)
    np.testing.assert_array_equal(xt, np.broadcast_to(xt[0], xt.shape))
    np.testing.assert_array_equal(pools.interior[:, 2], np.repeat(NODES, 100))
    # Latin hypercube: each of the 100 strata of x and of t holds exactly one point.
    for col, length in ((0, case.L), (1, case.T)):
        strata = np.floor(xt[0, :, col] / length * 100).astype(int)
        np.testing.assert_array_equal(np.sort(strata), np.arange(100))


def test_mixed_pool_covers_the_support():
    case = get_case("kdv")
    pools = build_pools(case, NODES, 200, 40, 20, xi_sampling="mixed", node_fraction=0.25,
                        seed=1)
    xi = pools.interior[:, -1]
    at_nodes = np.isin(xi, NODES)
    assert at_nodes.sum() == round(0.25 * 1000)
    free = xi[~at_nodes]
    assert free.min() >= -1 and free.max() <= 1
    strata = np.floor((free + 1) / 2 * len(free)).astype(int)
    np.testing.assert_array_equal(np.sort(strata), np.arange(len(free)))
    assert pools.interior[:, 0].max() < case.L and pools.interior[:, 1].max() <= case.T


def test_initial_condition_targets_and_boundary_pairs():
    case = get_case("ns")
    pools = build_pools(case, NODES, 50, 30, 40, seed=2)
    assert np.all(pools.ic[:, 2] == 0.0)
    w0 = case.initial_condition(pools.ic[:, 0], pools.ic[:, 1])
    np.testing.assert_allclose(pools.ic_targets, np.column_stack([w0["u"], w0["v"]]))
    rows = np.arange(len(pools.bc_low))
    face = pools.bc_face
    np.testing.assert_array_equal(np.bincount(face), [100, 100])
    assert np.all(pools.bc_low[rows, face] == 0.0)
    np.testing.assert_allclose(pools.bc_high[rows, face], 2 * np.pi)
    other = 1 - face
    np.testing.assert_array_equal(pools.bc_low[rows, other], pools.bc_high[rows, other])


def test_burgers_targets_depend_on_xi_and_seed_reproduces():
    case = get_case("burgers")
    a = build_pools(case, NODES, 30, 30, 5, seed=3)
    b = build_pools(case, NODES, 30, 30, 5, seed=3)
    np.testing.assert_array_equal(a.interior, b.interior)
    nu = case.parameter.from_standard(a.ic[:, 2])
    np.testing.assert_allclose(a.ic_targets[:, 0], case.exact_solution(a.ic[:, 0], 0.0, nu))
    c = build_pools(case, NODES, 30, 30, 5, seed=4)
    assert not np.array_equal(a.interior, c.interior)


def test_bad_arguments():
    case = get_case("burgers")
    with pytest.raises(ValueError, match="pinn.xi_sampling"):
        build_pools(case, NODES, 10, 10, 10, xi_sampling="grid")
    with pytest.raises(ValueError, match="pinn.node_fraction"):
        build_pools(case, NODES, 10, 10, 10, node_fraction=2.0)
