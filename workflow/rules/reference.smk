# reference: high-fidelity solutions at the quadrature nodes (pinnpce.stages.reference).
REFERENCE = stage_paths("reference")


rule reference:
    output:
        **REFERENCE["outputs"],
    log:
        REFERENCE["log"],
    benchmark:
        REFERENCE["benchmark"]
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        section=stage_params_json("reference"),
    shell:
        cli_command("reference", REFERENCE)
