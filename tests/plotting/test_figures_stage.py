"""Every figure of pinnpce.stages.figures.FIGURES through the stage, on synthetic artifacts."""

from __future__ import annotations

import io
import logging
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from pinnpce.config import CASE_STAGES, artifact_paths, load_config, stage_params
from pinnpce.io import ArtifactError, write_artifact
from pinnpce.pdes import CASES
from pinnpce.stages import figures as figures_stage

REPO = Path(__file__).resolve().parents[2]

PAPER_LABELS = (
    "fig:Burgers_analysis", "fig:pce_decay", "fig:Burgers_control", "fig:kdv_analysis",
    "fig:kdv_control", "fig:NS_forward_mean", "fig:NS_forward_std", "fig:NS_pce_validation",
    "fig:NS_control_performance", "fig:NS_controlled_mean", "fig:NS_tracking_error_fields",
)
EXTRA_PREFIXES = ("fig_violation_rates_", "fig_time_to_accuracy_", "fig_speedup_vs_samples_",
                  "fig_error_budget_", "fig_learning_", "fig_actuator_sweep_", "fig_forward_",
                  "fig_controlled_", "fig_sobol_")


def test_registry_names_every_paper_figure_and_the_extras() -> None:
    names = set(figures_stage.FIGURES)
    for label in PAPER_LABELS:
        assert label.replace(":", "_") in names
    for prefix in EXTRA_PREFIXES:
        # distributed actuation needs actuator shapes (not NS)
        for case in CASES:
            if prefix != "fig_actuator_sweep_" or _has_actuator_shapes(case):
                assert f"{prefix}{case}" in names
    assert "fig_actuator_sweep_ns" not in names
    for name, needs in figures_stage.FIGURES.items():
        assert needs, name
        for case, stage in needs:
            assert case in CASES and stage in CASE_STAGES, (name, case, stage)


def _has_actuator_shapes(case: str) -> bool:
    return callable(getattr(CASES[case], "actuator_shapes", None))


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_case_gets_its_forward_and_controlled_figures(case: str) -> None:
    """A registered case (a module of pinnpce/pdes or of a package named in
    PINNPCE_CASE_PACKAGES) gets a picture of its own solution and of its closed loop."""
    assert figures_stage.FIGURES[f"fig_forward_{case}"] == [(case, "project"),
                                                            (case, "reference")]
    assert figures_stage.FIGURES[f"fig_controlled_{case}"] == [(case, "smpc")]
    for prefix in EXTRA_PREFIXES:
        name = f"{prefix}{case}"
        assert (name in figures_stage.FIGURE_SPECS) == (
            prefix != "fig_actuator_sweep_" or _has_actuator_shapes(case)), name
        if name in figures_stage.FIGURE_SPECS:
            assert f"case {case}" in _caption(name), name


def _caption(name: str) -> str:
    """A per-case figure's generated caption, else the paper figure's hand-written file."""
    generated = figures_stage.FIGURE_SPECS[name].report_caption(
        name, f"results/figures/{name}.pdf")
    if generated is not None:
        return generated
    caption = REPO / "workflow" / "report" / f"{name}.rst"
    assert caption.is_file(), caption
    return caption.read_text()


def test_every_figure_has_a_report_caption() -> None:
    for name in figures_stage.FIGURES:
        assert _caption(name).strip(), name


def test_per_case_captions_are_generated_not_written_per_case() -> None:
    """A per-case figure's caption names its case and comes from its spec: no file per case
    in workflow/report (a new case module needs none)."""
    for case in CASES:
        for prefix in EXTRA_PREFIXES:
            name = f"{prefix}{case}"
            if name not in figures_stage.FIGURE_SPECS:  # the sweep: cases with actuator shapes
                assert prefix == "fig_actuator_sweep_" and not _has_actuator_shapes(case), name
                continue
            assert f"case {case}" in _caption(name), name
            assert not (REPO / "workflow" / "report" / f"{name}.rst").exists(), name
    for name in PAPER_LABELS:
        assert figures_stage.FIGURE_SPECS[name.replace(":", "_")].caption is None


def test_every_caption_is_valid_restructuredtext() -> None:
    """snakemake --report renders the captions as RST: |x| would be a substitution error."""
    docutils_core = pytest.importorskip("docutils.core")
    for name in figures_stage.FIGURES:
        text = _caption(name)
        messages = io.StringIO()
        docutils_core.publish_doctree(text, settings_overrides={
            "report_level": 2, "halt_level": 5, "warning_stream": messages})
        assert not messages.getvalue(), (name, messages.getvalue())


