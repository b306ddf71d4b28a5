# validate: PINN vs reference, PCE vs Monte Carlo, and the error budget (lem:pce_truncation).
VALIDATE = stage_paths("validate")


rule validate:
    input:
        **VALIDATE["inputs"],
    output:
        **VALIDATE["outputs"],
    log:
        VALIDATE["log"],
    benchmark:
        VALIDATE["benchmark"]
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=8000,
        runtime=60,
    params:
        section=stage_params_json("validate"),
    shell:
        cli_command("validate", VALIDATE)
