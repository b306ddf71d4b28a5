"""Bad input for M > 1 through `pinnpce validate-config`: one line naming the key, before any job.

Over the shipped ablations (config/ablations/burgers_m6.yaml, ns_m2.yaml): a parameter name the
case does not have, a family shape key on the wrong family, a Smolyak level too small for the
PCE order, and M so large that the rule exceeds the stated point budget (quadrature.max_points).
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from pinnpce import cli

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def in_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)


def _status(tmp_path: Path, ablation: str, override: dict | None) -> int:
    files = ["config/config.yaml", "config/quick.yaml", f"config/ablations/{ablation}.yaml"]
    if override is not None:
        extra = tmp_path / "override.yaml"
        extra.write_text(yaml.safe_dump(override))
        files.append(str(extra))
    return cli.main(["validate-config", *files])


@pytest.mark.parametrize(("ablation", "override", "message"), [
    ("burgers_m6", {"burgers": {"pde": {"b6_range": [-0.1, 0.1]}}},
     "burgers.pde.b6_range: the burgers case has no parameter 'b6_range'"),
    ("ns_m2", {"ns": {"pde": {"viscosity_range": [0.1, 0.2]}}},
     "ns.pde.viscosity_range: the ns case has no parameter 'viscosity_range'"),
    ("burgers_m6", {"burgers": {"pde": {"b3_laguerre_shape": 2.0}}},
     "burgers.pde.b3_laguerre_shape: applies only to family laguerre, but "
     "burgers.pde.b3_family is 'legendre'"),
    ("ns_m2", {"ns": {"pde": {"amplitude_family": "jacobi"}}}, "ns.pde.amplitude_jacobi_alpha"),
    ("burgers_m6", {"burgers": {"quadrature": {"level": 3}}},
     "burgers.quadrature.level = 3 is too small for burgers.pce.order = 3"),
    ("burgers_m6", {"burgers": {"quadrature": {"rule": "tensor", "n_nodes": 4}}},
     "burgers.quadrature.max_points = 512: the tensor rule in M = 6 dimensions has 4096 nodes"),
    ("burgers_m6", {"burgers": {"quadrature": {"max_points": 200}}},
     "burgers.quadrature.max_points = 200: the smolyak rule in M = 6 dimensions has 257 nodes"),
    ("burgers_m6", {"burgers": {"pde": {"a_range": [2.0, 2.9]}}},
     "burgers.pde.a_range: the Cole-Hopf amplitude a must exceed exp(5 pi^2 nu) + sum_k "
     "max|b_k| (0.4)"),
])
def test_bad_multi_parameter_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                               ablation: str, override: dict,
                                               message: str) -> None:
    status = _status(tmp_path, ablation, override)
    err = capsys.readouterr().err.strip()
    assert status == 1 and "\n" not in err, err
    assert message in err, err


@pytest.mark.parametrize("ablation", ["burgers_m3", "burgers_m4", "burgers_m6", "ns_m2"])
def test_shipped_multi_parameter_ablations_are_valid(tmp_path: Path, ablation: str) -> None:
    assert _status(tmp_path, ablation, None) == 0
