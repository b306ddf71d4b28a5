"""The pinn section schema mirrors PinnConfig; the shipped configs give valid PinnConfigs."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from pinnpce.config import load_config, stage_params
from pinnpce.pinn.config import PinnConfig, pinn_config_from_params

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = ROOT / "workflow" / "schemas" / "sections" / "pinn.schema.yaml"


def test_schema_defaults_equal_pinnconfig_defaults():
    schema = yaml.safe_load(SCHEMA.read_text())
    props = schema["properties"]
    defaults = PinnConfig().to_dict()
    assert set(props) == {f.name for f in fields(PinnConfig)}
    assert schema["additionalProperties"] is False
    for key, sub in props.items():
        assert sub.get("description"), key
        assert "default" in sub, key
        assert sub["default"] == defaults[key], key


@pytest.mark.parametrize("config_file", ["config.yaml", "quick.yaml"])
def test_shipped_configs_give_valid_pinn_settings(config_file):
    # quick.yaml (like every overlay) is read merged over config/config.yaml
    config = load_config(dict.fromkeys([ROOT / "config" / "config.yaml",
                                        ROOT / "config" / config_file]))
    for case in config["cases"]:
        params = stage_params(config, case, "train")
        cfg = pinn_config_from_params(params["pinn"])
        assert isinstance(cfg, PinnConfig)


@pytest.mark.parametrize("ablation", ["bc_penalty", "xi_nodes_only", "autograd_derivatives",
                                      "ic_soft"])
def test_ablations_change_one_choice(ablation):
    base = load_config(ROOT / "config" / "config.yaml")
    path = ROOT / "config" / "ablations" / f"{ablation}.yaml"
    config = load_config([ROOT / "config" / "config.yaml", path])
    expected = {"bc_penalty": "bc", "xi_nodes_only": "xi_sampling",
                "autograd_derivatives": "derivatives", "ic_soft": "ic"}[ablation]
    touched = set(yaml.safe_load(path.read_text()))
    assert touched, path
    for case in config["cases"]:
        a = pinn_config_from_params(stage_params(base, case, "train")["pinn"]).to_dict()
        b = pinn_config_from_params(stage_params(config, case, "train")["pinn"]).to_dict()
        changed = {k for k in a if a[k] != b[k]}
        assert changed == ({expected} if case in touched else set()), (case, changed)


def test_adam_lbfgs_ablation_changes_only_the_optimiser():
    """config/ablations/adam_lbfgs.yaml: AdamW + L-BFGS (no LM phase) in every case, with
    nothing but optimiser keys differing from the paper config."""
    optimiser = {"steps", "lbfgs_steps", "lbfgs_batch", "lbfgs_dtype"} | {
        f.name for f in fields(PinnConfig) if f.name.startswith("lm_")}
    base = load_config(ROOT / "config" / "config.yaml")
    config = load_config([ROOT / "config" / "config.yaml",
                          ROOT / "config" / "ablations" / "adam_lbfgs.yaml"])
    for case in config["cases"]:
        a = pinn_config_from_params(stage_params(base, case, "train")["pinn"]).to_dict()
        b = pinn_config_from_params(stage_params(config, case, "train")["pinn"]).to_dict()
        assert {k for k in a if a[k] != b[k]} <= optimiser, case
        assert b["lm_steps"] == 0 and b["lbfgs_steps"] > 0, case


def test_lm_defaults_are_read_from_the_schema():
    schema = yaml.safe_load(SCHEMA.read_text())["properties"]
    defaults = PinnConfig().to_dict()
    lm_keys = [f.name for f in fields(PinnConfig) if f.name.startswith("lm_")]
    assert lm_keys
    for key in lm_keys:
        assert defaults[key] == schema[key]["default"], key
