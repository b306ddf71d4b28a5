# mc_smpc_baseline: Monte Carlo SMPC on the same problem (same cost, horizon, optimiser, plant).
BASELINE = stage_paths("baseline")


rule mc_smpc_baseline:
    input:
        **BASELINE["inputs"],
    output:
        **BASELINE["outputs"],
    log:
        BASELINE["log"],
    benchmark:
        BASELINE["benchmark"]
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=8000,
        runtime=120,
    params:
        section=stage_params_json("baseline"),
    shell:
        cli_command("baseline", BASELINE)
