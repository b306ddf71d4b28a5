"""Config loader fuzz: valid configs never crash, invalid ones always give
the documented one-line ``ConfigError`` naming the key.

The generators start from config/quick.yaml merged over config/config.yaml (what
Snakemake sees) and change it within, or just outside, the schema and the semantic
rules of ``pinnpce.config``.
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinnpce import config as cfg
from pinnpce.pdes import CASES, get_case

REPO = Path(__file__).resolve().parents[2]
KNOWN = dict(CASES)
BASE = cfg.merge_configs(cfg.load_yaml(REPO / "config" / "config.yaml"),
                         cfg.load_yaml(REPO / "config" / "quick.yaml"))
CASE_NAMES = list(BASE["cases"])


def range_key(case: str) -> str:
    """The case's own ``<p>_range`` key (``nu_range``, or e.g. ``eps_range``)."""
    return f"{get_case(case).parameter.name}_range"


FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def fresh() -> dict:
    return copy.deepcopy(BASE)


@st.composite
def valid_configs(draw: st.DrawFn) -> dict:
    config = fresh()
    config["seed"] = draw(st.integers(0, 2**31 - 1))
    config["device"] = draw(st.sampled_from(["auto", "cpu", "cuda"]))
    chosen = draw(st.lists(st.sampled_from(CASE_NAMES), min_size=1, max_size=3, unique=True))
    config["cases"] = chosen
    for case in chosen:
        section = config[case]
        n_nodes = draw(st.integers(1, 9))
        section["quadrature"] = {"family": "legendre", "n_nodes": n_nodes}
        section["pce"] = {"order": draw(st.integers(0, n_nodes - 1))}
        section["grid"]["nx"] = draw(st.integers(2, 512))
        section["grid"]["nt"] = draw(st.integers(2, 512))
        low = draw(st.floats(1e-4, 10.0, allow_nan=False))
        width = draw(st.floats(1e-4, 10.0, allow_nan=False))
        section["pde"][range_key(case)] = [low, low + width]
        if draw(st.booleans()):  # an empty section takes the schema defaults
            section[draw(st.sampled_from(["quadrature", "pce", "decay", "validate"]))] = {}
            if section["quadrature"] == {} or section["pce"] == {}:
                section["quadrature"], section["pce"] = {}, {}
    return config


@FUZZ
@given(config=valid_configs())
def test_random_valid_configs_validate(config: dict) -> None:
    original = copy.deepcopy(config)
    filled = cfg.validate_config(config, known_cases=KNOWN)
    assert config == original, "validate_config must not modify its input"
    for case in config["cases"]:
        order, nodes = filled[case]["pce"]["order"], filled[case]["quadrature"]["n_nodes"]
        assert 2 * order <= 2 * nodes - 1
        for stage in cfg.CASE_STAGES:
            params = cfg.stage_params(filled, case, stage)
            assert cfg.params_json(params)


#: (description, mutation) pairs: each breaks one rule and returns the key path it names.
def _unknown_key(config: dict, case: str, name: str) -> str:
    section = sorted(k for k in config[case] if isinstance(config[case][k], dict))[0]
    config[case][section][name] = 1
    return f"{case}.{section}.{name}"


def _wrong_type(config: dict, case: str, name: str) -> str:
    config[case]["grid"]["nt"] = name  # a string where an integer >= 2 belongs
    return f"{case}.grid.nt"


def _order_too_large(config: dict, case: str, name: str) -> str:
    nodes = config[case]["quadrature"]["n_nodes"]
    config[case]["pce"]["order"] = nodes + len(name) % 4
    return f"{case}.pce.order"


def _inverted_range(config: dict, case: str, name: str) -> str:
    key = range_key(case)
    low, high = config[case]["pde"][key]
    config[case]["pde"][key] = [high, low]
    return f"{case}.pde.{key}"


def _negative_seed(config: dict, case: str, name: str) -> str:
    config["seed"] = -1 - len(name)
    return "seed"


def _unknown_case(config: dict, case: str, name: str) -> str:
    config["cases"] = [*config["cases"], f"zz{name}"]
    config[f"zz{name}"] = copy.deepcopy(config[case])
    return f"cases[{len(config['cases']) - 1}]"


def _pde_key(config: dict, case: str, name: str) -> str:
    config[case]["pde"][f"zz{name}"] = 1.0
    return f"{case}.pde.zz{name}"


MUTATIONS = [_unknown_key, _wrong_type, _order_too_large, _inverted_range, _negative_seed,
             _unknown_case, _pde_key]
NAMES = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=3, max_size=12).filter(
    lambda s: s[0] != "_")


@FUZZ
@given(mutation=st.sampled_from(MUTATIONS), case=st.sampled_from(CASE_NAMES), name=NAMES)
def test_random_invalid_configs_name_the_key(mutation, case: str, name: str) -> None:
    config = fresh()
    if mutation is _unknown_key and name in {k for sec in config[case].values()
                                             if isinstance(sec, dict) for k in sec}:
        name = f"zz_{name}"
    key = mutation(config, case, name)
    with pytest.raises(cfg.ConfigError) as info:
        cfg.validate_config(config, known_cases=KNOWN)
    message = str(info.value)
    assert message.startswith("config error: ") and "\n" not in message
    assert f"{key}:" in message or f"{key} =" in message, (key, message)
    assert all(problem for problem in info.value.problems)


@FUZZ
@given(value=st.one_of(st.none(), st.integers(), st.floats(allow_nan=True), st.text(max_size=5),
                       st.lists(st.integers(), max_size=3), st.booleans()))
def test_any_value_for_a_section_never_crashes(value: object) -> None:
    """Whatever a hand edit puts where a section belongs: a ConfigError or a valid config."""
    config = fresh()
    config[CASE_NAMES[0]]["smpc"] = value
    try:
        cfg.validate_config(config, known_cases=KNOWN)
    except cfg.ConfigError as err:
        assert f"{CASE_NAMES[0]}.smpc" in str(err)
    else:
        assert isinstance(value, dict)
