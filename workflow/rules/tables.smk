# tables: merged metrics.json, paper comparison, tab:scaling_parameters, timing (benchmark files).
TABLES = stage_paths(
    "tables",
    case=None,
    cases=CASE_NAMES,
    paper_values=config["paper_values"],
    case_stages=CASE_STAGE_SETS,
)
TABLE_OUTPUTS = TABLES["outputs"]
REPORT_DIR = Path(workflow.basedir) / "workflow" / "report"
# Tables shown in `snakemake --report` (CSV renders as a table there).
TABLE_CAPTIONS = {
    name: REPORT_DIR / f"table_{name}.rst"
    for name in ("paper_comparison_csv", "timing_md", "scaling_parameters_md")
    if (REPORT_DIR / f"table_{name}.rst").exists()
}


rule tables:
    input:
        **TABLES["inputs"],
    output:
        **{
            name: (
                report(path, category="Tables", caption=str(TABLE_CAPTIONS[name]))
                if name in TABLE_CAPTIONS
                else path
            )
            for name, path in TABLE_OUTPUTS.items()
        },
    log:
        TABLES["log"],
    benchmark:
        TABLES["benchmark"]
    conda:
        CONDA_ENV
    threads: stage_resources("tables").threads
    resources:
        mem_mb=stage_resources("tables").mem_mb,
        runtime=stage_resources("tables").runtime,
    params:
        section=stage_params_json("tables"),
    shell:
        cli_command("tables", TABLES, case=None)
