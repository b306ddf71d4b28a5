"""The stage registry (pinnpce.config.STAGE_SPECS): consistency, the path checks of
``pinnpce run``, the docs generated from it, and what adding a stage takes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from pinnpce import cli
from pinnpce import config as cfg
from pinnpce.config.registry import check_registry

REPO = Path(__file__).resolve().parents[2]


def test_interfaces_stage_tables_are_current(tmp_path: Path) -> None:
    doc = REPO / "docs" / "INTERFACES.md"
    copy_of = tmp_path / "INTERFACES.md"
    copy_of.write_text(doc.read_text())
    assert not cfg.update_generated_docs(copy_of), \
        "docs/INTERFACES.md is out of date: run pinnpce docs --update docs/INTERFACES.md"
    text = doc.read_text()
    for spec in cfg.STAGE_SPECS.values():
        assert f"| `{spec.name}` | `{spec.rule}` |" in text, spec.name
        for name in spec.output_files:
            assert f"| `{spec.name}` | output | `{name}` |" in text, (spec.name, name)


def test_docs_check_reports_a_stale_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                         ) -> None:
    stale = tmp_path / "INTERFACES.md"
    stale.write_text(f"intro\n{cfg.INTERFACES_BEGIN}\nold table\n{cfg.INTERFACES_END}\nend\n")
    assert cli.main(["docs", "--check", str(stale)]) == 1
    assert "stale generated docs" in capsys.readouterr().err
    assert "old table" in stale.read_text()  # --check leaves the file alone
    assert cli.main(["docs", "--update", str(stale)]) == 0
    assert cli.main(["docs", "--check", str(stale)]) == 0
    text = stale.read_text()
    assert text.startswith("intro\n") and text.endswith("end\n") and "`validate`" in text
    unmarked = tmp_path / "plain.md"
    unmarked.write_text("no markers\n")
    assert cli.main(["docs", "--update", str(unmarked)]) == 1
    assert "no generated part" in capsys.readouterr().err


def test_derived_tables_follow_the_specs() -> None:
    specs = cfg.STAGE_SPECS
    assert cfg.CASE_STAGES == tuple(n for n, s in specs.items() if s.per_case)
    assert cfg.RULE_NAMES["validate"] == "validate" and cfg.RULE_NAMES["train"] == "train_pinn"
    assert cfg.STAGE_INPUTS["validate"] == {"model": ("train", "model"),
                                           "fields": ("project", "fields"),
                                           "reference": ("reference", "fields")}
    for stage in cfg.CASE_STAGES:
        assert "metrics" in specs[stage].output_files, stage
        outputs = cfg.artifact_paths("kdv", stage, "r")["outputs"]
        assert set(outputs) == set(specs[stage].output_files)
        assert all(str(p).startswith(f"r/kdv/{specs[stage].folder}/") for p in outputs.values())


def _spec(**changes: object) -> cfg.StageSpec:
    return dataclasses.replace(cfg.STAGE_SPECS["decay"], **changes)


@pytest.mark.parametrize(("changes", "message"), [
    ({"reads": ("pde", "decya")}, "reads 'decya', which is neither a section"),
    ({"inputs": {"model": cfg.Upstream("validate", "validation")}},
     "comes from 'validate', which is not an earlier per-case stage"),
    ({"inputs": {"model": cfg.Upstream("train", "weights")}},
     "stage 'train' has no output 'weights'"),
    ({"outputs": {"decay": "decay.h5", "metrics": "m.json"}}, "'metrics' is added"),
    ({"rule": "train_pinn"}, "share the rule train_pinn"),
    ({"drawn_with": ("order",)}, "drawn_with 'order' is not a section"),
    ({"expected_seconds": {"kdv": -1.0}}, r"expected_seconds\['kdv'\] = -1.0"),
    ({"expected_seconds": {"*": "long"}}, r"expected_seconds\['\*'\] = 'long'"),
])
def test_registry_refuses_an_inconsistent_spec(changes: dict, message: str) -> None:
    specs = dict(cfg.STAGE_SPECS)
    specs["decay"] = _spec(**changes)
    with pytest.raises(cfg.ConfigError, match=message):
        check_registry(specs)


def test_priority_is_the_longest_chain_of_expected_costs() -> None:
    """stage_priority(s, k) = c(s, k) + max over the stages reading s of their priority, and
    the measured paper run's longest job (Burgers' smpc) heads the highest chain."""
    from pinnpce.config.priority import downstream_stages, expected_seconds

    cases = ("burgers", "kdv", "ns", "allen_cahn")
    for case in cases:
        for stage in cfg.CASE_STAGES:
            later = [cfg.stage_priority(d, case) for d in downstream_stages(stage)]
            assert abs(cfg.stage_priority(stage, case)
                       - (expected_seconds(stage, case) + max(later, default=0))) <= 1, (
                stage, case)
    assert set(downstream_stages("project")) == {"validate", "smpc", "baseline",
                                                 "actuator_sweep"}
    assert "smpc" in downstream_stages("validate")  # the conditional budget input counts
    top = max(((s, c) for s in cfg.CASE_STAGES for c in cases),
              key=lambda job: cfg.stage_priority(*job))
    assert top == ("train", "burgers")
    assert expected_seconds("smpc", "burgers") == max(
        expected_seconds(s, c) for s in cfg.CASE_STAGES for c in cases)
    with pytest.raises(cfg.ConfigError, match="'tables' is not a per-case stage"):
        cfg.stage_priority("tables", "kdv")


def test_a_new_stage_is_one_spec() -> None:
    """A per-case stage appended to the registry gets params, paths and checks from it."""
    spec = cfg.StageSpec(
        name="sweep_xyz", rule="sweep_xyz", folder="sweep_xyz", summary="a test stage",
        reads=("pde", "smpc", "seed"), inputs={"fields": cfg.Upstream("project", "fields")},
        outputs={"sweep": "sweep.h5"}, resources=cfg.Resources(threads=1, mem_mb=1000,
                                                               runtime=5))
    specs = {**cfg.STAGE_SPECS, spec.name: spec}
    check_registry(specs)
    saved = dict(cfg.STAGE_SPECS)
    cfg.STAGE_SPECS[spec.name] = spec
    try:
        paths = cfg.artifact_paths("ns", "sweep_xyz", "r")
        assert paths["inputs"] == {"fields": Path("r/ns/pce/fields.h5")}
        assert paths["outputs"] == {"sweep": Path("r/ns/sweep_xyz/sweep.h5"),
                                    "metrics": Path("r/ns/sweep_xyz/metrics.json")}
        assert paths["log"] == Path("r/logs/sweep_xyz/ns.log")
        quick = cfg.load_config([REPO / "config" / "config.yaml", REPO / "config" / "quick.yaml"])
        assert set(cfg.stage_params(quick, "ns", "sweep_xyz")) == {"pde", "smpc", "seed"}
        with pytest.raises(cfg.StagePathError, match="missing --input fields"):
            cfg.check_stage_paths("sweep_xyz", {}, paths["outputs"])
    finally:
        cfg.STAGE_SPECS.clear()
        cfg.STAGE_SPECS.update(saved)


def test_check_stage_paths_names_unknown_and_missing_paths() -> None:
    paths = cfg.artifact_paths("ns", "validate", "r")
    cfg.check_stage_paths("validate", paths["inputs"], paths["outputs"])
    inputs = dict(paths["inputs"])
    inputs["modle"] = inputs.pop("model")
    with pytest.raises(cfg.StagePathError) as err:
        cfg.check_stage_paths("validate", inputs, {"validation": Path("v.h5")})
    text = str(err.value)
    assert "\n" not in text
    assert "unknown --input 'modle' (did you mean 'model'?)" in text
    assert "missing --input model (results/<case>/pinn/model.pt, from stage train)" in text
    assert "missing --output metrics" in text
    with pytest.raises(cfg.StagePathError, match="unknown --output 'closed_loop'"):
        cfg.check_stage_paths("validate", paths["inputs"],
                              {**paths["outputs"], "closed_loop": Path("c.h5")})


def test_conditional_input_is_required_only_when_its_setting_asks() -> None:
    paths = cfg.artifact_paths("kdv", "smpc", "r")
    measured = {"smpc": {"chance": {"epsilon_p": "measured"}}}
    budget = {"smpc": {"chance": {"epsilon_p": "budget"}}}
    cfg.check_stage_paths("smpc", paths["inputs"], paths["outputs"], params=measured)
    with pytest.raises(cfg.StagePathError, match="missing --input budget .*validation.h5"):
        cfg.check_stage_paths("smpc", paths["inputs"], paths["outputs"], params=budget)
    cfg.check_stage_paths("smpc", {**paths["inputs"], "budget": Path("v.h5")},
                          paths["outputs"], params=budget)


def test_whole_run_stage_names_are_checked() -> None:
    needs = [("ns", "validate"), ("ns", "decay")]
    figure = cfg.artifact_paths(None, "figures", "r", figure="f", figure_inputs=needs)
    cfg.check_stage_paths("figures", figure["inputs"], figure["outputs"], figure_inputs=needs)
    cfg.check_stage_paths("figures", figure["inputs"], figure["outputs"])
    with pytest.raises(cfg.StagePathError, match="missing --input ns_decay_decay"):
        cfg.check_stage_paths("figures", {"ns_validate_validation": Path("v")},
                              figure["outputs"], figure_inputs=needs)
    with pytest.raises(cfg.StagePathError, match="unknown --input 'ns_decay_dekay'"):
        cfg.check_stage_paths("figures", {"ns_decay_dekay": Path("d")}, figure["outputs"])
    tables = cfg.artifact_paths(None, "tables", "r", cases=["ns"], paper_values="p.yaml")
    cfg.check_stage_paths("tables", tables["inputs"], tables["outputs"], cases=["ns"])
    without_benchmarks = {k: v for k, v in tables["inputs"].items()
                          if not k.endswith("_benchmark")}
    cfg.check_stage_paths("tables", without_benchmarks, tables["outputs"], cases=["ns"])
    with pytest.raises(cfg.StagePathError, match="missing --input ns_smpc_metrics"):
        cfg.check_stage_paths("tables", {}, tables["outputs"], cases=["ns"])


def test_cli_refuses_an_unknown_input_name_in_one_line(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    model = tmp_path / "model.pt"
    model.write_bytes(b"x")
    status = cli.main(["run", "decay", "--case", "ns", "--params", json.dumps({}),
                       "--input", f"modle={model}", "--output", f"decay={tmp_path / 'd.h5'}",
                       "--output", f"metrics={tmp_path / 'm.json'}"])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1, err
    assert "unknown --input 'modle' (did you mean 'model'?)" in err
    assert "missing --input model" in err
    assert not (tmp_path / "d.h5").exists()


def test_a_stage_a_case_cannot_run_is_no_input_of_the_tables() -> None:
    """applies_to: the actuator sweep runs for a case with actuator shapes and a sweep; the
    tables of a run without it neither ask for nor require its metrics."""
    from pinnpce.pdes import CASES

    config = cfg.load_config([REPO / "config" / "config.yaml", REPO / "config" / "quick.yaml"],
                             known_cases=dict(CASES))
    runs = cfg.applicable_stages(config, dict(CASES))
    assert runs["burgers"] == cfg.CASE_STAGES
    assert runs["ns"] == runs["allen_cahn"] == tuple(
        s for s in cfg.CASE_STAGES if s != "actuator_sweep")
    assert not cfg.stage_applies("actuator_sweep", CASES["ns"], config["burgers"])
    assert not cfg.stage_applies("actuator_sweep", CASES["burgers"], {"smpc": {}})
    assert cfg.applicable_stages(config, None)["ns"] == cfg.CASE_STAGES  # no classes: all
    tables = cfg.artifact_paths(None, "tables", "r", cases=["burgers", "ns"],
                                paper_values="p.yaml", case_stages=runs)
    assert "burgers_actuator_sweep_metrics" in tables["inputs"]
    assert "ns_actuator_sweep_metrics" not in tables["inputs"]
    assert "ns_actuator_sweep_benchmark" not in tables["inputs"]
    cfg.check_stage_paths("tables", tables["inputs"], tables["outputs"],
                          cases=["burgers", "ns"], case_stages=runs)
    with pytest.raises(cfg.StagePathError, match="missing --input ns_actuator_sweep_metrics"):
        cfg.check_stage_paths("tables", tables["inputs"], tables["outputs"],
                              cases=["burgers", "ns"])
    params = cfg.stage_params(config, None, "tables")
    assert cfg.applicable_stages(params, dict(CASES)) == runs  # what `pinnpce run tables` checks
