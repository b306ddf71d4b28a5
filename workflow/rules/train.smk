# train_pinn: the parametric PINN of one case (pinnpce.stages.train).
TRAIN = stage_paths("train")


rule train_pinn:
    output:
        **TRAIN["outputs"],
    log:
        TRAIN["log"],
    benchmark:
        TRAIN["benchmark"]
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=4000,
        runtime=120,
    params:
        section=stage_params_json("train"),
    shell:
        cli_command("train", TRAIN)