def _run_figure(name: str, results: Path, out_dir: Path) -> dict[str, Path]:
    config = load_config([REPO / "config" / "config.yaml", REPO / "config" / "quick.yaml"],
                         known_cases=list(CASES))  # merged, as snakemake --configfile does
    needs = figures_stage.FIGURES[name]
    params = stage_params(config, None, "figures", figure=name, figure_needs=needs)
    paths = artifact_paths(None, "figures", results, figure=name, figure_inputs=needs)
    outputs = {"pdf": out_dir / f"{name}.pdf", "png": out_dir / f"{name}.png"}
    assert figures_stage.run(None, params, paths["inputs"], outputs) == {}
    return outputs


#: Every paper figure, and the extra figures of one case (the other cases run the same code;
#: the generic forward and controlled figures also of NS: a 2D and a mode-amplitude state).
RENDERED = sorted(name for name in figures_stage.FIGURES
                  if not name.startswith(EXTRA_PREFIXES) or name.endswith("_burgers")
                  or name in ("fig_violation_rates_kdv", "fig_forward_ns", "fig_controlled_ns"))


@pytest.mark.parametrize("name", RENDERED)
def test_figure_renders_pdf_and_png_without_gaps(name: str, synthetic_results: Path,
                                                 tmp_path: Path,
                                                 caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="pinnpce"):
        outputs = _run_figure(name, synthetic_results, tmp_path)
    assert not [r for r in caplog.records if "not drawn" in r.getMessage()], caplog.text
    assert outputs["pdf"].read_bytes()[:5] == b"%PDF-"
    png = outputs["png"].read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    pixels = mpimg.imread(outputs["png"])
    assert pixels.shape[0] > 200 and pixels.shape[1] > 300
    assert float(np.std(pixels[..., :3])) > 0.02  # not a blank canvas
    assert not list(tmp_path.glob(".*.tmp.*"))  # atomic writes leave no temporary file


def test_missing_optional_dataset_renders_with_a_message(tmp_path: Path,
                                                         caplog: pytest.LogCaptureFixture
                                                         ) -> None:
    from pinnpce.plotting import fig_violation_rates

    loop = tmp_path / "closed_loop.h5"
    write_artifact(loop, "closed_loop", {"t": np.linspace(0, 1, 5)})
    out = [tmp_path / "v.pdf", tmp_path / "v.png"]
    with caplog.at_level(logging.WARNING, logger="pinnpce"):
        fig_violation_rates(loop, out, case="burgers")
    assert all(p.stat().st_size > 1000 for p in out)
    message = " ".join(r.getMessage() for r in caplog.records)
    assert "not drawn" in message and "burgers.smpc" in message and str(loop) in message


def test_missing_required_dataset_names_path_and_rule(tmp_path: Path) -> None:
    from pinnpce.plotting import fig_Burgers_control

    loop = tmp_path / "closed_loop.h5"
    write_artifact(loop, "closed_loop", {"t": np.linspace(0, 1, 5), "x": np.arange(4.0),
                                         "control": np.zeros(4),
                                         "reference": np.zeros((5, 4))})
    with pytest.raises(ArtifactError, match=r"closed_loop\.h5.*mean.*smpc"):
        fig_Burgers_control(loop, [tmp_path / "c.png"])
    assert not (tmp_path / "c.png").exists()


def test_missing_artifact_file_names_the_rule(tmp_path: Path) -> None:
    from pinnpce.plotting import fig_pce_decay

    with pytest.raises(ArtifactError, match="decay"):
        fig_pce_decay(tmp_path / "absent.h5", [tmp_path / "d.png"])


def test_unknown_figure_and_missing_input_are_clear_errors(tmp_path: Path) -> None:
    outputs = {"pdf": tmp_path / "a.pdf", "png": tmp_path / "a.png"}
    with pytest.raises(ValueError, match="not a figure; known: fig_Burgers_analysis"):
        figures_stage.run(None, {"figure": "fig_nope"}, {}, outputs)
    with pytest.raises(ValueError, match="burgers_decay_decay"):
        figures_stage.run(None, {"figure": "fig_pce_decay"}, {}, outputs)
