"""Model file, ``load_surrogate(...).evaluate(grid, xi)`` and the ``pce_fields`` artifact."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pinnpce.io import read_artifact, read_json
from pinnpce.pdes import get_case, output_grid
from pinnpce.pinn.config import pinn_config_from_params
from pinnpce.pinn.surrogate import ModelFileError, load_surrogate, project_to_fields, save_model
from pinnpce.pinn.training import make_network
from pinnpce.stages import project as project_stage

PCE_FIELDS = ("t", "nodes", "weights", "multi_indices", "node_fields", "coefficients", "mean",
              "std")


def _saved(tmp_path, case_name: str, **pde):
    case = get_case(case_name, **pde)
    torch.manual_seed(0)
    cfg = pinn_config_from_params(dict(hidden=(16, 16), fourier_modes=3))
    model = make_network(case, cfg)
    path = save_model(tmp_path / "model.pt", model, case_name, pde, cfg.to_dict())
    return path, model, case


def test_evaluate_matches_the_network_on_the_grid(tmp_path):
    path, model, case = _saved(tmp_path, "burgers", nu_range=[0.009, 0.011])
    s = load_surrogate(path)
    assert s.case == case and s.pde_overrides == {"nu_range": [0.009, 0.011]}
    grid = output_grid(case, {"nx": 8, "nt": 3})
    xi = np.array([[-0.5], [0.25]])
    fields = s.evaluate(grid, xi)
    assert fields.shape == (2, 1, 3, 8) and fields.dtype == np.float64
    for i in range(2):
        for j, t in enumerate(grid["t"]):
            pts = np.column_stack([grid["x"], np.full(8, t), np.full(8, xi[i, 0])])
            with torch.no_grad():
                direct = model.double()(torch.from_numpy(pts)).numpy()[:, 0]
            np.testing.assert_allclose(fields[i, 0, j], direct, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(s.evaluate(grid, xi[:, 0]), fields)


def test_pressure_is_in_the_zero_mean_gauge(tmp_path):
    path, _, case = _saved(tmp_path, "ns")
    s = load_surrogate(path)
    grid = output_grid(case, {"nx": 32, "ny": 32, "nt": 2})
    fields = s.evaluate(grid, np.array([[0.3], [-0.9]]))
    assert fields.shape == (2, 3, 2, 32, 32)
    np.testing.assert_allclose(fields[:, 2].mean(axis=(-2, -1)), 0.0, atol=1e-13)
    raw = s.evaluate_points(np.array([[0.0, 0.0, 0.0, 0.3]]))
    np.testing.assert_allclose(fields[0, 0, 0, 0, 0], raw[0, 0], atol=1e-14)  # u not gauged


def test_project_writes_pce_fields_with_exact_moments(tmp_path):
    path, _, case = _saved(tmp_path, "burgers")
    s = load_surrogate(path)
    grid = output_grid(case, {"nx": 16, "nt": 4})
    params = {"order": 4, "family": "legendre", "n_nodes": 5}
    out = project_to_fields(s, params, grid, tmp_path / "fields.h5")
    art = read_artifact(tmp_path / "fields.h5", "pce_fields", required=PCE_FIELDS + ("x",))
    assert art.attrs["components"] == ["u"] and art.attrs["order"] == 4
    d = art.datasets
    assert d["nodes"].shape == (5, 1) and d["weights"].shape == (5,)
    assert d["multi_indices"].shape == (5, 1)
    assert d["node_fields"].shape == (5, 1, 4, 16)
    assert d["coefficients"].shape == (5, 1, 4, 16)
    assert d["mean"].shape == d["std"].shape == (1, 4, 16)
    np.testing.assert_allclose(d["weights"].sum(), 1.0)
    w = d["weights"][:, None, None, None]
    mean = (w * d["node_fields"]).sum(axis=0)
    np.testing.assert_allclose(d["mean"], mean, rtol=1e-12, atol=1e-15)
    # N_P = N_s: Gauss nodes are discretely orthonormal, so PCE variance = quadrature variance.
    var = (w * d["node_fields"] ** 2).sum(axis=0) - mean**2
    np.testing.assert_allclose(d["std"] ** 2, var, rtol=1e-9, atol=1e-15)
    np.testing.assert_array_equal(out["node_fields"], d["node_fields"])
    np.testing.assert_allclose(d["node_fields"], s.evaluate(grid, d["nodes"]), rtol=0, atol=0)


def test_project_stage_and_its_errors(tmp_path):
    path, _, case = _saved(tmp_path, "kdv")
    params = {"pde": {}, "pce": {"order": 2, "family": "legendre", "n_nodes": 5},
              "grid": {"nx": 12, "nt": 3}}
    outputs = {"fields": tmp_path / "f.h5", "metrics": tmp_path / "m.json"}
    metrics = project_stage.run("kdv", params, {"model": path}, outputs)
    assert read_json(outputs["metrics"]) == metrics and metrics["kdv.pce.project_seconds"] > 0
    art = read_artifact(outputs["fields"], "pce_fields", required=PCE_FIELDS)
    assert art.datasets["coefficients"].shape == (3, 1, 3, 12)
    with pytest.raises(ValueError, match="trained for case 'kdv', not 'burgers'"):
        project_stage.run("burgers", params, {"model": path}, outputs)
    with pytest.raises(ValueError, match="rerun the train stage"):
        project_stage.run("kdv", params | {"pde": {"nu_range": [0.9, 1.1]}}, {"model": path},
                          outputs)
    s = load_surrogate(path)
    with pytest.raises(ValueError, match="pce.family 'hermite'"):
        project_to_fields(s, {"order": 2, "family": "hermite", "n_nodes": 5},
                          output_grid(case), tmp_path / "x.h5")
    with pytest.raises(ValueError, match="xi must have shape"):
        s.evaluate(output_grid(case, {"nx": 4, "nt": 2}), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="grid lacks"):
        s.evaluate({"t": np.zeros(2)}, np.zeros((1, 1)))


def test_model_file_errors(tmp_path):
    with pytest.raises(ModelFileError, match="missing model file; run the train stage"):
        load_surrogate(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(ModelFileError, match="unreadable model file"):
        load_surrogate(bad)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": [1, 2]}, foreign)
    with pytest.raises(ModelFileError, match="not a pinnpce model file"):
        load_surrogate(foreign)
