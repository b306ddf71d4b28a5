"""The stages' built-in defaults are the schema's defaults (a stage called with ``{}`` behaves
as the validated config), and unknown keys are refused by name."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from pinnpce.analysis import AnalysisError
from pinnpce.analysis.stage_support import section_settings
from pinnpce.stages import decay, validate

SCHEMAS = Path(__file__).resolve().parents[2] / "workflow" / "schemas" / "sections"


@pytest.mark.parametrize("module, name", [(decay, "decay"), (validate, "validate")])
def test_defaults_equal_the_section_schema(module, name):
    schema = yaml.safe_load((SCHEMAS / f"{name}.schema.yaml").read_text())
    properties = schema["properties"]
    assert set(properties) == set(module.DEFAULTS)
    for key, spec in properties.items():
        assert spec.get("description"), f"{name}.{key} lacks a description"
        assert spec["default"] == module.DEFAULTS[key], f"{name}.{key}"
    assert schema["additionalProperties"] is False


def test_section_settings_fill_defaults_and_name_unknown_keys():
    out = section_settings({"mc_seeds": 3, "times": None}, validate.DEFAULTS, "kdv.validate")
    assert out["mc_seeds"] == 3 and out["mc_samples"] == 50000 and out["times"] is None
    with pytest.raises(AnalysisError, match=r"kdv\.validate: unknown key.*'fine_node' "
                                            r"\(did you mean 'fine_nodes'\?\)"):
        section_settings({"fine_node": 3}, validate.DEFAULTS, "kdv.validate")
