"""results/tables/ablations.{md,csv}: each ablation's headline metrics beside the paper run's."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from pinnpce import cli
from pinnpce.io import write_json
from pinnpce.reporting.ablation_table import headline_metrics, write_ablation_table

REPO = Path(__file__).resolve().parents[2]
PAPER_VALUES = REPO / "config" / "paper_values.yaml"


def test_headline_metrics_are_the_reported_numbers_without_scaling() -> None:
    headline = headline_metrics(PAPER_VALUES)
    assert "ns.smpc.tracking_error" in headline and "burgers.pce.mean_rel_l2_max" in headline
    assert not any(".scaling." in key for key in headline)
    assert all(text.strip() for text in headline.values()), "every metric says what it measures"


def test_rows_compare_each_run_with_the_paper(tmp_path: Path) -> None:
    paper = write_json(tmp_path / "paper.json", {"ns.smpc.tracking_error": 0.02,
                                                 "ns.mc.mean_rel": 0.0,
                                                 "burgers.scaling.P": 3, "ns.other.key": 1.0})
    run = write_json(tmp_path / "run.json", {"ns.smpc.tracking_error": 0.03,
                                             "ns.mc.mean_rel": 0.001})
    md, table = tmp_path / "ablations.md", tmp_path / "ablations.csv"
    rows = write_ablation_table(paper, {"rho": run}, PAPER_VALUES, md, table)
    by_metric = {row["metric"]: row for row in rows}
    assert set(by_metric) == {"ns.smpc.tracking_error", "ns.mc.mean_rel"}
    assert by_metric["ns.smpc.tracking_error"]["ratio"] == pytest.approx(1.5)
    assert by_metric["ns.mc.mean_rel"]["ratio"] is None  # paper value 0: no ratio
    written = list(csv.DictReader(table.open()))
    assert [r["metric"] for r in written] == [r["metric"] for r in rows]
    assert float(written[0]["ablation"]) in (0.03, 0.001) and written[0]["run"] == "rho"
    text = md.read_text()
    assert "## rho" in text and "ns.smpc.tracking_error" in text and "1.5" in text


def test_cli_names_a_missing_metrics_file(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    paper = write_json(tmp_path / "paper.json", {"ns.smpc.tracking_error": 0.02})
    code = cli.main(["ablations", "--paper", str(paper), "--run",
                     f"rho={tmp_path / 'missing.json'}", "--paper-values", str(PAPER_VALUES),
                     "--md", str(tmp_path / "a.md"), "--csv", str(tmp_path / "a.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 1 and err.startswith("pinnpce ablations:") and "missing.json" in err
    assert "\n" not in err and not (tmp_path / "a.md").exists()


def test_config_readme_says_what_each_compared_metric_measures() -> None:
    text = (REPO / "config" / "README.md").read_text()
    section = text.split("### ablations", 1)[1]
    listed = [line.split("`")[1] for line in section.splitlines() if line.startswith("| `")]
    assert listed == list(headline_metrics(PAPER_VALUES)), \
        "config/README.md (### ablations): the list of compared metrics is not the keys of " \
        "config/paper_values.yaml outside scaling, in order"
