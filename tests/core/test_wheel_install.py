"""A wheel install carries its schemas: `pinnpce validate-config` works outside the source tree.

The wheel is built (``pip wheel --no-deps --no-build-isolation``) from a copy of the
package sources, installed with ``pip install --no-deps --target`` into a temporary folder,
and run from a working directory outside the repository with ``PYTHONPATH`` set to that
folder only (the dependencies come from this interpreter's site-packages). The child
process reports where ``pinnpce`` and its schema were imported from, so the test fails if
the source tree (or the editable install of a checkout) was used instead of the wheel.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SCHEMAS = ROOT / "src" / "pinnpce" / "config" / "schemas"

#: Run in the child: where pinnpce, its config package and its schema come from.
WHERE = ("import json, pinnpce, pinnpce.config as c; "
         "print(json.dumps({'pinnpce': pinnpce.__file__, 'schema': str(c.default_schema_path())}))")


def _run(args: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel of this checkout, built from a copy (the checkout gets no build/ folder)."""
    source = tmp_path_factory.mktemp("source")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, source / name)
    shutil.copytree(ROOT / "src", source / "src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc"))
    out = tmp_path_factory.mktemp("wheel")
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                  "--no-index", "-q", "-w", str(out), str(source)], source, dict(os.environ))
    assert built.returncode == 0, built.stderr
    (whl,) = out.glob("pinnpce-*.whl")
    return whl


def test_wheel_holds_every_schema(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    schemas = sorted(SCHEMAS.rglob("*.schema.yaml"))
    assert len(schemas) > 5, schemas
    for file in schemas:
        assert f"pinnpce/config/schemas/{file.relative_to(SCHEMAS).as_posix()}" in names, file


@pytest.mark.slow
def test_installed_wheel_validates_the_paper_config_outside_the_source_tree(
        wheel: Path, tmp_path: Path) -> None:
    target = tmp_path / "site"
    installed = _run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                      "--target", str(target), str(wheel)], tmp_path, dict(os.environ))
    assert installed.returncode == 0, installed.stderr
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target), "PYTHONNOUSERSITE": "1"}

    where = _run([sys.executable, "-c", WHERE], outside, env)
    assert where.returncode == 0, where.stderr
    origin = {key: Path(value) for key, value in json.loads(where.stdout).items()}
    for key, path in origin.items():
        assert path.is_relative_to(target), (key, path)  # the wheel, not a source tree
        assert not path.is_relative_to(ROOT), (key, path)
    assert origin["schema"].is_file()

    script = target / "bin" / "pinnpce"
    config = ROOT / "config" / "config.yaml"
    checked = _run([sys.executable, str(script), "validate-config", str(config)], outside, env)
    assert checked.returncode == 0, checked.stderr
    assert checked.stdout.startswith("config OK:"), checked.stdout
    cases = ", ".join(yaml.safe_load(config.read_text())["cases"])
    assert f"(cases: {cases})" in checked.stdout, checked.stdout

    # The installed schema is the one checked: a bad key is refused with its key path.
    bad = outside / "bad.yaml"
    bad.write_text("burgers:\n  pinn:\n    steps: many\n")
    refused = _run([sys.executable, str(script), "validate-config", str(config), str(bad)],
                   outside, env)
    assert refused.returncode == 1, refused.stdout
    assert "burgers.pinn.steps" in refused.stderr, refused.stderr
