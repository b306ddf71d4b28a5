# smpc: the PINN-PCE chance-constrained SMPC in closed loop with the high-fidelity plant.
SMPC = stage_paths("smpc")


rule smpc:
    input:
        unpack(conditional_stage_inputs("smpc")),
        **SMPC["inputs"],
    output:
        **SMPC["outputs"],
    log:
        SMPC["log"],
    benchmark:
        SMPC["benchmark"]
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    params:
        section=stage_params_json("smpc"),
        conditional=conditional_input_args("smpc"),
    shell:
        cli_command("smpc", SMPC) + " {params.conditional}"
