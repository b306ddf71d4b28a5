# Every per-case stage of the stage registry (pinnpce.config.STAGE_SPECS, in pipeline
# order): one rule each, named by the spec (train_pinn, reference, project_pce,
# decay_check, validate, smpc, mc_smpc_baseline, actuator_sweep), with the spec's inputs,
# outputs, conditional inputs (smpc's validation.h5 for epsilon_p: budget), threads and resources,
# and a priority (pinnpce.config.stage_priority: the longest chain of expected costs first).
# A new per-case stage is one StageSpec and its module pinnpce/stages/<name>.py; no rule
# is written by hand.
#   snakemake results/burgers/pce/fields.h5        one artifact and what it needs
#   snakemake validate                              the rule for every case


for stage_spec in pinnpce_config.STAGE_SPECS.values():
    if not stage_spec.per_case:
        continue
    # Outputs under the {root} wildcard: the run's root, or the base run's for a shared
    # stage (ROOTS); the inputs follow from the job's root (stage_inputs).
    stage_files = stage_paths(stage_spec.name, root="{root}")

    rule:
        name:
            stage_spec.rule
        input:
            unpack(stage_inputs(stage_spec.name)),
            unpack(conditional_stage_inputs(stage_spec.name)),
        output:
            **stage_files["outputs"],
        log:
            stage_files["log"],
        benchmark:
            stage_files["benchmark"]
        priority: stage_priority(stage_spec.name)
        conda:
            CONDA_ENV
        threads: stage_spec.resources.threads
        resources:
            mem_mb=stage_spec.resources.mem_mb,
            runtime=stage_spec.resources.runtime,
        params:
            # Values built now; the shell line below names no loop variable: a shell/run
            # body is evaluated when the job runs and would see the loop's last stage.
            stage=stage_spec.name,
            section=stage_params_json(stage_spec.name),
            paths=job_path_args,
        shell:
            PINNPCE + " run {params.stage} --case {wildcards.case} --params {params.section:q} "
            "{params.paths} --threads {threads} --log {log:q}"
