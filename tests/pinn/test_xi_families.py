"""The PINN's ξ handling with the Jacobi, Laguerre and log-normal parameter families.

Collocation draws free ξ by the family's inverse CDF (tails of probability 1e-12 clipped
for unbounded ξ), the hard initial condition is fitted on the same interval, nodes
outside it are warned about, and the PCE-structured output evaluates any family's ψ_k.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy import stats

from pinnpce import pce
from pinnpce.pdes import get_case
from pinnpce.pinn.collocation import XI_TAIL, build_pools
from pinnpce.pinn.initial import xi_range_for
from pinnpce.pinn.pce_output import gauss_rule, orthonormal_basis

SETTINGS = {
    "jacobi": {"jacobi_alpha": 2.0, "jacobi_beta": 0.5},
    "laguerre": {"laguerre_shape": 3.0},
    "lognormal": {},
}


@pytest.mark.parametrize("family", list(SETTINGS))
def test_free_collocation_xi_follow_the_family(family) -> None:
    case = get_case("kdv", family=family, **SETTINGS[family])
    nodes = pce.gauss_rule_1d(case.parameter.pce_family, 4)[0]
    pools = build_pools(case, nodes, 500, 20, 10, xi_sampling="mixed", node_fraction=0.2,
                        seed=4)
    xi = pools.interior[:, -1]
    free = xi[~np.isin(xi, nodes)]
    assert free.size == 1600
    lo, hi = xi_range_for(case.parameter.pce_family)
    assert free.min() >= lo and free.max() <= hi
    pce.get_family(case.parameter.pce_family).check_support(free)
    # Latin hypercube in u = CDF(ξ): one point per stratum of the family's CDF
    cdf = {"jacobi": lambda v: stats.beta.cdf((v + 1) / 2, 1.5, 3.0),
           "laguerre": lambda v: stats.gamma.cdf(v, 3.0),
           "lognormal": stats.norm.cdf}[family]
    strata = np.floor(cdf(free) * free.size).astype(int)
    np.testing.assert_array_equal(np.sort(strata), np.arange(free.size))


def test_paper_collocation_is_unchanged() -> None:
    """Legendre: ξ = 2u - 1 exactly as before (the same Latin hypercube draws)."""
    from scipy.stats import qmc

    case = get_case("burgers")
    nodes = np.polynomial.legendre.leggauss(5)[0]
    pools = build_pools(case, nodes, 40, 8, 4, xi_sampling="mixed", node_fraction=0.5, seed=9)
    rng = np.random.default_rng(9)
    qmc.LatinHypercube(d=2, seed=rng).random(100)  # the node part's hypercube (n_at_nodes)
    free = qmc.LatinHypercube(d=3, seed=rng).random(100)
    np.testing.assert_array_equal(pools.interior[100:, -1], 2.0 * free[:, 2] - 1.0)


@pytest.mark.parametrize(("family", "expected"), [
    ("legendre", (-1.0, 1.0)), ("hermite", (-8.0, 8.0)),
    ("jacobi(alpha=2.0,beta=0.5)", (-1.0, 1.0)),
    ("laguerre(shape=3.0)", (0.0, float(stats.gamma.ppf(1 - XI_TAIL, 3.0)))),
])
def test_xi_interval_of_each_family(family, expected) -> None:
    np.testing.assert_allclose(xi_range_for(family), expected, rtol=1e-12)


def test_nodes_outside_the_fitted_interval_are_warned_about() -> None:
    case = get_case("kdv", family="laguerre", laguerre_shape=1.0)
    nodes = pce.gauss_rule_1d(case.parameter.pce_family, 12)[0]   # 2 nodes above 27.6
    with pytest.warns(UserWarning, match=r"xi: 2 Gauss node\(s\) \(max \|xi\| = 37\.1\) lie "
                                         r"outside \[0, 27\.63\]"):
        build_pools(case, nodes, 24, 12, 12, seed=0)


@pytest.mark.parametrize("family", ["jacobi(alpha=2.0,beta=0.5)", "laguerre(shape=3.0)"])
def test_pce_output_basis_and_rule_of_an_askey_family(family) -> None:
    xi = torch.linspace(-0.9 if "jacobi" in family else 0.0, 0.9 if "jacobi" in family else 9.0,
                        7, dtype=torch.float64)
    psi = orthonormal_basis(family, xi, 5).numpy()
    np.testing.assert_allclose(psi, pce.get_family(family).evaluate(xi.numpy(), 5), rtol=1e-14)
    nodes, weights = gauss_rule(family, 6)
    ref = pce.gauss_rule_1d(family, 6)
    np.testing.assert_array_equal(nodes, ref[0])
    np.testing.assert_array_equal(weights, ref[1])
    with pytest.raises(ValueError, match=r"pce_output: parameter family 'gamma': family: "
                                         r"unknown polynomial family"):
        orthonormal_basis("gamma", xi, 2)


def test_network_xi_scale_per_family() -> None:
    from pinnpce.pinn.config import pinn_config_from_params
    from pinnpce.pinn.training import make_network

    cfg = pinn_config_from_params(dict(hidden=(8,), fourier_modes=1, ic="soft"))
    scales = {}
    for family, settings in {"legendre": {}, "hermite": {}, **SETTINGS}.items():
        case = get_case("kdv", family=family, **settings)
        scales[family] = make_network(case, cfg).config.xi_scale
    assert scales == {"legendre": 1.0, "hermite": 3.0, "jacobi": 1.0,
                      "laguerre": pytest.approx(3.0 * np.sqrt(3.0)), "lognormal": 3.0}
