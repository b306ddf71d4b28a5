# tables: merged metrics.json, paper comparison, tab:scaling_parameters, timing (benchmark files).
TABLES = stage_paths("tables", case=None, cases=CASE_NAMES, paper_values=config["paper_values"])
TABLE_OUTPUTS = TABLES["outputs"]


rule tables:
    input:
        **TABLES["inputs"],
    output:
        **TABLE_OUTPUTS,
    log:
        TABLES["log"],
    benchmark:
        TABLES["benchmark"]
    params:
        section=stage_params_json("tables"),
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        cli_command("tables", TABLES, case=None)
