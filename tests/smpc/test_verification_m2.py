"""The paper-verification loop with M = 2 uncertain parameters: its exact node fields are the
closed form at every parameter of each node (Burgers' ν and a, Taylor–Green's ν and A_0), and
the smpc stage runs it; M = 1 keeps the ν-only closed form bitwise."""

from __future__ import annotations

import numpy as np
import pytest
from paper_sections import paper_params

from pinnpce import pce
from pinnpce.io import write_artifact
from pinnpce.pdes import get_case, output_grid
from pinnpce.pdes.base import exact_fields, uncertain_parameters
from pinnpce.pdes.burgers import cole_hopf_solution
from pinnpce.smpc.experiments.experiment import verification_fields
from pinnpce.stages import smpc as smpc_stage

M2_PDE = {"ns": {"amplitude_range": [0.9, 1.1]}, "burgers": {"a_range": [1.9, 2.5]}}


def surrogate_fields(name: str, nx: int) -> dict:
    """pce_fields datasets of a 3 x 3 rule whose node fields ignore the second parameter (the
    closed form at ν_j and the fixed field): what a verification that dropped it would use."""
    case = get_case(name, **M2_PDE[name])
    grid = output_grid(case, {"nx": nx, "ny": nx, "nt": 26})
    rule = pce.gauss_rule(["legendre", "legendre"], n=3)
    basis = pce.total_degree(["legendre", "legendre"], order=2)
    nu = case.parameter.from_standard(rule.nodes[:, 0])
    return {**grid, "nodes": rule.nodes, "weights": rule.weights,
            "multi_indices": basis.multi_indices, "node_fields": exact_fields(case, grid, nu)}


def second_parameter(name: str, nodes: np.ndarray) -> np.ndarray:
    """(N_s,) the physical second parameter (a or A_0) of ``nodes (N_s, 2)``."""
    return uncertain_parameters(get_case(name, **M2_PDE[name]))[1].from_standard(nodes[:, 1])


def test_ns_m2_verification_fields_start_at_each_nodes_amplitude() -> None:
    fields = surrogate_fields("ns", 8)
    exact = verification_fields(get_case("ns", **M2_PDE["ns"]), fields)["node_fields"]
    a0 = second_parameter("ns", fields["nodes"])
    nu = 0.008 + 0.002 * (fields["nodes"][:, 0] + 1.0)
    xx, yy = np.meshgrid(fields["x"], fields["y"], indexing="ij")
    decay = np.exp(-2.0 * nu[:, None] * fields["t"][None])              # (N_s, nt)
    u = -(a0[:, None] * decay)[:, :, None, None] * np.sin(yy) * np.cos(xx)
    np.testing.assert_allclose(exact[:, 0], u, rtol=1e-13, atol=1e-15)
    # the nodes' initial amplitudes span A_0's range, which the ν-only fields do not
    assert np.ptp(exact[:, 0, 0].max(axis=(1, 2))) > 0.15
    assert np.abs(exact - fields["node_fields"]).max() > 0.05


def test_burgers_m2_verification_fields_use_each_nodes_cole_hopf_constant() -> None:
    fields = surrogate_fields("burgers", 32)
    exact = verification_fields(get_case("burgers", **M2_PDE["burgers"]), fields)["node_fields"]
    a = second_parameter("burgers", fields["nodes"])
    nu = 0.008 + 0.002 * (fields["nodes"][:, 0] + 1.0)
    for j in range(a.size):
        u = cole_hopf_solution(fields["x"][None], fields["t"][:, None], nu[j], t_shift=5.0,
                               amplitude=a[j])
        np.testing.assert_allclose(exact[j, 0], u, rtol=1e-12, atol=1e-15)
    assert np.abs(exact - fields["node_fields"]).max() > 1e-3


def test_verification_fields_refuse_nodes_of_another_dimension() -> None:
    fields = surrogate_fields("ns", 8)
    with pytest.raises(ValueError, match="M = 2 uncertain parameters"):
        verification_fields(get_case("ns", **M2_PDE["ns"]), {**fields,
                                                             "nodes": fields["nodes"][:, :1]})


def test_m1_verification_fields_are_the_nu_only_closed_form(ns_fields: dict) -> None:
    case = get_case("ns")
    nu = case.parameter.from_standard(ns_fields["nodes"][:, 0])
    grid = {k: ns_fields[k] for k in ("t", "x", "y")}
    np.testing.assert_array_equal(verification_fields(case, ns_fields)["node_fields"],
                                  exact_fields(case, grid, nu))


def test_smpc_stage_runs_the_m2_verification_loop_on_every_parameter(tmp_path) -> None:
    """The stage's verification loop runs for M = 2, and its predicted closed-loop cost (eq.
    smpc_cost, the node spread included) is that of the A_0 spread of the exact fields, not
    that of the surrogate fields here, which drop A_0 (the main loop, feedback none, runs on
    them): with A_0 dropped both would be the same."""
    fields = surrogate_fields("ns", 8)
    path = tmp_path / "fields.h5"
    write_artifact(path, "pce_fields", fields, attrs={"case": "ns"})
    smpc = {"n_true": 4, "n_steps": 10, "open_loop": False, "feedback": "none",
            "verification": True, "chance": {"epsilon_p": 0.0}}
    params = paper_params("ns", "smpc", smpc=smpc, pde=M2_PDE["ns"])
    outputs = {"closed_loop": tmp_path / "c.h5", "metrics": tmp_path / "m.json"}
    metrics = smpc_stage.run("ns", params, {"fields": path}, outputs, log=tmp_path / "log")
    assert metrics["ns.smpc_verification.n_updates"] == 10.0
    assert metrics["ns.smpc_verification.n_fallback"] == 0.0
    dropped = metrics["ns.smpc.closed_loop_cost"]
    verified = metrics["ns.smpc_verification.closed_loop_cost"]
    assert np.isfinite(verified) and verified > 2.0 * dropped
