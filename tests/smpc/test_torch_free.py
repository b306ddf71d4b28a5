"""`pinnpce run smpc` with a torch-free one-step map never imports torch.

Only the ``discretized`` map (:class:`pinnpce.smpc.SpectralStepMap`, a torch float64
graph) needs torch; it is imported where that map is built. Each check runs in a fresh
interpreter, so a module another test imported cannot hide an import.
"""

from __future__ import annotations

import json
import subprocess
import sys

from paper_sections import paper_params

from pinnpce.io import write_artifact


def _fresh_python(code: str) -> dict:
    """Run ``code`` in a new interpreter; it prints one JSON line, which is returned."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_importing_the_smpc_package_and_its_stages_leaves_torch_out() -> None:
    out = _fresh_python(
        "import json, sys\n"
        "import pinnpce.smpc, pinnpce.stages.smpc, pinnpce.stages.baseline, pinnpce.cli\n"
        "from pinnpce.smpc import build_setup, run_experiment, GradientController\n"
        "print(json.dumps({'torch': 'torch' in sys.modules}))\n")
    assert out == {"torch": False}


def test_smpc_run_with_the_amplitude_map_leaves_torch_out(ns_fields: dict, tmp_path) -> None:
    """The whole stage through the CLI (Taylor–Green: amplitude map, amplitude plant)."""
    fields, reference = tmp_path / "fields.h5", tmp_path / "reference.h5"
    write_artifact(fields, "pce_fields", ns_fields, attrs={"case": "ns"})
    write_artifact(reference, "reference_fields", ns_fields, attrs={"case": "ns"})
    params = paper_params("ns", "smpc", smpc={"n_true": 4, "open_loop": False,
                                              "chance": {"delta_sweep": []}})
    argv = ["run", "smpc", "--case", "ns", "--params", json.dumps(params),
            "--input", f"fields={fields}", "--input", f"reference={reference}",
            "--output", f"closed_loop={tmp_path / 'closed_loop.h5'}",
            "--output", f"metrics={tmp_path / 'metrics.json'}"]
    out = _fresh_python(
        "import json, sys\n"
        "from pinnpce.cli import main\n"
        f"rc = main({argv!r})\n"
        "print(json.dumps({'rc': rc, 'torch': 'torch' in sys.modules}))\n")
    assert out == {"rc": 0, "torch": False}
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["ns.smpc.n_updates"] == 50 and "ns.smpc.violation_rate" in metrics


def test_the_discretized_map_is_where_torch_comes_in() -> None:
    """The check above can fail: building the discretized map does import torch."""
    out = _fresh_python(
        "import json, sys\n"
        "import pinnpce.smpc\n"
        "pinnpce.smpc.SpectralStepMap\n"
        "print(json.dumps({'torch': 'torch' in sys.modules}))\n")
    assert out == {"torch": True}
