# smpc: the PINN-PCE chance-constrained SMPC in closed loop with the high-fidelity plant.
SMPC = stage_paths("smpc")


def smpc_conditional_inputs(wildcards):
    """``budget`` (validation.h5) when the case's smpc.chance.epsilon_p is 'budget'."""
    paths = pinnpce_config.conditional_inputs(config, wildcards.case, "smpc", RESULTS)
    return {name: str(path) for name, path in paths.items()}


def smpc_conditional_args(wildcards, input):
    """The ``--input name=path`` arguments of the conditional inputs present."""
    names = smpc_conditional_inputs(wildcards)
    return " ".join(f"--input {shlex.quote(f'{name}={input[name]}')}" for name in names)


rule smpc:
    input:
        unpack(smpc_conditional_inputs),
        **SMPC["inputs"],
    output:
        **SMPC["outputs"],
    log:
        SMPC["log"],
    benchmark:
        SMPC["benchmark"]
    threads: 1
    resources:
        mem_mb=4000,
        runtime=60,
    params:
        section=stage_params_json("smpc"),
        conditional=smpc_conditional_args,
    shell:
        cli_command("smpc", SMPC) + " {params.conditional}"
