# pinnpce: PINN + polynomial chaos + stochastic MPC, the paper's figures and tables.
#   snakemake -j2                                   everything (config/config.yaml, the paper)
#   snakemake -j2 --configfile config/quick.yaml    the smoke run (a few minutes)
#   snakemake results/figures/fig_pce_decay.pdf     one figure and what it needs
# Rules are thin: each calls `pinnpce run <stage>` with ONLY its own config subsection as
# params, so an edit to config/config.yaml reruns exactly the rules downstream of it.


configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/train.smk"
include: "workflow/rules/reference.smk"
include: "workflow/rules/pce.smk"
include: "workflow/rules/decay.smk"
include: "workflow/rules/validate.smk"
include: "workflow/rules/smpc.smk"
include: "workflow/rules/baseline.smk"
include: "workflow/rules/actuator_sweep.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/tables.smk"
include: "workflow/rules/provenance.smk"


rule all:
    default_target: True
    input:
        figures=FIGURE_FILES,
        tables=list(TABLE_OUTPUTS.values()),
        provenance=list(PROVENANCE.values()),
