"""The locked environment: requirements-lock.txt pins every package
with hashes, the running environment is the locked one, and workflow/envs/pinnpce.yaml
(for --software-deployment-method conda; conda is not reachable here, so this checks that
it parses and matches the lock, not that conda builds it) lists the same packages."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import yaml
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

REPO = Path(__file__).resolve().parents[2]
LOCK = REPO / "requirements-lock.txt"
TORCH_PIN = REPO / "requirements-torch.txt"
CONDA_ENV = REPO / "workflow" / "envs" / "pinnpce.yaml"
GENERATOR = REPO / "workflow" / "envs" / "conda_env_from_lock.py"


def requirement_blocks(text: str) -> list[str]:
    """Each requirement of a pip requirements file with its continuation lines joined."""
    blocks, current = [], ""
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        current += line.rstrip("\\").strip() + " "
        if not line.rstrip().endswith("\\"):
            blocks.append(current.strip())
            current = ""
    return blocks


def locked() -> dict[str, str]:
    pins = {}
    for block in requirement_blocks(LOCK.read_text()):
        requirement = Requirement(block.split(" --hash")[0])
        pins[canonicalize_name(requirement.name)] = str(requirement.specifier)[2:]
    return pins


def torch_pin() -> str:
    (block,) = requirement_blocks(TORCH_PIN.read_text())
    requirement = Requirement(block)
    assert canonicalize_name(requirement.name) == "torch"
    return str(requirement.specifier)[2:]


def test_every_locked_requirement_is_pinned_exactly_with_hashes() -> None:
    blocks = requirement_blocks(LOCK.read_text())
    assert len(blocks) >= 50
    for block in blocks:
        spec = block.split(" --hash")[0]
        assert re.fullmatch(r"[A-Za-z0-9._-]+==[^\s=]+", spec), f"not an exact pin: {spec}"
        assert re.search(r"--hash=sha256:[0-9a-f]{64}", block), f"no sha256 hash: {spec}"
    assert not [line for line in LOCK.read_text().splitlines()
                if line.startswith(("--index-url", "--extra-index-url", "--find-links", "-f "))]


def test_lock_covers_every_declared_dependency_but_torch() -> None:
    """torch comes from requirements-torch.txt (installed first); everything else pyproject
    declares, extras test and slurm included, is in the lock (the benchmark-only extra
    ``bench`` is not: ``make lock`` resolves ``--extra test --extra slurm``)."""
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    locked_extras = ("test", "slurm")
    declared = [*project["dependencies"],
                *(dep for extra in locked_extras
                  for dep in project["optional-dependencies"][extra])]
    pins = locked()
    assert "torch" not in pins
    for dep in declared:
        requirement = Requirement(dep)
        name = canonicalize_name(requirement.name)
        if name == "torch":
            assert requirement.specifier.contains(Version(torch_pin()))
            continue
        assert name in pins, f"{name} (pyproject.toml) is not in {LOCK.name}: run make lock"
        assert requirement.specifier.contains(Version(pins[name]), prereleases=True), dep


def test_this_environment_is_the_locked_one() -> None:
    """The interpreter running the tests has exactly the lock's versions (make venv), the
    pinned torch, and a consistent dependency set (pip check)."""
    different = {}
    for name, version in locked().items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            installed = None
        if installed is None or Version(installed) != Version(version):
            different[name] = (version, installed)
    assert not different, f"installed versions differ from {LOCK.name} (locked, installed): " \
                          f"{different}; rebuild with rm -rf .venv && make venv"
    assert Version(metadata.version("torch")).public == torch_pin()
    check = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True,
                           text=True, check=False)
    assert check.returncode == 0, check.stdout + check.stderr


def test_conda_env_parses_and_lists_the_lock() -> None:
    env = yaml.safe_load(CONDA_ENV.read_text())
    dependencies = env["dependencies"]
    assert "python=3.11" in dependencies and "pip" in dependencies
    (pip_section,) = [item["pip"] for item in dependencies if isinstance(item, dict)]
    pins = {}
    for entry in pip_section:
        if entry.startswith("--"):
            continue
        requirement = Requirement(entry)
        pins[canonicalize_name(requirement.name)] = str(requirement.specifier)[2:]
    assert pins == {**locked(), "torch": torch_pin()}


def test_conda_env_is_what_make_lock_writes() -> None:
    spec = importlib.util.spec_from_file_location("conda_env_from_lock", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert CONDA_ENV.read_text() == module.conda_env(LOCK, TORCH_PIN), \
        f"{CONDA_ENV} is stale: run make lock (or workflow/envs/conda_env_from_lock.py)"


def test_every_rule_names_the_conda_env() -> None:
    """`conda: CONDA_ENV` beside every `shell:` (what snakemake --lint asks for)."""
    for path in sorted((REPO / "workflow" / "rules").glob("*.smk")):
        text = path.read_text()
        shells = len(re.findall(r"^\s+shell:", text, flags=re.M))
        condas = len(re.findall(r"^\s+conda:\n\s+CONDA_ENV$", text, flags=re.M))
        assert shells == condas, f"{path.name}: {shells} shell rules, {condas} with conda:"
    common = (REPO / "workflow" / "rules" / "common.smk").read_text()
    relative = re.search(r'^CONDA_ENV = "(.+)"$', common, flags=re.M).group(1)
    assert ((REPO / "workflow" / "rules") / relative).resolve() == CONDA_ENV
