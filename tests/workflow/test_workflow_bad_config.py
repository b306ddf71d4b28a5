"""A bad config stops `snakemake` before any job, with one line naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from workflow_helpers import copy_repo, snakemake

QUICK = "config/quick.yaml"


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return copy_repo(tmp_path_factory.mktemp("badcfg") / "repo")


def run_with(repo: Path, name: str, override: dict) -> tuple[int, str, str]:
    """A real (not dry) run of the quick workflow with ``override`` merged over it."""
    extra = repo / "config" / f"{name}.yaml"
    extra.write_text(yaml.safe_dump(override))
    result = snakemake(repo, "-j1", "--configfile", QUICK, str(extra.relative_to(repo)),
                       timeout=120)
    return result.returncode, result.stdout, result.stderr


CASES = [
    ("unknown_key", {"burgers": {"grid": {"nz": 8}}},
     "burgers.grid.nz: unknown key"),
    ("unknown_top_key", {"sed": 1}, "sed: unknown top-level key (did you mean 'seed'?)"),
    ("wrong_type", {"kdv": {"pce": {"order": "three"}}},
     "kdv.pce.order: expected integer >= 0, got 'three'"),
    ("order_too_large", {"ns": {"pce": {"order": 6}}},
     "ns.pce.order = 6 is too large for ns.quadrature.n_nodes = 5"),
    ("inverted_range", {"burgers": {"pde": {"nu_range": [0.02, 0.01]}}},
     "burgers.pde.nu_range: lower end 0.02 must be below the upper end 0.01"),
    ("unknown_case", {"cases": ["burgers", "no_such_case"]},
     "cases[1]: 'no_such_case' has no PDE module"),
    ("bad_device", {"device": "tpu"}, "device: expected one of ['auto', 'cpu', 'cuda'], got 'tpu'"),
    ("unsafe_run_name", {"run": "../paper"},
     "run: '../paper' is not a valid run name (it becomes the folder results/runs/<run>/)"),
    ("ablations/unnamed_run", {"ns": {"smpc": {"rho": 0.5}}},
     "ablations/unnamed_run.yaml: an ablation file must name its run (results/runs/<run>/); "
     "add the line 'run: unnamed_run'"),
]


@pytest.mark.parametrize(("name", "override", "expected"), CASES,
                         ids=[c[0].replace("/", "_") for c in CASES])
def test_bad_config_fails_before_any_job(repo: Path, name: str, override: dict,
                                         expected: str) -> None:
    code, out, err = run_with(repo, name, override)
    assert code != 0
    lines = [line for line in err.splitlines() if line.startswith("config error")]
    assert len(lines) == 1, f"expected one 'config error' line, got:\n{err}"
    assert expected in lines[0], lines[0]
    assert "rule " not in out + err and "Building DAG" not in out + err, "a job was scheduled"
    assert not (repo / "results").exists() or not any((repo / "results").rglob("*.h5"))
