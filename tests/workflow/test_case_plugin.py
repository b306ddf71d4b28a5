"""A case's own files are enough: a case module outside the repository, found through
PINNPCE_CASE_PACKAGES, runs the suite's case-parametrised checks and the workflow's DAG.

The test writes a throw-away case (the heat equation u_t = ν u_xx + f on [0, 2π) periodic,
ν ~ U[0.05, 0.15], u₀ = sin x, closed form e^{-νt} sin x) into a package in a temporary
folder, puts that folder on PYTHONPATH and names the package in PINNPCE_CASE_PACKAGES, then:

* runs the case-parametrised tests of the suite (``-k plugin_heat``), unedited, and checks
  that each of them ran for the new case and passed;
* dry-runs the quick config with the new case added by an overlay (``snakemake -n``): one
  job per stage it can run, its generic figures, the tables; the actuator sweep only when its
  config lists actuator sets.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from workflow_helpers import QUICK, REPO, copy_repo, dry_run, job_env, rule_counts

from pinnpce.config import RULE_NAMES
from pinnpce.pdes import CASE_PACKAGES_ENV, CaseDiscoveryError, case_packages, discover_cases

CASE_NAME = "plugin_heat"
PACKAGE = "pinnpce_plugin_cases_for_tests"

CASE_MODULE = '''"""The heat equation with an uncertain diffusivity: a case written outside pinnpce.

    u_t = nu u_xx + f,  x in [0, 2 pi) periodic,  t in [0, 1],  nu = 0.1 + 0.05 xi,
    u(x, 0) = sin x,  exact u = exp(-nu t) sin x.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from pinnpce.pdes.base import UncertainParameter, periodic_actuator_shapes, uncertain_parameter


@dataclass(frozen=True)
class PluginHeat:
    """u_t = nu u_xx + f on [0, 2 pi) (module docstring)."""

    nu_range: tuple[float, float] = (0.05, 0.15)
    T: float = 1.0
    family: str = "legendre"
    jacobi_alpha: float | None = None
    jacobi_beta: float | None = None
    laguerre_shape: float | None = None
    name: str = "plugin_heat"
    components: tuple[str, ...] = ("u",)
    ic_components: tuple[str, ...] = ("u",)
    space_names: tuple[str, ...] = ("x",)
    derivatives_needed: tuple[str, ...] = ("u", "u_t", "u_xx")
    default_grid: Mapping[str, int] = field(default_factory=lambda: {"nx": 32, "nt": 21})

    parameter_lower_bound: ClassVar[float] = 0.0
    reference_resolution: ClassVar[Mapping[str, float]] = MappingProxyType(
        {"nx": 64, "dt": 1e-3})

    @property
    def lengths(self) -> tuple[float, ...]:
        return (2 * np.pi,)

    @property
    def parameter(self) -> UncertainParameter:
        return uncertain_parameter(self, "nu")

    def linear_symbol(self, k: np.ndarray, k_odd: np.ndarray, nu: np.ndarray) -> np.ndarray:
        return -nu * k**2 + 0j

    def nonlinear_multiplier(self, k: np.ndarray, k_odd: np.ndarray) -> np.ndarray:
        return np.zeros_like(k, dtype=np.complex128)

    def nonlinearity(self, u: Any) -> Any:
        return 0.0 * u

    def nonlinearity_derivative(self, u: Any) -> Any:
        return 0.0 * u

    def actuator_shapes(self, kind: str, count: int, x: np.ndarray,
                        width: float | None = None) -> np.ndarray:
        return periodic_actuator_shapes(kind, count, x, 2 * np.pi, width)

    def exact_solution(self, x: Any, t: Any, nu: Any) -> Any:
        return np.exp(-nu * t) * np.sin(x)

    def initial_condition(self, *coords: np.ndarray, nu: Any = None) -> dict[str, np.ndarray]:
        (x,) = coords
        return {"u": np.sin(x)}

    def residual(self, d: Mapping[str, Any], nu: Any, forcing: Any = 0.0) -> tuple[Any, ...]:
        return (d["u_t"] - nu * d["u_xx"] - forcing,)

    def reference_trajectory(self, t: np.ndarray, *coords: np.ndarray) -> np.ndarray:
        (x,) = coords
        return 0.8 * np.sin(x) + 0.0 * np.asarray(t)


