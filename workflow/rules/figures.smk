# figures: one rule per figure of pinnpce.stages.figures.FIGURES (name -> the (case, stage)
# artifacts it reads), so a figure reruns only when what it draws changes.
# Report captions: a paper figure's workflow/report/<name>.rst; a per-case figure's caption is
# generated from its FigureSpec (the case's name in the figure kind's text) and rendered by
# workflow/report/generated_caption.rst from the rule's params.caption.
#   snakemake results/figures/fig_pce_decay.pdf      one figure
#   snakemake figure_fig_pce_decay                   the same, by rule name
try:
    from pinnpce.stages.figures import FIGURES, FIGURE_SPECS, figure_applies
except ModuleNotFoundError as missing_figures:
    if missing_figures.name != "pinnpce.stages.figures":
        raise
    print(
        "pinnpce: warning: src/pinnpce/stages/figures.py is missing: no figure rules",
        file=sys.stderr,
    )
    FIGURES = {}
    FIGURE_SPECS = {}


def figure_needs(name):
    """The (case, stage) pairs a figure reads, restricted to the configured cases."""
    return [(case, stage) for case, stage in FIGURES[name] if case in CASE_NAMES]


# A figure is drawn when every case it reads is configured and runs the stages it reads
# (pinnpce.stages.figures.figure_applies; a one-parameter figure not for a case with M > 1).
FIGURE_NAMES = [name for name in FIGURES if figure_applies(name, CASE_STAGE_NAMES, MULTI_XI_CASES)]
FIGURE_FILES = []

for figure_name in FIGURE_NAMES:
    # A figure whose params and drawn artifacts equal the base run's is the base run's.
    figure_root = str(LAYOUT.figure_root(config, figure_name, figure_needs(figure_name)))
    figure_paths = stage_paths(
        "figures",
        case=None,
        root=figure_root,
        figure=figure_name,
        figure_inputs=figure_needs(figure_name),
    )
    FIGURE_FILES += [figure_paths["outputs"]["pdf"], figure_paths["outputs"]["png"]]
    generated_caption = (
        FIGURE_SPECS[figure_name].report_caption(figure_name, figure_paths["outputs"]["pdf"])
        if figure_name in FIGURE_SPECS
        else None
    )
    caption = (
        Path(workflow.basedir)
        / "workflow"
        / "report"
        / ("generated_caption.rst" if generated_caption else f"{figure_name}.rst")
    )
    caption_params = {"caption": generated_caption} if generated_caption else {}

    rule:
        name:
            f"figure_{figure_name}"
        input:
            **figure_paths["inputs"],
        output:
            pdf=figure_paths["outputs"]["pdf"],
            png=report(
                figure_paths["outputs"]["png"],
                caption=str(caption) if caption.exists() else None,
                category="Figures",
            ),
        log:
            figure_paths["log"],
        benchmark:
            figure_paths["benchmark"]
        conda:
            CONDA_ENV
        threads: stage_resources("figures").threads
        resources:
            mem_mb=stage_resources("figures").mem_mb,
            runtime=stage_resources("figures").runtime,
        params:
            **caption_params,
            section=stage_params_json(
                "figures", figure=figure_name, figure_needs=figure_needs(figure_name)
            ),
            # Built now: a shell/run body defined in this loop would see only the
            # loop's last figure when the job runs (late binding).
            paths=named_path_args(figure_paths),
        shell:
            PINNPCE + " run figures --params {params.section:q} {params.paths} "
            "--threads {threads} --log {log:q}"
