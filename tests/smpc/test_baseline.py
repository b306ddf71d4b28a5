"""Monte Carlo SMPC baseline: same problem, comparable optimum, timings and stage output."""

from __future__ import annotations

import numpy as np
import pytest
from paper_sections import paper_baseline, paper_params, paper_smpc

from pinnpce.io import read_artifact, write_artifact
from pinnpce.pdes import get_case
from pinnpce.smpc.experiments.baseline import run_baseline
from pinnpce.stages import baseline as baseline_stage


@pytest.mark.parametrize("qp_solver", ["CLARABEL", "dense"])
def test_ns_mc_qp_matches_pce_qp(ns_fields: dict, qp_solver: str) -> None:
    """Both QP solvers: the 400-sample MC problem and the PCE one give nearly the same move,
    and the timed updates reuse the problem prepared before them."""
    result = run_baseline(get_case("ns"), ns_fields, paper_smpc("ns", {"qp_solver": qp_solver}),
                          paper_baseline("ns", {"mc_samples": 400, "timed_updates": 2,
                                                "sample_counts": [], "variants": ["a", "b", "c"]}),
                          seed=0)
    assert result.timed_rebuilds == {"a": 0, "b": 0}
    assert set(result.variant_ms) == {"a", "b"}
    assert not result.extrapolated["a"]
    # 400 MC samples vs 5 Gauss nodes of the same exact amplitudes: first moves agree
    assert result.agreement["first_move_max_abs_diff_a"] < 2e-3
    m = result.metrics()
    assert m["ns.smpc.speedup_online"] == pytest.approx(
        m["ns.mc_smpc.solve_ms_median_a"] / m["ns.mc_smpc.pce_solve_ms_median"])
    assert "c" in result.how and "not applicable" in result.how["c"]


def test_burgers_variants_and_stage(burgers_fields: dict, tmp_path) -> None:
    fields = tmp_path / "fields.h5"
    write_artifact(fields, "pce_fields", burgers_fields, attrs={"case": "burgers"})
    outputs = {"baseline": tmp_path / "mc_smpc.h5", "metrics": tmp_path / "metrics.json"}
    params = paper_params("burgers", "baseline", smpc={"horizon": 40},
                          baseline={"mc_samples": 300, "timed_updates": 2, "chunk": 150,
                           "sample_counts": []})
    metrics = baseline_stage.run("burgers", params, {"fields": fields}, outputs)
    for v in "abc":
        assert metrics[f"burgers.mc_smpc.solve_ms_median_{v}"] > 0
    assert metrics["burgers.mc_smpc.extrapolated_a"] == 1.0
    assert metrics["burgers.mc_smpc.extrapolated_c"] == 0.0
    # (c) solves the PCE-SMPC problem with MC instead of PCE mean fields: nearly the same move
    assert metrics["burgers.mc_smpc.first_move_max_abs_diff_c"] < 0.05
    art = read_artifact(outputs["baseline"], "mc_smpc", ("n_samples", "solve_ms_median"))
    assert art["n_samples"][0] == 300
    assert "extrapolated" in art.attrs["how_a"]
    assert np.isfinite(art.attrs["speedup_b"])
