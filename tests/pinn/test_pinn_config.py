"""PinnConfig is the pinn section of its schema (the one place of its defaults); the shipped
configs give valid PinnConfigs."""

from __future__ import annotations

from dataclasses import MISSING, fields, replace
from pathlib import Path

import pytest
import yaml

from pinnpce.config import SettingsError, fill_section, load_config, schema_folder, stage_params
from pinnpce.pinn.config import PinnConfig, PinnConfigError, pinn_config_from_params

ROOT = Path(__file__).resolve().parents[2]
SCHEMA = schema_folder() / "sections" / "pinn.schema.yaml"


def test_pinnconfig_is_the_schema_section_without_defaults_of_its_own():
    """Every field is a key of pinn.schema.yaml and none has a default in code; an empty
    section gets exactly the schema's defaults."""
    schema = yaml.safe_load(SCHEMA.read_text())
    props = schema["properties"]
    assert set(props) == {f.name for f in fields(PinnConfig)}
    assert schema["additionalProperties"] is False
    for f in fields(PinnConfig):
        assert f.default is MISSING and f.default_factory is MISSING, f.name
    defaults = pinn_config_from_params({}).to_dict()
    for key, sub in props.items():
        assert sub.get("description"), key
        assert "default" in sub, key
        assert defaults[key] == sub["default"], key
        assert type(defaults[key]) is type(sub["default"]), key


def test_a_missing_or_unknown_key_is_named():
    section = fill_section("pinn", {}, where="burgers.pinn")
    with pytest.raises(SettingsError, match=r"burgers\.pinn: missing key\(s\) lm_batch"):
        PinnConfig.from_section({k: v for k, v in section.items() if k != "lm_batch"},
                                "burgers.pinn")
    with pytest.raises(PinnConfigError, match=r"burgers\.pinn\.stepz: unknown key \(did you "
                                              r"mean 'steps'\?\)"):
        pinn_config_from_params({"stepz": 3}, where="burgers.pinn")
    with pytest.raises(TypeError):
        PinnConfig()  # type: ignore[call-arg]  # no defaults in code


def test_a_partial_section_overrides_only_its_keys():
    base = pinn_config_from_params(None)
    cfg = pinn_config_from_params({"hidden": (5, 6), "steps": 7})
    assert cfg.hidden == (5, 6) and cfg.steps == 7
    assert replace(cfg, hidden=base.hidden, steps=base.steps) == base
    assert PinnConfig.from_section(cfg.to_dict()) == cfg  # to_dict is the full section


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
