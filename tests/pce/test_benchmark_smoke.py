"""benchmarks/pce_bench.py runs (at toy sizes) and reports every timing it promises."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "pce_bench.py"


def test_benchmark_runs_at_toy_size(tmp_path, capsys) -> None:
    spec = importlib.util.spec_from_file_location("pce_bench", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "pce.json"
    assert module.main(["--points", "2000", "--cov-points", "40", "--repeats", "1",
                        "--json", str(out)]) == 0
    results = json.loads(out.read_text())
    for key in ("project_seconds", "cov_trace_seconds", "mean_std_seconds", "cov_full_seconds"):
        assert 0 < results[key] < 5, key
    assert results["n_points"] == 2000 and results["cov_points"] == 40
    printed = capsys.readouterr().out
    assert "project   F=    2,000" in printed and "cov (full) F=      40" in printed
