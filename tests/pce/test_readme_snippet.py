"""The usage snippets of docs/INTERFACES.md and README.md run as documented."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from pinnpce import pce


def test_interfaces_snippet_runs_with_documented_shapes() -> None:
    rule = pce.gauss_rule(["legendre"], n=5)
    assert rule.nodes.shape == (5, 1) and rule.weights.shape == (5,)
    assert abs(rule.weights.sum() - 1.0) < 1e-15
    basis = pce.total_degree(["legendre"], order=3)
    assert len(basis) == 4 and basis.multi_indices.shape == (4, 1)
    xi_field = np.linspace(0.0, 1.0, 6)
    values = np.sin(rule.nodes[:, :1] + xi_field[None, :]).reshape(5, 2, 3)  # (N_s, *field)
    assert basis.evaluate(rule.nodes).shape == (5, 4)
    pc = pce.project(values, rule, basis)
    assert pc.coefficients.shape == (4, 2, 3)
    assert pc.mean().shape == (2, 3) and pc.var().shape == (2, 3) and pc.std().shape == (2, 3)
    assert pc.cov().shape == (6, 6)
    assert np.isclose(pc.cov_trace(), np.trace(pc.cov()), rtol=1e-14)
    xi = np.array([[0.1], [-0.3]])
    assert pc(xi).shape == (2, 2, 3)
    sample_xi, sample_values = pc.sample(7, np.random.default_rng(0))
    assert sample_xi.shape == (7, 1) and sample_values.shape == (7, 2, 3)
    indices = pc.sobol()
    assert indices["first"].shape == (1, 2, 3) and indices["total"].shape == (1, 2, 3)
    regressed = pce.regress(sample_xi, sample_values, basis)
    assert regressed.coefficients.shape == (4, 2, 3)
    assert issubclass(pce.PCEError, ValueError)


def test_save_load_round_trip(tmp_path) -> None:
    rule = pce.gauss_rule(["legendre", "hermite"], n=[4, 5])
    basis = pce.total_degree(["legendre", "hermite"], order=3)
    values = np.cos(rule.nodes @ np.array([[0.4, 0.2, -0.1], [0.3, 0.0, 0.5]]))
    pc = pce.project(values, rule, basis)
    path = tmp_path / "chaos.h5"
    pc.save(path, provenance={"config": {"order": 3}, "seed": 0})
    loaded = pce.PolynomialChaos.load(path)
    np.testing.assert_array_equal(loaded.coefficients, pc.coefficients)
    np.testing.assert_array_equal(loaded.multi_indices, pc.multi_indices)
    assert loaded.families == ("legendre", "hermite")


README = Path(__file__).resolve().parents[2] / "README.md"


def _pce_section() -> str:
    text = README.read_text()
    start = text.index("### pinnpce.pce\n")
    end = text.index("\n## ", start)
    return text[start:end]


def test_readme_pce_block_runs_and_its_quoted_error_is_the_real_one(tmp_path, monkeypatch):
    section = _pce_section()
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)  # the documented usage, verbatim
    pc, rule, basis = namespace["pc"], namespace["rule"], namespace["basis"]
    assert rule.nodes.shape == (5, 1) and rule.weights.shape == (5,) and len(basis) == 4
    assert pc.coefficients.shape == (4, 51) and pc.cov().shape == (51, 51)
    assert (tmp_path / "chaos.h5").exists()
    quoted = re.search(r"gives `(order P=3.*?)`", " ".join(section.split())).group(1)
    with pytest.raises(pce.PCEError) as err:
        pce.project(namespace["values"][:3], pce.gauss_rule(["legendre"], n=3), basis)
    assert str(err.value) == quoted


def test_readme_askey_and_sparse_grid_block_runs_as_documented() -> None:
    blocks = re.findall(r"```python\n(.*?)```", _pce_section(), re.S)
    assert len(blocks) == 2
    namespace: dict = {"np": np, "pce": pce}
    exec(compile(blocks[1], str(README), "exec"), namespace)
    assert namespace["rule"].nodes.shape == (16, 2)
    assert namespace["rule"].family_names == ("jacobi(alpha=1.0,beta=2.0)", "laguerre(shape=3.0)")
    assert namespace["xi"].shape == (1000,)
    grid = namespace["grid"]
    assert (grid.n_nodes, grid.total_degree) == (39, 7)
    assert pce.gauss_rule(["legendre"] * 3, n=4).n_nodes == 64

