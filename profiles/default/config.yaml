# Local profile: one machine, 2 cores (what `make reproduce` uses).
#   snakemake --profile profiles/default                      the paper (config/config.yaml)
#   snakemake --profile profiles/default --configfile config/quick.yaml
# Per-rule threads/mem_mb/runtime are declared in workflow/rules/*.smk; `resources`
# below caps what runs at once on this machine.
cores: 2
printshellcmds: true
show-failed-logs: true
# A job killed mid-run (Ctrl-C, SIGKILL, power loss) leaves its outputs marked
# incomplete; rerun them instead of stopping (training resumes from its checkpoint).
rerun-incomplete: true
latency-wait: 5
resources:
  mem_mb: 16000
