"""Property tests of the stage command line: ``pinnpce run <stage> --case ... --params ...``.

The entry point (:func:`pinnpce.cli.main`) is called in-process with argument lists that
mix valid parts (a stage, a case, a JSON params object, the spec's input/output names)
with junk: unknown stages and cases, malformed JSON, JSON that is not an object, params of
the wrong types, unknown or repeated ``--input``/``--output`` names, bad ``--threads``.
Each call must end in one of two ways:

* argparse refuses the command line: ``SystemExit(2)`` with a usage line;
* :func:`main` returns an exit status: 0 only when the stage ran and wrote its outputs;
  otherwise one line on stderr, ``pinnpce <stage>[ <case>]: <message>``, and the
  exception behind it (its traceback is in the ``--log`` file) is one of the package's
  own error types (a class defined in ``pinnpce``), never a raw ``TypeError``/
  ``KeyError``/numpy error from deep inside a stage.

The stages that read no inputs (``reference``) are also run for real on a small grid with
one params key replaced by junk. Derandomized: the same examples on every run.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import tempfile
from pathlib import Path

import pytest
from hypothesis import Phase, event, given, settings
from hypothesis import strategies as st

from pinnpce.cli import main
from pinnpce.config.registry import STAGE_SPECS

PHASES = (Phase.explicit, Phase.generate)
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                    phases=PHASES)
FEW = settings(max_examples=20, deadline=None, derandomize=True, database=None, phases=PHASES)

STAGES = sorted(STAGE_SPECS)
CASES = ["burgers", "kdv", "ns"]
#: The last line of a traceback: ``pinnpce.x.SomeError: message`` or ``SomeError: message``.
_EXCEPTION_LINE = re.compile(r"^(?P<type>[A-Za-z_][\w.]*(Error|Exception|Exit|Failed)\w*)"
                             r"(: .*)?$")

JSON_JUNK = st.sampled_from([
    "{", "[1, 2]", "null", '"text"', "{'a': 1}", "NaN", "{\"pde\": }", "", "1e999", "{}}",
])


def _json_value(depth: int = 2):
    scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                        st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=4))
    if depth == 0:
        return scalars
    return st.one_of(scalars, st.lists(_json_value(depth - 1), max_size=3),
                     st.dictionaries(st.text(max_size=6), _json_value(depth - 1), max_size=3))


def _params(draw) -> str:
    """A params text: malformed JSON, JSON that is not an object, or an object whose keys
    are the stage sections (or near misses) with values of any JSON type."""
    kind = draw(st.sampled_from(["junk", *["object"] * 7]))
    if kind == "junk":
        return draw(JSON_JUNK)
    keys = st.sampled_from(["pde", "grid", "quadrature", "reference", "pinn", "pce", "seed",
                            "device", "smpc", "validate", "figure", "cases", "pdee"])
    return json.dumps(draw(st.dictionaries(keys, _json_value(), max_size=4)))


def _paths(draw, option: str, names: list[str], folder: Path) -> list[str]:
    """``--input``/``--output`` items: some of the spec's names (never all outputs, so no
    stage runs here), near misses, repeats and items without ``=``."""
    chosen = draw(st.lists(st.sampled_from([*names, "modle", "x"] or ["x"]), max_size=3))
    items = [f"{name}={folder / name}.h5" for name in chosen]
    if draw(st.integers(0, 9)) == 0:
        items.append(draw(st.sampled_from(["nopath", "=", "a=", "=b"])))
    return [part for item in items for part in (option, item)]


def run_cli(argv: list[str], folder: Path) -> tuple[int, str]:
    """``main(argv)``'s exit status and stderr; the process environment is restored (a
    stage run sets the thread variables)."""
    environ = dict(os.environ)
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            try:
                status = main([*argv, "--log", str(folder / "job.log")])
            except SystemExit as exc:  # argparse: usage error
                status = -int(exc.code or 0)
    finally:
        os.environ.clear()
        os.environ.update(environ)
    return status, stderr.getvalue()


def check_outcome(status: int, stderr: str, folder: Path, stage: str) -> None:
    """argparse's usage error, success, or one line naming the stage and a pinnpce error."""
    if status < 0:  # argparse refused the command line
        assert status == -2 and "usage:" in stderr, stderr
        event("argparse")
        return
    if status == 0:
        event("ran")
        return
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines and lines[-1].startswith(f"pinnpce {stage}"), stderr
    assert "Traceback" not in stderr, stderr
    log = (folder / "job.log").read_text().splitlines()
    raised = [m["type"] for line in log if (m := _EXCEPTION_LINE.match(line))]
    assert raised, log[-5:]
    assert raised[-1].startswith("pinnpce.") or raised[-1] == "FileNotFoundError", (
        f"raw exception {raised[-1]} behind {lines[-1]!r}")
    event(f"refused: {raised[-1].rsplit('.', 1)[-1]}")


