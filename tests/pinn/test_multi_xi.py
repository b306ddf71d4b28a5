"""Several uncertain parameters (M = 2, Burgers nu and the Cole-Hopf amplitude a): pools,
network, a few training steps on a tiny network, projection with the tensor and the Smolyak
rule, and the config checks that refuse what M > 1 cannot take. Cheap (a few seconds)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from pinnpce import pce
from pinnpce.config import (
    ConfigError,
    applicable_stages,
    load_config,
    multi_xi_cases,
    validate_config,
)
from pinnpce.pdes import CASES, get_case, output_grid
from pinnpce.pinn.collocation import build_pools
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.network import NetworkConfig, NetworkConfigError, ParametricMLP
from pinnpce.pinn.surrogate import ParametricSurrogate, project_to_fields
from pinnpce.pinn.training import make_network, train
from pinnpce.pinn.xi_rules import (
    QuadratureSettingsError,
    pce_basis,
    quadrature_rule,
    rule_size,
    xi_families,
)
from pinnpce.stages.train import validation_set

A_RANGE = (1.9, 2.5)
TINY = {"hidden": [12, 12], "fourier_modes": 3, "ic": "soft", "n_interior": 40, "n_ic": 8,
        "n_bc": 4, "batch_interior": 96, "batch_ic": 32, "steps": 6, "lm_steps": 2,
        "lm_batch": 32, "lbfgs_steps": 2, "val_every": 3, "val_nx": 8, "val_nt": 5}


@pytest.fixture(scope="module")
def case():  # noqa: ANN201
    return get_case("burgers", a_range=list(A_RANGE))


def test_rule_and_basis_in_two_dimensions(case) -> None:  # noqa: ANN001
    assert xi_families(case) == ["legendre", "legendre"]
    tensor = quadrature_rule(case, {"n_nodes": 4})
    assert tensor.nodes.shape == (16, 2)
    smolyak = quadrature_rule(case, {"n_nodes": 4, "rule": "smolyak", "level": 4})
    assert smolyak.nodes.shape == (29, 2) and smolyak.total_degree >= 7
    assert len(pce_basis(case, {"order": 3})) == 10  # C(2 + 3, 3)
    hyperbolic = pce_basis(case, {"order": 3, "index_set": "hyperbolic", "hyperbolic_q": 0.5})
    assert 3 <= len(hyperbolic) < 10 and hyperbolic.dimension == 2
    with pytest.raises(QuadratureSettingsError, match="quadrature.rule: smolyak needs"):
        quadrature_rule(case, {"n_nodes": 4, "rule": "smolyak"})
    with pytest.raises(QuadratureSettingsError, match="max_points = 10: the tensor Gauss"):
        quadrature_rule(case, {"n_nodes": 4, "max_points": 10})
    with pytest.raises(QuadratureSettingsError, match="pce.index_set: hyperbolic needs"):
        pce_basis(case, {"order": 3, "index_set": "hyperbolic"})
    # M = 1: the one-parameter rule and basis
    one = get_case("burgers")
    rule = quadrature_rule(one, {"n_nodes": 5})
    reference = pce.gauss_rule(["legendre"], n=5)
    assert np.array_equal(rule.nodes, reference.nodes)
    assert np.array_equal(rule.weights, reference.weights)


def test_pools_carry_both_xi_columns(case) -> None:  # noqa: ANN001
    nodes = quadrature_rule(case, {"n_nodes": 3}).nodes
    pools = build_pools(case, nodes, n_interior=10, n_ic=6, n_bc=2, seed=1)
    assert pools.interior.shape == (90, 4) and pools.ic.shape == (54, 4)  # [x, t, xi_1, xi_2]
    at_nodes = pools.interior[:45, 2:]  # node_fraction 0.5: the first half sits at the nodes
    assert {tuple(r) for r in at_nodes} == {tuple(r) for r in nodes}
    free = pools.interior[45:, 2:]
    assert np.all(np.abs(free) <= 1.0) and np.unique(free[:, 1]).size == 45
    # IC targets: u_0(x; nu(xi_1), a(xi_2)), the amplitude read from the second column
    nu = case.parameter.from_standard(pools.ic[:, 2])
    a = A_RANGE[0] + (A_RANGE[1] - A_RANGE[0]) * (pools.ic[:, 3] + 1) / 2
    expected = case.initial_condition(pools.ic[:, 0], nu=nu, a=a)["u"]
    np.testing.assert_allclose(pools.ic_targets[:, 0], expected, rtol=1e-13, atol=1e-15)
    with pytest.raises(ValueError, match=r"nodes must have shape \(N_s, 2\)"):
        build_pools(case, nodes[:, 0], n_interior=4, n_ic=2, n_bc=2)


def test_network_takes_m_xi_columns(case, assert_taylor_matches_autograd) -> None:  # noqa: ANN001
    model = make_network(case, pinn_config_from_params(TINY)).double()
    assert model.config.n_xi == 2 and model.config.xi_scales == (1.0,)
    points = torch.rand(7, 4, dtype=torch.float64) * torch.tensor([4.0, 5.0, 2.0, 2.0]) \
        - torch.tensor([0.0, 0.0, 1.0, 1.0])
    assert model(points).shape == (7, 1)
    shifted = points.clone()
    shifted[:, 3] += 0.3
    assert not torch.allclose(model(points), model(shifted))  # xi_2 enters the network
    assert_taylor_matches_autograd(model, case, points)
    restored = ParametricMLP(NetworkConfig.from_dict(model.config.to_dict()))
    assert restored.config == model.config
    with pytest.raises(NetworkConfigError, match="pinn.pce_output is one-dimensional in xi"):
        NetworkConfig(lengths=(4.0,), T=5.0, n_outputs=1, n_xi=2, xi_scales=(1.0,),
                      pce_order=2)


@pytest.mark.parametrize("quadrature", [{"n_nodes": 4},
                                        {"n_nodes": 4, "rule": "smolyak", "level": 4}])
def test_train_and_project_in_two_dimensions(case, quadrature, tmp_path) -> None:  # noqa: ANN001
    rule = quadrature_rule(case, quadrature)
    cfg = pinn_config_from_params(TINY)
    result = train(case, cfg, rule.nodes, seed=0, device="cpu", progress=False,
                   validation=validation_set(case, rule.nodes, 8, 5))
    assert np.isfinite(result.val_rel_l2) and all(np.isfinite(list(result.final_losses.values())))
    surrogate = ParametricSurrogate(result.model, case, {"a_range": list(A_RANGE)})
    grid = output_grid(case, {"nx": 8, "nt": 3})
    written = project_to_fields(surrogate, {"order": 3, "family": "legendre", **quadrature},
                                grid, tmp_path / "fields.h5")
    assert written["nodes"].shape == (rule.n_nodes, 2)
    assert written["coefficients"].shape == (10, 1, 3, 8)
    assert written["multi_indices"].shape == (10, 2)
    # the projection reproduces the quadrature mean of the node fields (coefficient 0)
    mean = np.tensordot(rule.weights, written["node_fields"], axes=1)
    np.testing.assert_allclose(written["mean"], mean, rtol=1e-10, atol=1e-14)
    # evaluate at (n, 2) xi: the same values as the node fields at the nodes
    np.testing.assert_allclose(surrogate.evaluate(grid, rule.nodes[:3]),
                               written["node_fields"][:3], rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match=r"xi must have shape \(n, 2\)"):
        surrogate.evaluate(grid, rule.nodes[:, :1])


def _burgers_only(**edits: object) -> dict:
    base = load_config(["config/config.yaml"], known_cases=dict(CASES), rule_size=rule_size)
    config = copy.deepcopy(base)
    config["cases"] = ["burgers"]
    for other in ("kdv", "ns", "allen_cahn"):
        config.pop(other, None)
    for path, value in edits.items():
        section = config["burgers"]
        *head, last = path.split("__")
        for key in head:
            section = section.setdefault(key, {})
        section[last] = value
    return config


M2 = {"pde__a_range": list(A_RANGE), "pinn__ic": "soft"}


@pytest.mark.parametrize(("edits", "message"), [
    ({"pde__a_range": list(A_RANGE), "pinn__ic_xi_points": 65},
     "burgers.pinn.ic_xi_points = 65: the hard initial condition's Chebyshev interpolant in "
     "M = 2 dimensions has 65^2 = 4225 nodes, above the budget of 4096"),
    ({**M2, "pinn__pce_output": 2}, "burgers.pinn.pce_output: the PCE-structured output is 1-D"),
    ({**M2, "pde__b_range": [1.0, 2.0]}, "burgers.pde.b_range: the burgers case has no "
                                         "parameter 'b_range'"),
    ({**M2, "pde__a_jacobi_alpha": 1.0}, "burgers.pde.a_jacobi_alpha: applies only to family "
                                         "jacobi, but burgers.pde.a_family is 'legendre'"),
    ({**M2, "quadrature__rule": "smolyak", "quadrature__level": 3},
     "burgers.quadrature.level = 3 is too small for burgers.pce.order = 3"),
    ({**M2, "quadrature__max_points": 20}, "burgers.quadrature.max_points = 20: the tensor "
                                           "rule in M = 2 dimensions has 25 nodes"),
    ({**M2, "quadrature__rule": "smolyak", "quadrature__level": 4,
      "quadrature__max_points": 20}, "the smolyak rule in M = 2 dimensions has 29 nodes"),
    ({**M2, "pde__a_range": [1.5, 2.5]}, "burgers.pde.a_range: the Cole-Hopf amplitude a "
                                         "must exceed"),
    ({**M2, "reference__method": "spectral"}, "burgers.reference.method: with M = 2"),
])
def test_bad_multi_parameter_config_is_one_line_before_any_job(edits: dict, message: str
                                                               ) -> None:
    with pytest.raises(ConfigError) as err:
        validate_config(_burgers_only(**edits), known_cases=dict(CASES), rule_size=rule_size)
    text = str(err.value)
    assert message in text and "\n" not in text


def test_multi_parameter_case_leaves_out_single_xi_stages() -> None:
    config = validate_config(_burgers_only(**M2), known_cases=dict(CASES), rule_size=rule_size)
    assert applicable_stages(config, dict(CASES)) == {
        "burgers": ("train", "reference", "project", "validate", "smpc")}
    assert multi_xi_cases(config, dict(CASES)) == ("burgers",)
    paper = load_config(["config/config.yaml"], known_cases=dict(CASES))
    from pinnpce.config import SINGLE_XI_STAGES

    assert multi_xi_cases(paper, dict(CASES)) == ()
    for stages in applicable_stages(paper, dict(CASES)).values():  # M = 1: every one-xi stage
        assert {"decay", "smpc", "baseline"} <= set(stages) and set(SINGLE_XI_STAGES) & set(stages)
    ablation = load_config(["config/config.yaml", "config/ablations/burgers_m2.yaml"],
                           known_cases=dict(CASES), rule_size=rule_size)
    assert ablation["run"] == "burgers_m2" and ablation["cases"] == ["burgers"]


def test_scaling_row_has_m_n_p_and_n_s() -> None:
    from pinnpce.reporting import scaling_rows
    from pinnpce.stages.tables import scaling_spec

    section = {"pde": {"a_range": list(A_RANGE)}, "quadrature": {"n_nodes": 5},
               "pce": {"order": 3}}
    row = scaling_rows({"burgers": scaling_spec("burgers", section)})[0]
    assert (row.M, row.P, row.N_P, row.N_s) == (2, 3, 10, 25)
    assert row.distribution_text() == "ν ~ U[0.008, 0.012]; a ~ U[1.9, 2.5]"
    section["quadrature"] |= {"rule": "smolyak", "level": 4}
    assert scaling_rows({"burgers": scaling_spec("burgers", section)})[0].N_s == 29
    one = scaling_rows({"burgers": scaling_spec("burgers", {"quadrature": {"n_nodes": 5},
                                                            "pce": {"order": 3}})})[0]
    assert (one.M, one.N_P, one.N_s, one.distribution_text()) == (1, 4, 5, "ν ~ U[0.008, 0.012]")
