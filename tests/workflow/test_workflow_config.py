"""pinnpce.config: loading, validation messages, stage params and artifact paths."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from pinnpce import config as cfg
from pinnpce.config.semantics import value_problems
from pinnpce.pdes import CASES

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "config" / "config.yaml"
QUICK = REPO / "config" / "quick.yaml"
KNOWN = dict(CASES)  # name -> case dataclass: also checks <case>.pde keys


@pytest.fixture(scope="module")
def quick() -> dict:
    return cfg.load_config([PAPER, QUICK], known_cases=KNOWN)


def problems(config: dict) -> str:
    with pytest.raises(cfg.ConfigError) as info:
        cfg.validate_config(config, known_cases=KNOWN)
    message = str(info.value)
    assert "\n" not in message, "a config error must be one line"
    return message


def raw_quick() -> dict:
    return cfg.merge_configs(cfg.load_yaml(PAPER), cfg.load_yaml(QUICK))


def test_paper_and_quick_configs_validate() -> None:
    for files in ([PAPER], [PAPER, QUICK]):
        config = cfg.load_config(files, known_cases=KNOWN)
        # the paper's cases first; extra cases (a module of pinnpce/pdes each) may follow
        assert config["cases"][:3] == ["burgers", "kdv", "ns"]
        assert set(config["cases"]) <= set(CASES)
        assert config["seed"] == 0 and config["device"] in ("auto", "cpu", "cuda")


def test_schema_defaults_are_filled_into_empty_sections() -> None:
    config = raw_quick()
    config["burgers"]["quadrature"] = {}
    filled = cfg.validate_config(config, known_cases=KNOWN)
    assert filled["burgers"]["quadrature"] == {"family": "legendre", "n_nodes": 5}
    assert config["burgers"]["quadrature"] == {}, "the input config must not be modified"


def test_every_schema_property_has_a_description() -> None:
    folder = REPO / "workflow" / "schemas"
    for path in [folder / "config.schema.yaml", *sorted((folder / "sections").glob("*.yaml"))]:
        schema = yaml.safe_load(path.read_text())
        for key, spec in (schema.get("properties") or {}).items():
            if "$ref" in spec:
                continue
            assert spec.get("description"), f"{path.name}: {key} has no description"


def test_unknown_nested_key_names_path_and_suggests() -> None:
    config = raw_quick()
    config["burgers"]["grid"]["nxx"] = 3
    message = problems(config)
    assert "burgers.grid.nxx: unknown key (did you mean 'nx'?)" in message


def test_unknown_top_level_key_suggests_seed() -> None:
    config = raw_quick()
    config["seeed"] = 1
    assert "seeed: unknown top-level key (did you mean 'seed'?)" in problems(config)


def test_wrong_type_names_key_and_expectation() -> None:
    config = raw_quick()
    config["kdv"]["grid"]["nt"] = "many"
    assert "kdv.grid.nt: expected integer >= 2, got 'many'" in problems(config)


def test_order_too_large_for_nodes_names_both_numbers() -> None:
    config = raw_quick()
    config["ns"]["pce"]["order"] = 5
    message = problems(config)
    assert "ns.pce.order = 5 is too large for ns.quadrature.n_nodes = 5" in message
    assert "set ns.quadrature.n_nodes >= 6 or ns.pce.order <= 4" in message


def test_order_at_the_limit_is_accepted() -> None:
    config = raw_quick()
    config["ns"]["pce"]["order"] = 4  # 2P = 8 <= 2 N_s - 1 = 9
    cfg.validate_config(config, known_cases=KNOWN)


def test_inverted_and_negative_ranges() -> None:
    config = raw_quick()
    config["burgers"]["pde"]["nu_range"] = [0.012, 0.008]
    assert "burgers.pde.nu_range: lower end 0.012 must be below the upper end 0.008" in \
        problems(config)
    config["burgers"]["pde"]["nu_range"] = [-0.01, 0.01]
    assert "burgers.pde.nu_range: must be positive" in problems(config)


def test_semantic_checks_reach_any_section() -> None:
    """Horizon, bounds and delta checks apply wherever the keys appear (schema or not)."""
    base = copy.deepcopy(cfg.load_yaml(PAPER))
    schema = REPO / "workflow" / "schemas" / "config.schema.yaml"
    problems_found = value_problems("kdv", {
        "smpc": {"horizon": 0, "u_bounds": [2.0, -2.0], "delta": 1.5, "u_min": 3, "u_max": 1},
    })
    text = "; ".join(message for _, message in problems_found)
    assert "kdv.smpc.horizon: the prediction horizon must be at least 1 step, got 0" in text
    assert "kdv.smpc.u_bounds: lower end 2.0 must be at most the upper end -2.0" in text
    assert "kdv.smpc.delta: risk level delta must lie in the open interval (0, 1), got 1.5" \
        in text
    assert "kdv.smpc.u_min = 3 is above kdv.smpc.u_max = 1" in text
    assert cfg.validate_config(base, known_cases=KNOWN, schema_path=schema)


def test_case_without_pde_module() -> None:
    config = raw_quick()
    config["cases"] = ["burgers", "burgerz"]
    config["burgerz"] = copy.deepcopy(config["burgers"])
    message = problems(config)
    assert "cases[1]: 'burgerz' has no PDE module (did you mean 'burgers'?)" in message


def test_listed_case_without_section() -> None:
    config = raw_quick()
    del config["ns"]
    assert "cases[2]: 'ns' is listed but the config has no 'ns' section" in problems(config)


def test_every_problem_reported_at_once() -> None:
    config = raw_quick()
    config["burgers"]["grid"]["nx"] = 1
    config["kdv"]["quadrature"]["family"] = "chebyshev"
    message = problems(config)
    assert "burgers.grid.nx: expected integer >= 2, got 1" in message
    assert ("kdv.quadrature.family: expected one of ['legendre', 'jacobi', 'hermite', "
            "'laguerre', 'lognormal'], got 'chebyshev'") in message


@pytest.mark.parametrize(("family", "settings"), [
    ("jacobi", {"jacobi_alpha": 2.0, "jacobi_beta": -0.5}), ("laguerre", {"laguerre_shape": 4}),
    ("lognormal", {}), ("hermite", {}),
])
def test_every_family_with_its_shape_keys_validates(family, settings) -> None:
    config = raw_quick()
    config["burgers"]["pde"] = {"family": family, **settings}
    config["burgers"]["quadrature"]["family"] = family
    filled = cfg.validate_config(config, known_cases=KNOWN)
    params = cfg.stage_params(filled, "burgers", "validate")
    assert params["pce"]["family"] == family and params["pde"] == {"family": family, **settings}


@pytest.mark.parametrize(("pde", "quadrature", "expected"), [
    ({"family": "jacobi", "jacobi_alpha": -1, "jacobi_beta": 0}, "jacobi",
     "burgers.pde.jacobi_alpha: expected number > -1, got -1"),
    ({"family": "jacobi", "jacobi_alpha": 0.5, "jacobi_beta": -1.5}, "jacobi",
     "burgers.pde.jacobi_beta: expected number > -1, got -1.5"),
    ({"family": "laguerre", "laguerre_shape": 0}, "laguerre",
     "burgers.pde.laguerre_shape: expected number > 0, got 0"),
    ({"family": "laguerre", "laguerre_shape": "big"}, "laguerre",
     "burgers.pde.laguerre_shape: expected number > 0, got 'big'"),
    ({"family": "jacobi", "jacobi_alpha": 1.0}, "jacobi",
     "burgers.pde.jacobi_beta: missing; family jacobi needs burgers.pde.jacobi_alpha and "
     "burgers.pde.jacobi_beta"),
    ({"family": "lognormal", "laguerre_shape": 2.0}, "lognormal",
     "burgers.pde.laguerre_shape: applies only to family laguerre, but burgers.pde.family is "
     "'lognormal'; remove the key or change the family"),
    ({"family": "laguerre", "laguerre_shape": 2.0}, None,
     "burgers.pde.family = 'laguerre' differs from burgers.quadrature.family = 'legendre' "
     "(the default): the quadrature must match the distribution of xi; set both"),
    ({"family": "jacobi", "jacobi_alpha": 1, "jacobi_beta": 1}, "hermite",
     "burgers.pde.family = 'jacobi' differs from burgers.quadrature.family = 'hermite'"),
])
def test_bad_family_settings_are_one_line_config_errors(pde, quadrature, expected) -> None:
    config = raw_quick()
    config["burgers"]["pde"] = pde
    if quadrature is None:
        config["burgers"]["quadrature"].pop("family", None)
    else:
        config["burgers"]["quadrature"]["family"] = quadrature
    assert expected in problems(config)


def test_yaml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("seed: 0\ncases: [burgers\n")
    with pytest.raises(cfg.ConfigError, match=r"bad.yaml:.*line \d+.*YAML syntax error"):
        cfg.load_config([bad], known_cases=KNOWN)


def test_missing_file_is_reported(tmp_path: Path) -> None:
    with pytest.raises(cfg.ConfigError, match="cannot read .*nope.yaml"):
        cfg.load_config([tmp_path / "nope.yaml"])


def test_later_files_override_earlier_ones(tmp_path: Path) -> None:
    override = tmp_path / "ablation.yaml"
    override.write_text("burgers:\n  pce: {order: 2}\n")
    config = cfg.load_config([PAPER, override], known_cases=KNOWN)
    assert config["burgers"]["pce"]["order"] == 2
    assert config["burgers"]["grid"] == cfg.load_yaml(PAPER)["burgers"]["grid"]


def test_stage_params_are_exactly_the_documented_keys(quick: dict) -> None:
    expected = {
        "train": {"pde", "pinn", "quadrature", "seed", "device"},
        "reference": {"pde", "quadrature", "grid", "reference"},
        "project": {"pde", "pce", "grid"},
        "decay": {"pde", "decay", "grid", "reference"},
        "validate": {"pde", "pce", "grid", "validate", "seed"},
        "smpc": {"pde", "pce", "smpc", "seed"},
        "baseline": {"pde", "pce", "smpc", "baseline", "seed"},
    }
    for stage, keys in expected.items():
        params = cfg.stage_params(quick, "kdv", stage)
        assert set(params) == keys, stage
    pce_params = cfg.stage_params(quick, "kdv", "project")["pce"]
    assert pce_params == {"order": quick["kdv"]["pce"]["order"], "family": "legendre",
                          "n_nodes": quick["kdv"]["quadrature"]["n_nodes"]}


def test_stage_params_ignore_other_sections_and_cases(quick: dict) -> None:
    edited = copy.deepcopy(quick)
    edited["burgers"]["smpc"]["extra_for_test"] = 1
    edited["kdv"]["pinn"]["extra_for_test"] = 1
    for stage in ("train", "reference", "project", "decay", "validate"):
        assert cfg.stage_params(edited, "burgers", stage) == \
            cfg.stage_params(quick, "burgers", stage), stage
    assert cfg.stage_params(edited, "burgers", "smpc") != cfg.stage_params(quick, "burgers",
                                                                           "smpc")


def test_figure_params_hold_only_what_its_artifacts_depend_on(quick: dict) -> None:
    params = cfg.stage_params(quick, None, "figures", figure="f",
                              figure_needs=[("ns", "smpc")])
    assert params["cases"] == ["ns"] and set(params) == {"figure", "cases", "ns"}
    assert set(params["ns"]) == {"pde", "pce", "smpc"}
    decay = cfg.stage_params(quick, None, "figures", figure="d",
                             figure_needs=[("burgers", "decay")])
    assert "pce" in decay["burgers"] and "pinn" not in decay["burgers"]
    with pytest.raises(cfg.ConfigError, match="unknown stage 'smcp'"):
        cfg.stage_params(quick, None, "figures", figure="f", figure_needs=[("ns", "smcp")])


def test_stage_params_errors(quick: dict) -> None:
    with pytest.raises(cfg.ConfigError, match="unknown stage 'trian'"):
        cfg.stage_params(quick, "kdv", "trian")
    with pytest.raises(cfg.ConfigError, match="case 'no_such_case' has no section"):
        cfg.stage_params(quick, "no_such_case", "train")
    with pytest.raises(cfg.ConfigError, match="needs a case"):
        cfg.stage_params(quick, None, "train")


def test_artifact_paths_follow_the_contract() -> None:
    paths = cfg.artifact_paths("ns", "validate", "results")
    assert {k: str(v) for k, v in paths["inputs"].items()} == {
        "model": "results/ns/pinn/model.pt", "fields": "results/ns/pce/fields.h5",
        "reference": "results/ns/reference/reference.h5"}
    assert str(paths["outputs"]["validation"]) == "results/ns/validation/validation.h5"
    assert str(paths["outputs"]["metrics"]) == "results/ns/validation/metrics.json"
    assert str(paths["log"]) == "results/logs/validate/ns.log"
    assert str(paths["benchmark"]) == "results/benchmarks/validate/ns.tsv"
    tables = cfg.artifact_paths(None, "tables", "results", cases=["kdv"],
                                paper_values="config/paper_values.yaml")
    assert str(tables["outputs"]["metrics"]) == "results/tables/metrics.json"
    assert "kdv_smpc_benchmark" in tables["inputs"]
    figure = cfg.artifact_paths(None, "figures", "results", figure="fig_x",
                                figure_inputs=[("kdv", "smpc")])
    assert set(figure["inputs"]) == {"kdv_smpc_closed_loop"}
    assert str(figure["outputs"]["png"]) == "results/figures/fig_x.png"
    with pytest.raises(cfg.ConfigError, match="needs --case"):
        cfg.artifact_paths(None, "train")


def test_conditional_inputs_follow_the_epsilon_source(quick: dict) -> None:
    """The validation artifact is an smpc input exactly when ε_P comes from the budget."""
    assert cfg.conditional_inputs(quick, "kdv", "smpc") == {}
    assert cfg.conditional_inputs(quick, "kdv", "validate") == {}
    config = copy.deepcopy(quick)
    config["kdv"]["smpc"]["chance"]["epsilon_p"] = "budget"
    assert {k: str(v) for k, v in cfg.conditional_inputs(config, "kdv", "smpc", "out").items()} \
        == {"budget": "out/kdv/validation/validation.h5"}
    assert cfg.conditional_inputs(config, "ns", "smpc") == {}


def test_params_json_is_canonical() -> None:
    assert cfg.params_json({"b": 1, "a": {"d": 2, "c": 3}}) == '{"a":{"c":3,"d":2},"b":1}'


def test_pde_key_the_case_lacks() -> None:
    config = raw_quick()
    config["ns"]["pde"]["speeds"] = [0.5]  # a KdV parameter; Navier-Stokes has none
    message = problems(config)
    assert "ns.pde.speeds: the ns case has no parameter 'speeds'" in message
    assert "accepted:" in message and "nu_range" in message


def test_every_section_schema_declares_its_dialect() -> None:
    """Each section schema names its dialect, so that it can be read on its own (by
    snakemake.utils.validate, which cannot resolve a referenced section without ``$schema``,
    or an editor)."""
    for path in sorted((REPO / "workflow" / "schemas" / "sections").glob("*.schema.yaml")):
        schema = yaml.safe_load(path.read_text())
        assert schema.get("$schema", "").endswith("2020-12/schema"), path.name
        assert schema.get("type") == "object", path.name


def test_defaults_filled_in_every_section_of_an_empty_case() -> None:
    """An empty case gets the schemas' generic defaults, except the SMPC values that have
    none: those are a config error naming each key (never another case's values)."""
    config = raw_quick()
    for section in cfg.SECTIONS:
        config["kdv"][section] = {}
    with pytest.raises(cfg.ConfigError) as err:
        cfg.validate_config(config, known_cases=KNOWN)
    for key in ("kdv.smpc.horizon: missing required key",
                "kdv.smpc.input_weight: missing required key",
                "kdv.smpc.chance: the chance constraint is enabled (the default) but has no bound"):
        assert key in str(err.value)
    config["kdv"]["smpc"] = {"horizon": 10, "input_weight": 0.01, "chance": {"enabled": False}}
    filled = cfg.validate_config(config, known_cases=KNOWN)
    for section in ("quadrature", "pce"):
        assert filled["kdv"][section], section
    assert filled["kdv"]["smpc"]["update_every"] == 1 and filled["kdv"]["smpc"]["rho"] == 0.0


def test_config_readme_key_reference_is_current(tmp_path: Path) -> None:
    readme = REPO / "config" / "README.md"
    copy_of = tmp_path / "README.md"
    copy_of.write_text(readme.read_text())
    changed = cfg.update_config_readme(copy_of)
    assert not changed, "config/README.md is out of date: run pinnpce config-docs --update " \
                        "config/README.md"
    text = readme.read_text()
    for path in sorted((REPO / "workflow" / "schemas" / "sections").glob("*.schema.yaml")):
        section = path.name.split(".")[0]
        for key in (yaml.safe_load(path.read_text()).get("properties") or {}):
            assert f"`{section}.{key}`" in text, f"{section}.{key} missing from config/README.md"


@pytest.mark.parametrize("ablation", sorted((REPO / "config" / "ablations").glob("*.yaml")),
                         ids=lambda p: p.stem)
def test_every_ablation_validates_over_the_paper_config(ablation: Path) -> None:
    """Each ablation merges over config.yaml into a valid config that differs from it."""
    paper = cfg.load_config(PAPER, known_cases=KNOWN)
    config = cfg.load_config([PAPER, ablation], known_cases=KNOWN)
    assert config != paper, ablation.name
    for case in set(yaml.safe_load(ablation.read_text())) & set(paper["cases"]):
        assert config[case] != paper[case], (ablation.name, case)


def test_cvxpy_qp_ablation_changes_only_the_ns_solver() -> None:
    paper = cfg.load_config(PAPER, known_cases=KNOWN)
    config = cfg.load_config([PAPER, REPO / "config" / "ablations" / "ns_cvxpy_qp.yaml"],
                             known_cases=KNOWN)
    assert paper["ns"]["smpc"]["qp_solver"] == "dense"
    assert config["ns"]["smpc"]["qp_solver"] == "CLARABEL"
    assert (paper["run"], config["run"]) == ("paper", "ns_cvxpy_qp")
    config["ns"]["smpc"]["qp_solver"] = paper["ns"]["smpc"]["qp_solver"]
    config["run"] = paper["run"]
    assert config == paper


def test_every_ablation_names_its_own_run() -> None:
    """Each ablation file sets ``run:`` to its file name (results/runs/<run>/), all distinct."""
    runs = {path.stem: cfg.load_yaml(path).get("run")
            for path in (REPO / "config" / "ablations").glob("*.yaml")}
    assert runs and all(run == stem for stem, run in runs.items()), runs
    assert cfg.load_config(PAPER, known_cases=KNOWN)["run"] == cfg.PAPER_RUN


@pytest.mark.parametrize("name", ["a/b", "..", "../paper", "my run", "", "-x", "a\\b",
                                  "x" * 65, 3, "ab;rm"])
def test_unsafe_run_name_is_one_line_error(name: object) -> None:
    message = problems(raw_quick() | {"run": name})
    fix = "e.g. run: bc_penalty" if isinstance(name, str) else "run: expected string"
    assert fix in message, message


@pytest.mark.parametrize("name", ["bc_penalty", "Run-2", "x" * 64])
def test_safe_run_names_are_accepted(name: str) -> None:
    assert cfg.validate_config(raw_quick() | {"run": name}, known_cases=KNOWN)["run"] == name


def test_run_roots() -> None:
    assert cfg.run_root("paper") == Path("results")
    assert cfg.run_root("bc_penalty") == Path("results/runs/bc_penalty")
    assert cfg.run_root("x", "out") == Path("out/runs/x")


def test_an_ablation_file_without_run_is_a_config_error(tmp_path: Path) -> None:
    folder = tmp_path / "ablations"
    folder.mkdir()
    (problem,) = cfg.overlay_problems([(folder / "mine.yaml", {"ns": {}}),
                                       (QUICK, {"cases": ["ns"]}),
                                       (folder / "named.yaml", {"run": "named"})])
    assert "mine.yaml" in problem and "add the line 'run: mine'" in problem


def test_base_run_is_the_files_that_name_no_other_run() -> None:
    files = [(PAPER, cfg.load_yaml(PAPER)), (QUICK, cfg.load_yaml(QUICK)),
             ("config/ablations/x.yaml", {"run": "x", "ns": {"smpc": {"rho": 0.5}}})]
    base, overlays = cfg.split_run_files(files)
    assert base == [files[0][1], files[1][1]] and overlays == [files[2][1]]


def ablation_of(quick: dict, run: str, case: str, section: str, **values: object) -> dict:
    config = copy.deepcopy(quick)
    config["run"] = run
    config[case][section] = {**config[case][section], **values}
    return cfg.validate_config(config, known_cases=KNOWN)


def test_stage_roots_share_the_stages_whose_params_and_upstream_are_equal(quick: dict) -> None:
    own, paper = Path("results/runs/rho"), Path("results")
    roots = cfg.stage_roots(ablation_of(quick, "rho", "ns", "smpc", rho=0.5), quick)
    # the actuator sweep reads smpc (rho) too; for NS (no actuator shapes) it writes an
    # empty artifact in seconds, so its rerun under the run is cheap
    assert {key for key, root in roots.items() if root == own} == \
        {("ns", "smpc"), ("ns", "baseline"), ("ns", "actuator_sweep")}
    assert all(root in (own, paper) for root in roots.values())
    roots = cfg.stage_roots(ablation_of(quick, "bc", "burgers", "pinn", bc="penalty"), quick)
    assert {key for key, root in roots.items() if root != paper} == \
        {("burgers", s) for s in cfg.CASE_STAGES if s != "reference"}
    assert cfg.stage_roots(quick, None) == {key: paper for key in roots}
    unchanged = cfg.stage_roots(ablation_of(quick, "same", "ns", "smpc"), quick)
    assert set(unchanged.values()) == {paper}


def test_a_conditional_input_change_is_not_shared(quick: dict) -> None:
    """smpc reading validation.h5 (epsilon_p: budget) under the run only: not shared."""
    chance = {**quick["kdv"]["smpc"]["chance"], "epsilon_p": "budget"}
    roots = cfg.stage_roots(ablation_of(quick, "eps", "kdv", "smpc", chance=chance), quick)
    assert roots[("kdv", "smpc")] == Path("results/runs/eps")
    assert roots[("kdv", "validate")] == Path("results")


def test_shared_inputs_come_from_the_base_root(quick: dict) -> None:
    config = ablation_of(quick, "rho", "ns", "smpc", rho=0.5)
    roots = cfg.stage_roots(config, quick)
    paths = cfg.artifact_paths("ns", "smpc", cfg.run_root("rho"), roots=roots)
    assert paths["inputs"]["fields"] == Path("results/ns/pce/fields.h5")
    assert paths["outputs"]["closed_loop"] == Path("results/runs/rho/ns/smpc/closed_loop.h5")
    tables = cfg.artifact_paths(None, "tables", cfg.run_root("rho"), cases=["ns"],
                                roots=roots)["inputs"]
    assert tables["ns_smpc_metrics"] == Path("results/runs/rho/ns/smpc/metrics.json")
    assert tables["ns_train_benchmark"] == Path("results/benchmarks/train_pinn/ns.tsv")
    needs = [("ns", "smpc"), ("ns", "validate")]
    assert not cfg.figure_shared(config, quick, roots, "f", needs)
    assert cfg.figure_shared(config, quick, roots, "f", [("ns", "validate")])


def test_standalone_stage_commands_use_the_run_layout(tmp_path: Path) -> None:
    """`pinnpce smpc --config quick.yaml ablations/ns_cvxpy_qp.yaml` writes where the
    Snakemake rule would: its own run root, reading the shared paper artifacts."""
    from pinnpce import cli

    ablation = REPO / "config" / "ablations" / "ns_cvxpy_qp.yaml"
    results = tmp_path / "results"
    jobs = {}
    for stage in ("smpc", "project"):
        args = cli.build_parser().parse_args(
            [stage, "--case", "ns", "--config", str(PAPER), str(QUICK), str(ablation),
             "--results", str(results)])
        ((_, jobs[stage]),) = cli._standalone_jobs(args)
    assert jobs["smpc"]["outputs"]["closed_loop"] == \
        results / "runs" / "ns_cvxpy_qp" / "ns" / "smpc" / "closed_loop.h5"
    assert jobs["smpc"]["inputs"]["fields"] == results / "ns" / "pce" / "fields.h5"
    assert jobs["project"]["outputs"]["fields"] == results / "ns" / "pce" / "fields.h5"

def test_range_positivity_comes_from_the_case_declaration() -> None:
    """A case's ParameterLowerBound (class attribute) bounds its own *_range key, whatever
    the parameter is called; a case without the declaration gets no positivity check."""
    import dataclasses

    from pinnpce.config.semantics import range_lower_bounds, semantic_problems

    @dataclasses.dataclass(frozen=True)
    class Bounded:
        eps_range: tuple[float, float] = (0.5, 1.0)
        name: str = "no_such_case"
        parameter_lower_bound = 0.25

    @dataclasses.dataclass(frozen=True)
    class Unbounded:
        eps_range: tuple[float, float] = (0.5, 1.0)
        name: str = "other_case"

    known = {"no_such_case": Bounded, "other_case": Unbounded}
    assert range_lower_bounds(known) == {"no_such_case": {"eps_range": 0.25}}
    config = {"cases": ["no_such_case", "other_case"],
              "no_such_case": {"pde": {"eps_range": [0.1, 1.0]}},
              "other_case": {"pde": {"eps_range": [-1.0, 1.0]}}}
    messages = [message for _, message in semantic_problems(config, known)]
    assert messages == ["no_such_case.pde.eps_range: must be above 0.25, got [0.1, 1.0] (the "
                        "no_such_case case declares parameter_lower_bound = 0.25)"]
    config["no_such_case"]["pde"]["eps_range"] = [0.3, 1.0]
    assert semantic_problems(config, known) == []


def test_a_range_key_of_another_parameter_is_checked_against_the_case() -> None:
    """pde.<p>_range passes the schema (any case's parameter name); the case's dataclass
    decides: Burgers has nu_range only, so eps_range is refused naming the accepted keys."""
    config = raw_quick()
    config["burgers"]["pde"]["eps_range"] = [0.1, 0.2]
    message = problems(config)
    assert "burgers.pde.eps_range: the burgers case has no parameter 'eps_range'" in message
    assert "additional" not in message.lower()  # not a schema error


@pytest.mark.parametrize(("case", "smpc", "expected"), [
    ("burgers", {"measurement": {"noise_std": 0.0}},
     "config error: burgers.smpc.measurement.noise_std: expected number or null > 0, got 0.0"),
    ("burgers", {"measurement": {"sensors": "points", "positions": [5.0]}},
     "config error: burgers.smpc.measurement.positions: position(s) [5.0] lie outside the "
     "domain [0, 4] of burgers; give x inside it"),
    ("kdv", {"chance": {"sensors": [-1.0]}},
     "config error: kdv.smpc.chance.sensors: position(s) [-1.0] lie outside the domain [0, 20] "
     "of kdv; give x inside it"),
    ("burgers", {"chance": {"quantile": "median"}},
     "config error: burgers.smpc.chance.quantile: expected one of ['gaussian', 'cantelli', "
     "'pce'], got 'median'"),
    ("ns", {"feedback": "estimated"},
     "config error: ns.smpc.feedback: expected one of ['none', 'measured'], got 'estimated'"),
])
def test_bad_measured_loop_settings_are_one_line_config_errors(case: str, smpc: dict,
                                                              expected: str) -> None:
    """sigma_y <= 0, a sensor outside the domain, an unknown quantile or feedback name: one
    line naming the key, before any job (validate_config is what every rule runs first)."""
    config = cfg.merge_configs(raw_quick(), {case: {"smpc": smpc}})
    assert problems(config) == expected


def test_a_case_section_without_subsections_takes_the_schema_defaults() -> None:
    """A subsection left out is {} (its schema's defaults); only the SMPC keys that have no
    generic value must be given."""
    config = raw_quick()
    config["kdv"] = {"smpc": {"horizon": 10, "input_weight": 0.01,
                              "chance": {"enabled": False}}}
    filled = cfg.validate_config(config, known_cases=KNOWN)
    assert set(filled["kdv"]) == set(cfg.SECTIONS)
    for section in cfg.SECTIONS:
        if section != "smpc":
            assert filled["kdv"][section] == cfg.fill_section(section, {}), section
    config["kdv"] = {}
    message = problems(config)
    assert "kdv.smpc.horizon: missing required key" in message
    assert "kdv.pde: missing required key" not in message


def test_a_field_state_chance_constraint_without_sensors_is_a_config_error() -> None:
    """What the smpc stage would refuse (no x positions for the rows) is refused before any
    job, naming the key; an amplitude state (NS) needs none."""
    config = raw_quick()
    config["allen_cahn"]["smpc"]["chance"] = {"enabled": True, "upper": 0.65,
                                              "epsilon_p": "measured"}
    message = problems(config)
    assert message.startswith("config error: allen_cahn.smpc.chance.sensors: the chance "
                              "constraint is enabled and the allen_cahn state is a field"), message
    config["allen_cahn"]["smpc"]["chance"]["sensors"] = [1.0]
    cfg.validate_config(config, known_cases=KNOWN)
    assert "sensors" not in raw_quick()["ns"]["smpc"]["chance"]
    cfg.validate_config(raw_quick(), known_cases=KNOWN)


@pytest.mark.parametrize("smpc_map", ["auto", "surrogate"])
def test_the_uniform_input_without_a_galilean_shift_names_the_discretized_map(
        smpc_map: str) -> None:
    config = raw_quick()
    config["allen_cahn"]["smpc"]["loop_actuators"] = {"kind": "uniform"}
    config["allen_cahn"]["smpc"]["map"] = smpc_map
    message = problems(config)
    assert f"allen_cahn.smpc.map: {smpc_map} with the uniform input is the shift map" in message
    assert "GalileanShift" in message and "set map: discretized" in message
    config["allen_cahn"]["smpc"]["map"] = "discretized"
    cfg.validate_config(config, known_cases=KNOWN)


def test_the_shifted_baseline_variants_without_a_galilean_shift_are_a_config_error() -> None:
    config = raw_quick()
    config["allen_cahn"]["baseline"]["variants"] = ["a", "c"]
    assert problems(config) == (
        "config error: allen_cahn.baseline.variants: c run the shift map over the samples, "
        "which needs the GalileanShift capability (galilean_speed) that case allen_cahn "
        "lacks: set variants: [a] (the default is [a, b, c])")
    config["allen_cahn"]["baseline"]["variants"] = ["a"]
    cfg.validate_config(config, known_cases=KNOWN)


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_case_runs_from_the_smpc_keys_that_have_no_default(name: str) -> None:
    """A registered case (a module of pinnpce/pdes or of a package named in
    PINNPCE_CASE_PACKAGES) listed with only the SMPC keys without a generic value (and the
    baseline variant every case can run): the config validates (every other key its schema
    default, <case>.pde its dataclass's), and its stages and their params follow from the
    registry."""
    config = raw_quick()
    config["cases"] = [name]
    config[name] = {"smpc": {"horizon": 5, "input_weight": 0.01, "map": "discretized",
                             "chance": {"enabled": False}}, "baseline": {"variants": ["a"]}}
    if callable(getattr(CASES[name], "mode_amplitude", None)):
        config[name]["smpc"].pop("map")
    filled = cfg.validate_config(config, known_cases=KNOWN)
    stages = cfg.applicable_stages(filled, KNOWN)[name]
    assert stages[:6] == ("train", "reference", "project", "decay", "validate", "smpc")
    assert "actuator_sweep" not in stages  # no sweep configured
    for stage in stages:
        assert cfg.stage_params(filled, name, stage)["pde"] == {}
