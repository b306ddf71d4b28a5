"""Seams between modules: no private name is used across modules; the case registry is the
discovery alone.

* An AST scan of every module of ``src/pinnpce`` fails on ``from pinnpce.X import _name``
  (or its relative form) and on ``module._name`` where ``module`` is a pinnpce module
  bound by an import (``import pinnpce.X as m``, ``from pinnpce import X``,
  ``pinnpce.X._name``): a name with a leading underscore is its module's own. A planted
  violation in a temporary package shows the scan is not blind.
* ``pinnpce.pdes`` imports no case module by hand; every discovered case's dataclass is
  importable from it under its class name (``from pinnpce.pdes import Burgers``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pinnpce.pdes as pdes

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "pinnpce"


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _module_name(path: Path, package: Path) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute module of ``from <node.module> import ...`` in ``module``."""
    if not node.level:
        return node.module or ""
    parts = module.split(".")
    anchor = parts if is_package else parts[:-1]
    anchor = anchor[: len(anchor) - (node.level - 1)]
    return ".".join([*anchor, *([node.module] if node.module else [])])


def _dotted(node: ast.expr) -> list[str] | None:
    """``a.b.c`` as ``["a", "b", "c"]``; None for anything but names and attributes."""
    names: list[str] = []
    while isinstance(node, ast.Attribute):
        names.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return [node.id, *reversed(names)]


def private_uses(package: Path = PACKAGE) -> list[str]:
    """``"<file>:<line>: <what>"`` for every private name a module takes from another."""
    found = []
    root = package.name
    files = sorted(package.rglob("*.py"))
    modules = {_module_name(path, package) for path in files}  # pinnpce, pinnpce.a, ...
    for path in files:
        module = _module_name(path, package)
        is_package = path.name == "__init__.py"
        tree = ast.parse(path.read_text(), filename=str(path))
        where = path.relative_to(package.parent).as_posix()
        bound: dict[str, str] = {}  # local name -> the pinnpce module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name == root or alias.name.startswith(root + "."):
                        if alias.asname:
                            bound[alias.asname] = alias.name
                        else:
                            bound[alias.name.split(".")[0]] = root
            elif isinstance(node, ast.ImportFrom):
                source = _absolute(node, module, is_package)
                if not (source == root or source.startswith(root + ".")):
                    continue
                for alias in node.names:
                    if _private(alias.name) and source != module:
                        found.append(f"{where}:{node.lineno}: from {source} import "
                                     f"{alias.name}")
                    if f"{source}.{alias.name}" in modules:
                        bound[alias.asname or alias.name] = f"{source}.{alias.name}"
        for node in ast.walk(tree):
            if not isinstance(node, ast.Attribute) or not _private(node.attr):
                continue
            chain = _dotted(node.value)
            if not chain or chain[0] not in bound:
                continue
            target = ".".join([bound[chain[0]], *chain[1:]])
            if target != module and target in modules:
                found.append(f"{where}:{node.lineno}: {'.'.join(chain)}.{node.attr} "
                             f"({target}.{node.attr})")
    return found


def test_no_private_name_is_used_across_modules() -> None:
    found = private_uses()
    assert not found, "private names used outside their module (make them public, or " \
        "move them to a module both import): " + "; ".join(found)


def test_the_scan_finds_planted_private_uses(tmp_path: Path) -> None:
    package = tmp_path / "pinnpce"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "__init__.py").write_text("")
    (package / "sub" / "owner.py").write_text(
        "def _helper():\n    return 1\n\n\nclass Thing:\n    def _own(self):\n"
        "        return _helper() + self._own_value\n")
    (package / "sub" / "by_name.py").write_text("from pinnpce.sub.owner import _helper\n")
    (package / "sub" / "relative.py").write_text("from .owner import Thing, _helper\n")
    (package / "by_alias.py").write_text(
        "import pinnpce.sub.owner as owner\n\nVALUE = owner._helper()\n")
    (package / "by_module.py").write_text(
        "from pinnpce.sub import owner\n\nVALUE = owner._helper\n")
    (package / "dotted.py").write_text(
        "import pinnpce.sub.owner\n\nVALUE = pinnpce.sub.owner._helper\n")
    (package / "allowed.py").write_text(
        "import pinnpce\nfrom pinnpce.sub.owner import Thing\n\n"
        "VERSION = pinnpce.__name__\nPRIVATE_OF_OBJECT = Thing()._own\n")
    found = private_uses(package)
    assert sorted(line.split(":")[0] for line in found) == [
        "pinnpce/by_alias.py", "pinnpce/by_module.py", "pinnpce/dotted.py",
        "pinnpce/sub/by_name.py", "pinnpce/sub/relative.py"], found


def test_pdes_discovers_its_cases_and_imports_none_by_hand() -> None:
    tree = ast.parse((PACKAGE / "pdes" / "__init__.py").read_text())
    case_modules = {cls.__module__ for cls in pdes.CASES.values()}
    assert case_modules, pdes.CASES
    by_hand = [node.lineno for node in ast.walk(tree)
               if isinstance(node, ast.ImportFrom | ast.Import) and any(
                   name in case_modules for name in (
                       [node.module or ""] if isinstance(node, ast.ImportFrom)
                       else [alias.name for alias in node.names]))]
    assert not by_hand, f"pinnpce/pdes/__init__.py imports a case module by hand: {by_hand}"
    from pinnpce.pdes import Burgers, KdV, TaylorGreen  # the names the package exported

    assert (Burgers.name, KdV.name, TaylorGreen.name) == ("burgers", "kdv", "ns")
    for name, cls in pdes.CASES.items():
        assert getattr(pdes, cls.__name__) is cls, name
        assert cls.__name__ in pdes.__all__, name
