# Local profile: one machine, 2 cores (what `make reproduce` uses).
#   snakemake --profile profiles/default                      the paper (config/config.yaml)
#   snakemake --profile profiles/default --configfile config/quick.yaml
# Snakemake also loads this folder by itself as the *workflow profile* (profiles/default
# beside the Snakefile), on top of any --profile, and its keys win over that profile's.
# So it holds only what is right for every executor: no `resources:` cap, no
# latency-wait, no executor or jobs (a global `resources: mem_mb` here would cap the
# memory of all jobs in flight on a cluster too). `make reproduce` passes the local
# memory cap itself (--resources mem_mb=$(MEM_MB)).
# Per-rule threads/mem_mb/runtime are declared in the stage registry
# (pinnpce.config.STAGE_SPECS, tabled in docs/INTERFACES.md).
cores: 2
printshellcmds: true
show-failed-logs: true
# A job killed mid-run (Ctrl-C, SIGKILL, power loss) leaves its outputs marked
# incomplete; rerun them instead of stopping (training resumes from its checkpoint).
rerun-incomplete: true
