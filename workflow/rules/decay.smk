# decay_check: PCE coefficient decay at a refined rule, PINN vs reference (fig:pce_decay).
DECAY = stage_paths("decay")


rule decay_check:
    input:
        **DECAY["inputs"],
    output:
        **DECAY["outputs"],
    log:
        DECAY["log"],
    benchmark:
        DECAY["benchmark"]
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        section=stage_params_json("decay"),
    shell:
        cli_command("decay", DECAY)
