"""Every config default is written once, in its schema.

* each stage's settings dataclass has exactly its section's keys and no default of its own
  (a missing key is refused by name, never filled from code or from another case);
* ``fill_section`` + ``from_section`` build the settings of every case of the paper config,
  and a section without the paper's values gets the schema's generic defaults or a config
  error naming the key;
* an AST scan of ``src/pinnpce`` finds no schema default repeated in code: no
  ``.get("<key>", <default>)``, no dict literal of defaults, no settings field or function
  parameter named like a config key with the schema's default value (the exceptions are
  listed in :data:`ALLOWED` with the reason).
"""

from __future__ import annotations

import ast
import dataclasses
import typing
from pathlib import Path
from typing import Any

import pytest
import yaml

from pinnpce.analysis.settings import DecaySettings, ValidationSettings
from pinnpce.config import ConfigError, fill_section, global_defaults, load_config, schema_folder
from pinnpce.config.settings import SettingsError
from pinnpce.pdes import CASES
from pinnpce.pinn.config import PinnConfig
from pinnpce.smpc.experiments.settings import BaselineSettings, SMPCSettings
from pinnpce.solvers.reference import ReferenceSettings

ROOT = Path(__file__).resolve().parents[2]
SCHEMAS = schema_folder()  # the packaged schemas (workflow/schemas links to them)
SETTINGS = {"reference": ReferenceSettings, "decay": DecaySettings, "pinn": PinnConfig,
            "validate": ValidationSettings, "smpc": SMPCSettings, "baseline": BaselineSettings}

#: (file, what) pairs the scan may report, and why they are not a second copy of a config
#: default.
ALLOWED = {
    # a case's own parameters are the `pde` section's "case default" (the schema has none)
    ("src/pinnpce/pdes/base.py", "field family = 'legendre'"),
    *{(f"src/pinnpce/pdes/{cls.__module__.rpartition('.')[2]}.py", "field family = 'legendre'")
      for cls in CASES.values()},
    # solver and Monte Carlo API defaults for callers without a config (the plant, the
    # tests); the stages pass reference.scheme / picard_iterations / the family explicitly
    ("src/pinnpce/solvers/spectral1d.py", "def __init__(scheme='etdrk4')"),
    ("src/pinnpce/solvers/ns2d.py", "def __init__(scheme='etdrk4')"),
    ("src/pinnpce/solvers/fd_burgers.py", "def __init__(picard_iterations=1)"),
    ("src/pinnpce/solvers/montecarlo.py", "def monte_carlo_moments(family='legendre')"),
    ("src/pinnpce/analysis/mc_validation.py", "def run_monte_carlo(family='legendre')"),
    # the measured loop's sensor and posterior API defaults for callers without a config;
    # measured_experiment passes smpc.measurement.interpolation / grid_points explicitly
    ("src/pinnpce/smpc/estimation/measurement.py", "field interpolation = 'linear'"),
    ("src/pinnpce/smpc/estimation/xi_posterior.py", "field grid_points = 256"),
    # pinn API defaults for callers without a config (the tests build small pools and
    # networks directly); the trainer passes pinn.xi_sampling, pinn.node_fraction and the
    # seed to build_pools, make_network every network key of the pinn section, and the
    # train stage the global seed and device to train / the trainer
    *{("src/pinnpce/pinn/collocation.py", f"def build_pools({what})")
      for what in ("xi_sampling='mixed'", "node_fraction=0.5", "seed=0")},
    *{("src/pinnpce/pinn/network.py", f"field {what}")
      for what in ("hidden = (60, 60, 40)", "activation = 'tanh'", "fourier_modes = 8",
                   "bc = 'fourier'", "ic_time = 'linear'", "ic_time_scale = 0.1")},
    *{("src/pinnpce/pinn/training.py", f"def {name}({what})")
      for name in ("train", "__init__") for what in ("seed=0", "device='auto'")},
    # the tolerance of the initial-condition series fit, not the smpc section's `tol`
    ("src/pinnpce/pinn/initial.py", "def fit_initial_condition(tol=1e-10)"),
}


def _schema(name: str) -> dict[str, Any]:
    return yaml.safe_load((SCHEMAS / "sections" / f"{name}.schema.yaml").read_text())


def _check_mirror(cls: type, schema: dict[str, Any], where: str) -> None:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    assert set(fields) == set(schema["properties"]), where
    hints = typing.get_type_hints(cls)
    for name, field in fields.items():
        assert field.default is dataclasses.MISSING, f"{where}.{name} has a default in code"
        assert field.default_factory is dataclasses.MISSING, f"{where}.{name}"
        if dataclasses.is_dataclass(hints[name]):
            _check_mirror(hints[name], schema["properties"][name], f"{where}.{name}")


@pytest.mark.parametrize("name", sorted(SETTINGS))
def test_settings_mirror_their_schema_and_hold_no_default(name: str) -> None:
    _check_mirror(SETTINGS[name], _schema(name), name)


@pytest.mark.parametrize("name", sorted(SETTINGS))
def test_paper_sections_make_settings_and_a_missing_key_is_named(name: str) -> None:
    config = load_config(ROOT / "config" / "config.yaml", known_cases=CASES)
    for case in config["cases"]:
        section = fill_section(name, config[case][name], where=f"{case}.{name}")
        settings = SETTINGS[name].from_section(section, f"{case}.{name}")
        key = next(iter(section))
        with pytest.raises(SettingsError, match=rf"{case}\.{name}: missing key\(s\) {key}"):
            SETTINGS[name].from_section({k: v for k, v in section.items() if k != key},
                                        f"{case}.{name}")
        assert dataclasses.is_dataclass(settings)


