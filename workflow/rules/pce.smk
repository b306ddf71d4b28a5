# project_pce: the trained PINN at the Gauss nodes, projected onto the PCE basis (eq. projection).
PROJECT = stage_paths("project")


rule project_pce:
    input:
        **PROJECT["inputs"],
    output:
        **PROJECT["outputs"],
    log:
        PROJECT["log"],
    benchmark:
        PROJECT["benchmark"]
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=4000,
        runtime=15,
    params:
        section=stage_params_json("project"),
    shell:
        cli_command("project", PROJECT)