@SETTINGS
@given(st.data())
def test_run_command_refuses_bad_arguments_with_a_library_error(data) -> None:
    stage = data.draw(st.sampled_from([*STAGES, *STAGES, "trian", "", "run"]))
    spec = STAGE_SPECS.get(stage)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        argv = ["run", stage]
        if data.draw(st.integers(0, 4)):
            argv += ["--case", data.draw(st.sampled_from([*CASES, "burger", ""]))]
        if data.draw(st.integers(0, 7)):
            argv += ["--params", _params(data.draw)]
        outputs = list(spec.output_files) if spec else []
        argv += _paths(data.draw, "--input", list(spec.input_names) if spec else [], folder)
        argv += _paths(data.draw, "--output", outputs[:-1], folder)
        if data.draw(st.integers(0, 4)) == 0:
            argv += ["--threads", data.draw(st.sampled_from(["0", "-2", "two", "1"]))]
        status, stderr = run_cli(argv, folder)
        assert status != 0, stderr  # never all outputs: no stage can have run
        check_outcome(status, stderr, folder, stage)


#: A small valid reference job (closed form, 3 nodes, 8 x 3 grid).
REFERENCE_PARAMS = {"pde": {}, "quadrature": {"family": "legendre", "n_nodes": 3},
                    "grid": {"nx": 8, "nt": 3}, "reference": {"method": "closed_form"}}


@FEW
@given(st.data())
def test_reference_stage_refuses_junk_params_or_runs(data) -> None:
    params = json.loads(json.dumps(REFERENCE_PARAMS))
    section = data.draw(st.sampled_from(sorted(params)))
    key = data.draw(st.sampled_from([*params[section], "junk_key"] or ["junk_key"]))
    junk = data.draw(_json_value(1))
    if data.draw(st.booleans()):
        params[section] = {**params[section], key: junk}
    else:
        params[section] = junk
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        argv = ["run", "reference", "--case", "burgers", "--params", json.dumps(params),
                "--output", f"fields={folder / 'reference.h5'}",
                "--output", f"metrics={folder / 'metrics.json'}"]
        status, stderr = run_cli(argv, folder)
        check_outcome(status, stderr, folder, "reference")
        if status == 0:
            assert (folder / "reference.h5").is_file() and (folder / "metrics.json").is_file()


def test_the_valid_reference_job_runs() -> None:
    """The base of the junk variations above is itself a valid job (so they test junk)."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        status, stderr = run_cli(
            ["run", "reference", "--case", "burgers", "--params", json.dumps(REFERENCE_PARAMS),
             "--output", f"fields={folder / 'reference.h5'}",
             "--output", f"metrics={folder / 'metrics.json'}"], folder)
        assert status == 0, stderr


@pytest.mark.parametrize("text", ["{", "[1, 2]", "null"])
def test_malformed_params_are_one_usage_line(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        status, stderr = run_cli(["run", "train", "--case", "burgers", "--params", text],
                                 Path(tmp))
    assert status == 2 and stderr.strip().count("\n") == 0
    assert stderr.startswith("pinnpce train burgers: --params"), stderr
