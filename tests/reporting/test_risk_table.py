"""``risk_calibration.md``: one row per (case, δ) of the δ-sweep metrics."""

from __future__ import annotations

from pinnpce.reporting.risk_table import RISK_COLUMNS, risk_rows, write_risk_table


def _sweep(case: str, group: str, delta_tag: str, rate: float) -> dict[str, float]:
    out = {f"{case}.{group}.{prefix}_{delta_tag}": 0.5 for _, prefix in RISK_COLUMNS}
    out[f"{case}.{group}.violation_rate_{delta_tag}"] = rate
    return out


def test_rows_per_case_and_delta_in_order() -> None:
    values = {**_sweep("kdv", "smpc_learning", "d0p2", 0.125),
              **_sweep("kdv", "smpc_learning", "d0p05", 0.0),
              **_sweep("ns", "smpc", "d0p1", 0.0625),
              "burgers.smpc.violation_rate": 0.3,          # not a sweep key
              **_sweep("other", "smpc", "d0p1", 1.0)}       # not a listed case
    values["kdv.smpc_learning.tracking_error_d0p2"] = None
    rows = risk_rows(values, ["ns", "kdv", "burgers"])
    assert [r[:2] for r in rows] == [["ns", "0.1"], ["kdv", "0.05"], ["kdv", "0.2"]]
    rate_col = 2 + [p for _, p in RISK_COLUMNS].index("violation_rate")
    assert rows[0][rate_col] == "0.0625" and rows[1][rate_col] == "0"
    tracking_col = 2 + [p for _, p in RISK_COLUMNS].index("tracking_error")
    assert rows[2][tracking_col] == "—"


def test_table_is_written_with_a_header(tmp_path) -> None:
    path = write_risk_table(tmp_path / "risk.md", _sweep("ns", "smpc", "d0p1", 0.0), ["ns"])
    text = path.read_text()
    assert "| case | delta | delta_xi |" in text and "| ns | 0.1 |" in text
    empty = write_risk_table(tmp_path / "none.md", {}, ["ns"]).read_text()
    assert "No case has a delta sweep" in empty