CASE = PluginHeat
'''

#: The suite's case-parametrised tests (parametrised over pinnpce.pdes.CASES): each must run
#: for the new case, unedited.
CASE_PARAMETRISED = {
    "tests/core/test_pdes.py": ("test_cases_satisfy_protocol",
                                "test_a_case_fits_the_shapes_it_declares"),
    "tests/core/test_capabilities.py": ("test_a_case_provides_each_capability_it_starts_whole",),
    "tests/pinn/test_pinn_derivatives.py": ("test_taylor_equals_autograd_for_every_case",),
    "tests/pinn/test_pinn_quick_config.py": (
        "test_every_case_has_a_quick_validation_limit_below_the_zero_prediction",),
    "tests/workflow/test_workflow_config.py": (
        "test_every_case_runs_from_the_smpc_keys_that_have_no_default",),
    "tests/plotting/test_figures_stage.py": (
        "test_every_case_gets_its_forward_and_controlled_figures",),
}


@pytest.fixture(scope="module")
def case_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding the throw-away case package (what goes on PYTHONPATH)."""
    root = tmp_path_factory.mktemp("plugin")
    package = root / PACKAGE
    package.mkdir()
    (package / "__init__.py").write_text('"""Cases outside pinnpce (a test writes them)."""\n')
    (package / "heat.py").write_text(CASE_MODULE)
    (package / "_helpers.py").write_text("CASE = None  # a _-prefixed module is never a case\n")
    return root


@pytest.fixture()
def plugin_env(case_root: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The environment of every process below: the package importable and named."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(REPO / "src"), str(case_root), *filter(None, [os.environ.get("PYTHONPATH")])]))
    monkeypatch.setenv(CASE_PACKAGES_ENV, PACKAGE)
    return case_root


def test_the_variable_names_the_extra_packages() -> None:
    assert case_packages({}) == ["pinnpce.pdes"]
    assert case_packages({CASE_PACKAGES_ENV: f" {PACKAGE}, ,other "}) == [
        "pinnpce.pdes", PACKAGE, "other"]


def test_a_case_package_is_discovered_beside_the_package_cases(
        case_root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(case_root))
    found = discover_cases(["pinnpce.pdes", PACKAGE])
    assert list(found) == ["allen_cahn", "burgers", "kdv", "ns", CASE_NAME]
    assert found[CASE_NAME].__module__ == f"{PACKAGE}.heat"


def test_a_bad_case_package_is_named(case_root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(case_root))
    with pytest.raises(CaseDiscoveryError, match=rf"{CASE_PACKAGES_ENV}: cannot import case "
                                                r"package 'no_such_case_package'"):
        discover_cases(["pinnpce.pdes", "no_such_case_package"])
    with pytest.raises(CaseDiscoveryError, match="is a module, not a package"):
        discover_cases([f"{PACKAGE}.heat"])
    clash = case_root / "clashing_cases_for_tests"
    clash.mkdir(exist_ok=True)
    (clash / "__init__.py").write_text("")
    (clash / "again.py").write_text(CASE_MODULE.replace('"plugin_heat"', '"burgers"'))
    with pytest.raises(TypeError, match=r"case name 'burgers' is used by Burgers "
                                        r"\(pinnpce.pdes.burgers\) and PluginHeat "
                                        r"\(clashing_cases_for_tests.again\)"):
        discover_cases(["pinnpce.pdes", "clashing_cases_for_tests"])


def test_a_case_package_that_does_not_import_is_a_one_line_config_error(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CASE_PACKAGES_ENV, "no_such_case_package")
    result = subprocess.run(
        [sys.executable, "-m", "pinnpce.cli", "validate-config", QUICK],
        cwd=REPO, env=job_env(), capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert result.stderr.strip() == (
        f"config error: case discovery: {CASE_PACKAGES_ENV}: cannot import case package "
        "'no_such_case_package' (No module named 'no_such_case_package'); put its parent "
        f"folder on PYTHONPATH or remove it from {CASE_PACKAGES_ENV}")


def test_the_suite_checks_a_case_from_its_own_files_only(plugin_env: Path) -> None:
    """The case-parametrised tests, unedited, run for the new case and pass."""
    result = subprocess.run(
        [sys.executable, "-m", "pytest", *CASE_PARAMETRISED, "-k", CASE_NAME, "-v",
         "-p", "no:cacheprovider"],
        cwd=REPO, env=job_env(), capture_output=True, text=True, timeout=600)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-6000:]
    for path, tests in CASE_PARAMETRISED.items():
        for test in tests:
            assert f"{path}::{test}[{CASE_NAME}] PASSED" in output, (test, output[-4000:])


@pytest.mark.parametrize("sweep", [[], [{"kind": "uniform"}, {"kind": "fourier", "count": 2}]],
                         ids=["no_sweep", "sweep"])
def test_the_quick_dag_takes_a_case_from_its_own_files_only(
        plugin_env: Path, tmp_path: Path, sweep: list) -> None:
    """README "Add a case": an overlay listing the new case with only the SMPC keys that
    have no generic value; every other subsection takes its schema defaults."""
    repo = copy_repo(tmp_path / "repo")
    overlay = {"cases": ["burgers", CASE_NAME], CASE_NAME: {"smpc": {
        "horizon": 5, "input_weight": 0.01, "map": "discretized", "report_times": [0.5],
        "chance": {"sensors": [1.5], "upper": 0.9}, "actuators": {"sweep": sweep}},
        "baseline": {"variants": ["a"]}}}
    (repo / "with_case.yaml").write_text(yaml.safe_dump(overlay, sort_keys=False))
    jobs = dry_run(repo, "--configfile", QUICK, "with_case.yaml")
    stages = {rule for rule, case in jobs if case == CASE_NAME}
    expected = {RULE_NAMES[s] for s in ("train", "reference", "project", "decay", "validate",
                                        "smpc", "baseline")}
    assert stages == expected | ({RULE_NAMES["actuator_sweep"]} if sweep else set())
    counts = rule_counts(jobs)
    for figure in ("forward", "controlled", "violation_rates", "time_to_accuracy",
                   "error_budget", "learning", "speedup_vs_samples"):
        assert counts[f"figure_fig_{figure}_{CASE_NAME}"] == 1, figure
    assert counts[f"figure_fig_actuator_sweep_{CASE_NAME}"] == (1 if sweep else 0)
    assert counts["tables"] == 1 and counts["train_pinn"] == 2
