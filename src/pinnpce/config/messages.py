"""One-line messages for schema violations: the key path, what was expected, what was given.

:func:`schema_problem` turns a jsonschema ``ValidationError`` into
``(key path, "burgers.pinn.epochs: expected integer >= 1, got 'many'")``; an unknown
key names the closest allowed one (``did you mean 'epochs'?``).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

__all__ = ["describe", "kind_name", "path_text", "schema_problem"]


def path_text(path: Iterable[Any]) -> str:
    """``("burgers", "smpc", "sensors", 0)`` -> ``"burgers.smpc.sensors[0]"``."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "(top level)"


def kind_name(value: Any) -> str:
    """The JSON type name of a Python value (``"integer"``, ``"array"``, ...)."""
    return {
        bool: "boolean", int: "integer", float: "number", str: "string", list: "array",
        dict: "object", type(None): "null",
    }.get(type(value), type(value).__name__)


def describe(schema: Mapping[str, Any]) -> str:
    """What a (sub)schema expects, in words: ``integer >= 1``, ``one of ['cpu', 'cuda']``."""
    parts: list[str] = []
    kind = schema.get("type")
    if isinstance(kind, list):
        parts.append(" or ".join(kind))
    elif kind == "array":
        items = schema.get("items", {})
        n_min, n_max = schema.get("minItems"), schema.get("maxItems")
        count = (f"{n_min} " if n_min is not None and n_min == n_max
                 else f"at least {n_min} " if n_min else "")
        item = describe(items) if isinstance(items, dict) and items else "item"
        parts.append(f"array of {count}{item}{'s' if item.isalpha() else ''}".replace(
            "array of 1 ", "array of one "))
    elif kind and "enum" not in schema:
        parts.append(kind)
    if "enum" in schema:
        parts.append(f"one of {schema['enum']}")
    if "const" in schema:
        parts.append(f"equal to {schema['const']!r}")
    for keyword, sign in (("minimum", ">="), ("exclusiveMinimum", ">"),
                          ("maximum", "<="), ("exclusiveMaximum", "<")):
        if keyword in schema:
            parts.append(f"{sign} {schema[keyword]}")
    if "pattern" in schema:
        parts.append(f"matching {schema['pattern']}")
    if "minLength" in schema:
        parts.append(f"of length >= {schema['minLength']}")
    return " ".join(parts) or "a valid value"


def schema_problem(error: Any, prefix: Sequence[str] = ()) -> tuple[str, str]:
    """(key path, one-line message) of a jsonschema ValidationError (paths after ``prefix``)."""
    path = [*prefix, *error.absolute_path]
    where = path_text(path)
    instance = error.instance
    if error.validator == "additionalProperties" and isinstance(instance, dict):
        allowed = list(error.schema.get("properties", {}))
        extra = [k for k in instance if k not in allowed]
        hints = []
        for key in extra:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hints.append(f"{path_text([*path, key])}: unknown key"
                         + (f" (did you mean {close[0]!r}?)" if close else "")
                         + f"; allowed: {', '.join(allowed) or 'none'}")
        return where, "; ".join(hints)
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        return where, f"{path_text([*path, missing])}: missing required key"
    if error.validator == "uniqueItems":
        return where, f"{where}: items must be unique, got {instance!r}"
    if error.validator in ("type", "enum", "const", "minimum", "maximum", "exclusiveMinimum",
                           "exclusiveMaximum", "pattern", "minItems", "maxItems", "minLength"):
        return where, f"{where}: expected {describe(error.schema)}, got {instance!r}"
    return where, f"{where}: {error.message}"
