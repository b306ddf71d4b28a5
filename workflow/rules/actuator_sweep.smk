# actuator_sweep: the measured-state SMPC with each actuator set of smpc.actuators (Burgers, KdV).
ACTUATOR_SWEEP = stage_paths("actuator_sweep")


rule actuator_sweep:
    input:
        **ACTUATOR_SWEEP["inputs"],
    output:
        **ACTUATOR_SWEEP["outputs"],
    log:
        ACTUATOR_SWEEP["log"],
    benchmark:
        ACTUATOR_SWEEP["benchmark"]
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=4000,
        runtime=240,
    params:
        section=stage_params_json("actuator_sweep"),
    shell:
        cli_command("actuator_sweep", ACTUATOR_SWEEP)
