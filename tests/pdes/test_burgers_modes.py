"""Burgers with further heat modes b_k of the Cole-Hopf potential (M up to 6): still exact."""

from __future__ import annotations

import numpy as np
import pytest

from pinnpce.pdes import get_case
from pinnpce.pdes.base import PDEConfigError, uncertain_parameters
from pinnpce.pdes.burgers import cole_hopf_solution

MODES = {"a": 2.35, "b2": 0.1, "b3": -0.1, "b4": 0.07, "b5": -0.05}


def _residual(case, n: int) -> float:  # noqa: ANN001
    x, t, nu, h = np.linspace(0.0, 4.0, n)[None, :], np.array([[0.7]]), 0.011, 1e-5
    u = case.exact_solution(x, t, nu, **MODES)[0]
    u_t = (case.exact_solution(x, t + h, nu, **MODES)
           - case.exact_solution(x, t - h, nu, **MODES))[0] / (2 * h)
    u_x = np.gradient(u, x[0, 1] - x[0, 0])
    u_xx = np.gradient(u_x, x[0, 1] - x[0, 0])
    return float(np.abs(u_t + u * u_x - nu * u_xx)[5:-5].max())


def test_modes_solve_burgers_and_the_paper_potential_is_bitwise_unchanged() -> None:
    case = get_case("burgers")
    x, t = np.linspace(0, 4, 64, endpoint=False), np.linspace(0, 5, 6)[:, None]
    assert np.array_equal(case.exact_solution(x, t, 0.01), cole_hopf_solution(x, t, 0.01))
    coarse, fine = _residual(case, 401), _residual(case, 1601)
    assert fine < coarse / 12 and fine < 2e-5  # second-order differences: ~16x per 4x finer
    u0 = case.initial_condition(x, nu=0.011, **MODES)["u"]
    np.testing.assert_allclose(u0, case.exact_solution(x, 0.0, 0.011, **MODES), rtol=1e-14)
    assert not np.allclose(u0, case.exact_solution(x, 0.0, 0.011, a=2.35))  # the modes count


def test_each_mode_range_is_one_more_dimension() -> None:
    pde = {"a_range": [2.3, 2.9]}
    for m, name in zip((3, 4, 5, 6), ("b2", "b3", "b4", "b5"), strict=True):
        pde[f"{name}_range"] = [-0.1, 0.1]
        names = [p.name for p in uncertain_parameters(get_case("burgers", **pde))]
        assert len(names) == m and names[-1] == name


def test_a_potential_that_can_vanish_is_refused_naming_the_key() -> None:
    with pytest.raises(PDEConfigError, match=r"pde.a_range: .*sum_k max\|b_k\| \(0.2\)"):
        get_case("burgers", a_range=[2.0, 2.9], b2_range=[-0.2, 0.2])
    get_case("burgers", a_range=[2.05, 2.9], b2_range=[-0.2, 0.2])  # 2.05 > 1.81 + 0.2
