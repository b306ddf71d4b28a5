# smpc: the PINN-PCE chance-constrained SMPC in closed loop with the high-fidelity plant.
SMPC = stage_paths("smpc")


rule smpc:
    input:
        **SMPC["inputs"],
    output:
        **SMPC["outputs"],
    log:
        SMPC["log"],
    benchmark:
        SMPC["benchmark"]
    params:
        section=stage_params_json("smpc"),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    shell:
        cli_command("smpc", SMPC)