def test_a_case_without_paper_values_gets_generic_defaults_or_a_named_error() -> None:
    """Never another case's values: the SMPC horizon and input weight have no generic value."""
    with pytest.raises(ConfigError, match=r"newcase\.smpc\.horizon: missing required key"):
        fill_section("smpc", {"input_weight": 0.01}, where="newcase.smpc")
    with pytest.raises(ConfigError, match=r"newcase\.smpc\.input_weight: missing required"):
        fill_section("smpc", {"horizon": 10}, where="newcase.smpc")
    generic = SMPCSettings.from_section(fill_section("smpc", {"horizon": 10,
                                                              "input_weight": 0.01}))
    assert (generic.update_every, generic.rho, generic.input_bounds, generic.report_times,
            generic.control_moves) == (1, 0.0, None, None, None)
    assert (generic.chance.sensors, generic.chance.upper, generic.chance.lower) == (
        None, None, None)
    reference = ReferenceSettings.from_section(fill_section("reference", {}))
    assert (reference.nx, reference.dt) == (None, None)  # the case's ReferenceResolution
    assert global_defaults() == {"seed": 0, "device": "auto", "run": "paper",
                                 "paper_values": "config/paper_values.yaml"}


# --------------------------------------------------------------------------- source scan

def _defaults(schema: dict[str, Any]) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {}
    for key, spec in (schema.get("properties") or {}).items():
        if not isinstance(spec, dict):
            continue
        if "default" in spec:
            out.setdefault(key, []).append(spec["default"])
        for sub, values in _defaults(spec).items():
            out.setdefault(sub, []).extend(values)
    return out


def _schema_defaults() -> dict[str, list[Any]]:
    out = _defaults(yaml.safe_load((SCHEMAS / "config.schema.yaml").read_text()))
    for file in sorted((SCHEMAS / "sections").glob("*.schema.yaml")):
        for key, values in _defaults(yaml.safe_load(file.read_text())).items():
            out.setdefault(key, []).extend(values)
    return out


def _normal(value: Any) -> Any:
    if isinstance(value, dict):
        return ("dict", tuple(sorted((str(k), _normal(v)) for k, v in value.items())))
    if isinstance(value, list | tuple):
        return ("list", tuple(_normal(v) for v in value))
    if isinstance(value, bool):
        return ("bool", value)
    if isinstance(value, int | float):
        return ("number", float(value))
    return (type(value).__name__, value)


def _literal(node: ast.AST) -> Any:
    try:
        return ast.literal_eval(node)
    except (ValueError, SyntaxError, TypeError):
        return ...


def scan(root: Path = ROOT) -> list[tuple[str, int, str]]:
    """(file, line, what) of every config default repeated in ``src/pinnpce``."""
    defaults = {key: {_normal(v) for v in values if v is not None}
                for key, values in _schema_defaults().items()}

    def repeats(key: Any, node: ast.AST) -> bool:
        value = _literal(node)
        return (isinstance(key, str) and key in defaults and value is not ...
                and value is not None and _normal(value) in defaults[key])

    found = []
    for path in sorted((root / "src" / "pinnpce").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr in ("get", "setdefault") and len(node.args) == 2
                    and isinstance(node.args[0], ast.Constant)
                    and repeats(node.args[0].value, node.args[1])):
                found.append((rel, node.lineno, f'.get("{node.args[0].value}", ...)'))
            if isinstance(node, ast.Dict):
                keys = [k.value for k, v in zip(node.keys, node.values, strict=True)
                        if isinstance(k, ast.Constant) and repeats(k.value, v)]
                if len(keys) >= 2:
                    found.append((rel, node.lineno, f"dict of defaults {keys}"))
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                args = node.args.args + node.args.kwonlyargs
                given = ([None] * (len(node.args.args) - len(node.args.defaults))
                         + list(node.args.defaults) + list(node.args.kw_defaults))
                found += [(rel, node.lineno, f"def {node.name}({a.arg}={_literal(d)!r})")
                          for a, d in zip(args, given, strict=True)
                          if d is not None and repeats(a.arg, d)]
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and node.value is not None and repeats(node.target.id, node.value)):
                found.append((rel, node.lineno,
                              f"field {node.target.id} = {_literal(node.value)!r}"))
    return found


def test_no_schema_default_is_written_again_in_the_source() -> None:
    repeated = [(f, line, what) for f, line, what in scan() if (f, what) not in ALLOWED]
    assert not repeated, "config defaults repeated outside the schemas: " + "; ".join(
        f"{f}:{line}: {what}" for f, line, what in repeated)


def test_the_scan_finds_a_repeated_default(tmp_path: Path) -> None:
    """The scan is not blind: a `.get` with a schema default and a default dict are found."""
    src = tmp_path / "src" / "pinnpce"
    src.mkdir(parents=True)
    (src / "bad.py").write_text('def f(s):\n    return s.get("horizon_unused", 1), '
                                's.get("mc_samples", 50000)\n'
                                'D = {"n_nodes": 15, "max_degree": 10}\n'
                                'def g(max_iter=200):\n    return max_iter\n')
    (tmp_path / "workflow").symlink_to(ROOT / "workflow")
    found = {what for _, _, what in scan(tmp_path)}
    assert found == {'.get("mc_samples", ...)', "dict of defaults ['n_nodes', 'max_degree']",
                     "def g(max_iter=200)"}
