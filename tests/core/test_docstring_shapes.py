"""Every public function that takes or returns arrays states their shapes in its docstring.

The public API: the names in each ``pinnpce`` module's ``__all__`` (every public name
where a module has none), and the public methods (and ``__init__``) of its public
classes. An *array* argument or return is one annotated with ``np.ndarray``,
``torch.Tensor``, ``ArrayLike`` or ``NDArray`` (alone or inside a union, a sequence, a
mapping...). The rule (STYLE: shapes in docstrings, as PyApprox and jaxpi write them):

- each array argument ``a`` is named in the docstring (of the function; for
  ``__init__`` also of its class) on a line that states a shape, a parenthesised
  tuple such as ``(N_s, n)``, ``(n,)``, ``(*field)`` or ``()``;
- an array return is described on a line that states a shape: the ``Returns:``
  section, or the summary line (``… -> (K, n)``).

The check reads the source (``ast``), so it covers functions never called in a test.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "pinnpce"

ARRAY = re.compile(r"\b(ndarray|Tensor|ArrayLike|NDArray)\b")
#: A shape: ( … , … ), (n,), (*field), () — a parenthesised tuple or a starred field; an
#: entry may hold one level of parentheses, as in (S, N, n_outputs·(P+1)). A parenthesis
#: right after a name is a call or an argument list, u(x, t) or C(k, i), not a shape.
_ENTRY = r"(?:[^()\n]|\([^()\n]*\))"
SHAPE = re.compile(rf"(?<!\w)\((?:{_ENTRY}*,{_ENTRY}*|\s*|{_ENTRY}*\*{_ENTRY}*)\)")


def _exports(tree: ast.Module) -> set[str] | None:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            try:
                return set(ast.literal_eval(node.value))
            except ValueError:
                return None
    return None


def _public_functions(tree: ast.Module) -> Iterator[tuple[str, ast.FunctionDef, str]]:
    """(qualified name, function node, extra docstring text: the class's for __init__)."""
    exported = _exports(tree)

    def public(name: str) -> bool:
        return not name.startswith("_") and (exported is None or name in exported)

    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and public(node.name):
            yield node.name, node, ""
        elif isinstance(node, ast.ClassDef) and public(node.name):
            class_doc = ast.get_docstring(node) or ""
            for member in node.body:
                if not isinstance(member, ast.FunctionDef):
                    continue
                if member.name == "__init__" or not member.name.startswith("_"):
                    extra = class_doc if member.name == "__init__" else ""
                    yield f"{node.name}.{member.name}", member, extra


def _array_arguments(fn: ast.FunctionDef) -> list[str]:
    arguments = fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs
    return [a.arg for a in arguments
            if a.annotation is not None and ARRAY.search(ast.unparse(a.annotation))]


def _states_shape(doc: str, name: str) -> bool:
    word = re.compile(rf"(?<![\w.]){re.escape(name)}(?!\w)")
    return any(word.search(line) and SHAPE.search(line) for line in doc.splitlines())


def _return_shape(doc: str) -> bool:
    lines = doc.splitlines()
    if lines and SHAPE.search(lines[0]):
        return True
    if "Returns:" in doc:
        section = doc.split("Returns:", 1)[1].split("\n\n", 1)[0]
        return bool(SHAPE.search(section))
    return any(("return" in line.lower() or "->" in line) and SHAPE.search(line)
               for line in lines)


def missing_shapes(package: Path = PACKAGE) -> list[str]:
    """``path:line name: what is missing`` for every public array function lacking shapes."""
    problems = []
    for path in sorted(package.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for name, fn, extra in _public_functions(tree):
            decorators = {ast.unparse(d) for d in fn.decorator_list}
            if decorators & {"property", "cached_property", "functools.cached_property",
                             "overload", "typing.overload"}:
                continue
            doc = (ast.get_docstring(fn) or "") + "\n" + extra
            where = f"{path.relative_to(package.parent)}:{fn.lineno} {name}"
            absent = [a for a in _array_arguments(fn) if not _states_shape(doc, a)]
            if absent:
                problems.append(f"{where}: no shape for {', '.join(absent)}")
            returns = fn.returns is not None and ARRAY.search(ast.unparse(fn.returns))
            if returns and not _return_shape(doc):
                problems.append(f"{where}: no shape for the returned array")
    return problems


def test_the_shape_rule_reads_what_it_should() -> None:
    good = ('def f(values: np.ndarray, w: np.ndarray) -> np.ndarray:\n'
            '    """Weighted sum -> (*field).\n\n    Args:\n        values: (N_s, *field).\n'
            '        w: (N_s,) the weights.\n    """\n')
    bad = ('def f(values: np.ndarray) -> np.ndarray:\n'
           '    """Weighted sum of values.\n\n    Args:\n        values: the node values.\n'
           '    """\n')
    fn_good = next(_public_functions(ast.parse(good)))[1]
    fn_bad = next(_public_functions(ast.parse(bad)))[1]
    doc_good, doc_bad = ast.get_docstring(fn_good) or "", ast.get_docstring(fn_bad) or ""
    assert all(_states_shape(doc_good, a) for a in _array_arguments(fn_good))
    assert _return_shape(doc_good)
    assert not _states_shape(doc_bad, "values") and not _return_shape(doc_bad)
    assert _states_shape("stream: (S, N, n_outputs·(P+1)) coefficients.", "stream")
    assert not _states_shape("stream: the jet (see f(x)).", "stream")
    assert not _states_shape("u: the field u(x, t) on the grid.", "u")
    assert not _return_shape("Eq. burgers_analytical: u_an(x, t; ν), broadcast.")


def test_every_public_array_function_states_its_shapes() -> None:
    problems = missing_shapes()
    assert not problems, (f"{len(problems)} public functions without shapes in their "
                          "docstrings:\n" + "\n".join(problems))
