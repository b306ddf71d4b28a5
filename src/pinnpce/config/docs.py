"""Documentation generated from the schemas and the stage registry (a test fails when stale).

* ``config/README.md``: the key reference, one table per section, from the schemas
  (:func:`config_reference_markdown`);
* ``docs/INTERFACES.md``: the stage tables (stage, rule, params keys, resources; every
  input and output with its file and producer), from :data:`STAGE_SPECS`
  (:func:`stage_tables_markdown`).

Each generated part sits between its BEGIN/END markers; :func:`update_generated_docs`
rewrites every part a file holds (``pinnpce docs --update config/README.md
docs/INTERFACES.md``; ``--check`` only reports).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from pinnpce.config.errors import ConfigError
from pinnpce.config.keys import GLOBAL_KEYS, SECTIONS
from pinnpce.config.messages import describe
from pinnpce.config.registry import STAGE_SPECS, StageSpec
from pinnpce.config.yaml_files import default_schema_path, load_yaml

__all__ = [
    "INTERFACES_BEGIN",
    "INTERFACES_END",
    "README_BEGIN",
    "README_END",
    "config_reference_markdown",
    "generated_blocks",
    "stage_tables_markdown",
    "update_config_readme",
    "update_generated_docs",
]

#: Markers around the generated key reference in config/README.md.
README_BEGIN = "<!-- BEGIN KEY REFERENCE (pinnpce config-docs --update config/README.md) -->"
README_END = "<!-- END KEY REFERENCE -->"


def _schema_rows(schema: Mapping[str, Any], prefix: str) -> list[tuple[str, str, str, str]]:
    """(key path, type, default, description) of every property, nested objects flattened."""
    rows = []
    named = dict(schema.get("properties") or {})
    for pattern, spec in (schema.get("patternProperties") or {}).items():
        if isinstance(spec, dict):  # a key pattern is listed under its title, e.g. <p>_range
            named[str(spec.get("title", pattern))] = spec
    for key, spec in named.items():
        if not isinstance(spec, dict) or "$ref" in spec:
            continue
        path = f"{prefix}.{key}" if prefix else key
        kind = spec.get("type")
        if kind is None and "anyOf" in spec:
            kind = " or ".join(describe(option) for option in spec["anyOf"])
        elif isinstance(kind, list):
            kind = " or ".join(kind)
        default = (json.dumps(spec["default"]) if "default" in spec
                   else "required" if key in (schema.get("required") or ()) else "case default")
        text = " ".join(str(spec.get("description", "")).split()).replace("|", "\\|")
        if "enum" in spec:
            text += f" One of {', '.join(map(str, spec['enum']))}."
        rows.append((path, str(kind or ""), default, text))
        if spec.get("type") == "object" and spec.get("properties"):
            rows += _schema_rows(spec, path)
    return rows


def _cell(default: str) -> str:
    return default if default in ("required", "case default") else f"`{default}`"


def config_reference_markdown(schema_path: str | Path | None = None) -> str:
    """The key reference of config/README.md, generated from the schemas (one table each)."""
    top = Path(schema_path or default_schema_path())
    lines = [README_BEGIN, "", "### Top-level keys", "",
             "| key | type | default | meaning |", "|---|---|---|---|"]
    lines += [f"| `{k}` | {t} | {_cell(d)} | {x} |"
              for k, t, d, x in _schema_rows(load_yaml(top), "")]
    for name in SECTIONS:
        file = top.parent / "sections" / f"{name}.schema.yaml"
        if not file.is_file():
            lines += ["", f"### `<case>.{name}`", "", "(no schema yet)"]
            continue
        schema = load_yaml(file)
        head = [line.lstrip("# ").strip() for line in file.read_text().splitlines()
                if line.startswith("#")]
        lines += ["", f"### `<case>.{name}`", ""]
        if head:
            lines += [" ".join(head), ""]
        lines += ["| key | type | default | meaning |", "|---|---|---|---|"]
        lines += [f"| `{name}.{k}` | {t} | {_cell(d)} | {x} |"
                  for k, t, d, x in _schema_rows(schema, "")]
    return "\n".join([*lines, "", README_END])


#: Markers around the generated stage tables in docs/INTERFACES.md.
INTERFACES_BEGIN = "<!-- BEGIN STAGE TABLES (pinnpce docs --update docs/INTERFACES.md) -->"
INTERFACES_END = "<!-- END STAGE TABLES -->"


def _code(names: Any) -> str:
    return ", ".join(f"`{n}`" for n in names) or "–"


def _expected(spec: StageSpec) -> str:
    costs = spec.expected_seconds
    named = [f"{case} {seconds:g}" for case, seconds in costs.items() if case != "*"]
    if "*" in costs:
        named.append(f"{'other' if named else 'each'} {costs['*']:g}")
    return ", ".join(named) or "–"


def _stage_row(spec: StageSpec) -> str:
    params = (_code(spec.reads) if spec.per_case else f"`{spec.params_note}`")
    res = spec.resources
    threads = f"{res.threads} (processes)" if res.processes else str(res.threads)
    return (f"| `{spec.name}` | `{spec.rule}` | {spec.summary} | {params} | {threads} | "
            f"{res.mem_mb} | {res.runtime} | {_expected(spec)} |")


def _file(spec: StageSpec, name: str) -> str:
    base = f"results/<case>/{spec.folder}" if spec.per_case else f"results/{spec.folder}"
    return f"`{base}/{spec.output_files[name]}`"


def _path_rows(spec: StageSpec) -> list[str]:
    readers = {}
    for other in STAGE_SPECS.values():
        for name, up in other.inputs.items():
            if up.stage == spec.name:
                readers.setdefault(up.output, []).append(f"{other.name} (`{name}`)")
        for extra in other.conditional:
            if extra.source.stage == spec.name:
                readers.setdefault(extra.source.output, []).append(
                    f"{other.name} (`{extra.name}`, when `{extra.when}`)")
    rows = []
    for name, up in spec.inputs.items():
        rows.append(f"| `{spec.name}` | input | `{name}` | "
                    f"{_file(STAGE_SPECS[up.stage], up.output)} | from {up.stage} |")
    for extra in spec.conditional:
        rows.append(f"| `{spec.name}` | input (when `{extra.when}`) | `{extra.name}` | "
                    f"{_file(STAGE_SPECS[extra.source.stage], extra.source.output)} | "
                    f"from {extra.source.stage} |")
    if spec.inputs_note:
        rows.append(f"| `{spec.name}` | inputs | – | {spec.inputs_note} | – |")
    for name in spec.output_files:
        users = list(readers.get(name, []))
        if spec.per_case:  # metrics are merged by tables; artifacts may be drawn by figures
            users.append("tables" if name == "metrics" else "figures")
        users = ", ".join(users) or "–"
        rows.append(f"| `{spec.name}` | output | `{name}` | {_file(spec, name)} | "
                    f"read by {users} |")
    return rows


def stage_tables_markdown() -> str:
    """The stage tables of docs/INTERFACES.md, generated from the stage registry."""
    lines = [INTERFACES_BEGIN, "",
             "Stages (`pinnpce.config.STAGE_SPECS`; params: the case sub-sections and global "
             f"keys ({', '.join(k for k in GLOBAL_KEYS if k not in ('cases', 'run'))}) of "
             "`stage_params`; resources of one job: threads (\"processes\": worker "
             "processes of one thread each), mem_mb, runtime in minutes; "
             "expected s: the seconds one job took in a measured paper run, per case, from "
             "which `pinnpce.config.stage_priority` orders the scheduler, longest chain "
             "first):", "",
             "| stage | rule | what it does | params keys | threads | mem_mb | runtime | "
             "expected s |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [_stage_row(spec) for spec in STAGE_SPECS.values()]
    lines += ["", "Inputs and outputs (`--input name=path`, `--output name=path`; "
              "`pinnpce.config.artifact_paths` gives the paths, `check_stage_paths` refuses "
              "other names):", "",
              "| stage | kind | name | file | from / read by |", "|---|---|---|---|---|"]
    for spec in STAGE_SPECS.values():
        lines += _path_rows(spec)
    limited = [spec for spec in STAGE_SPECS.values() if spec.applies_to is not None]
    if limited:
        lines += ["", "Stages that run only for some cases (`applies_to`; "
                  "`pinnpce.config.applicable_stages`: any other case gets no job of the "
                  "stage, no figure drawing it, no metrics input of the tables):", ""]
        lines += [f"* `{spec.name}`: {spec.applies_to.when}" for spec in limited]
    return "\n".join([*lines, "", INTERFACES_END])


def generated_blocks() -> dict[tuple[str, str], Callable[[], str]]:
    """(BEGIN marker, END marker) -> the function that generates that part."""
    return {(README_BEGIN, README_END): config_reference_markdown,
            (INTERFACES_BEGIN, INTERFACES_END): stage_tables_markdown}


def _replace_block(text: str, begin: str, end: str, new: str) -> str:
    head, rest = text.split(begin, 1)
    return head + new + rest.split(end, 1)[1]


def update_generated_docs(path: str | Path, *, check: bool = False) -> bool:
    """Regenerate every generated part of ``path``; True if it changed (or, with ``check``,
    would change: the file is then left alone).

    Raises:
        ConfigError: the file holds no BEGIN/END marker pair of :func:`generated_blocks`.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError([f"cannot read {path}: {err.strerror}"]) from None
    new = text
    found = False
    for (begin, end), generate in generated_blocks().items():
        if begin in new and end in new:
            found = True
            new = _replace_block(new, begin, end, generate())
    if not found:
        markers = "; ".join(f"{b!r} ... {e!r}" for b, e in generated_blocks())
        raise ConfigError([f"{path}: no generated part (markers: {markers})"])
    if new != text and not check:
        path.write_text(new)
    return new != text


def update_config_readme(readme: str | Path, schema_path: str | Path | None = None) -> bool:
    """Rewrite the generated key reference of ``readme`` in place; True if it changed."""
    path = Path(readme)
    text = path.read_text()
    if README_BEGIN not in text or README_END not in text:
        raise ConfigError([f"{path}: no {README_BEGIN!r} ... {README_END!r} markers"])
    new = _replace_block(text, README_BEGIN, README_END, config_reference_markdown(schema_path))
    if new != text:
        path.write_text(new)
    return new != text
