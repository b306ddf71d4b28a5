# pinnpce: PINN + polynomial chaos + stochastic MPC, the paper's figures and tables.
#   snakemake -j2                                   everything (config/config.yaml, the paper)
#   snakemake -j2 --configfile config/quick.yaml    the smoke run (a few minutes)
#   snakemake results/figures/fig_pce_decay.pdf     one figure and what it needs
#   snakemake -j2 --configfile config/config.yaml config/ablations/bc_penalty.yaml
#                                                   an ablation: results/runs/bc_penalty/,
#                                                   sharing the paper run's unchanged stages
# Rules are thin: each calls `pinnpce run <stage>` with ONLY its own config subsection as
# params, so an edit to config/config.yaml reruns exactly the rules downstream of it.
# The per-case rules come from the stage registry (pinnpce.config.STAGE_SPECS,
# workflow/rules/stages.smk): their paths, threads and resources are declared there once.


configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/stages.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/tables.smk"
include: "workflow/rules/provenance.smk"
include: "workflow/rules/ablations.smk"


rule all:
    default_target: True
    input:
        figures=FIGURE_FILES,
        tables=list(TABLE_OUTPUTS.values()),
        provenance=list(PROVENANCE.values()),
        ablations=list(ABLATIONS.values()) if WANT_ABLATIONS else [],
