# SLURM profile, CPU only (snakemake-executor-plugin-slurm; installed by `make venv`).
# Every rule becomes one sbatch job sized by its `threads:` and `resources:` (the stage
# registry, pinnpce.config.STAGE_SPECS; docs/INTERFACES.md); this file adds what is
# cluster specific. Run from the login node, in the activated environment (README "Running on a cluster"):
#   snakemake --profile profiles/slurm --default-resources slurm_account=ACC \
#       slurm_partition=PART mem_mb=4000 runtime=60
# (a --default-resources on the command line replaces the block below as a whole).
# No job asks for a GPU here: profiles/slurm-gpu is this file plus one GPU for
# train_pinn (tests/workflow/test_workflow_dag.py checks that they differ only there).
# `make test-cluster` runs the quick config through this profile on a one-node cluster.
# Without a SLURM accounting database (slurmdbd) `sacct` fails: add
# --slurm-status-command squeue (needs MinJobAge >= 120 s in slurm.conf).
executor: slurm
jobs: 30
latency-wait: 60
retries: 1
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
default-resources:
  mem_mb: 4000
  runtime: 60
set-resources:
  train_pinn:
    mem_mb: 16000
    runtime: 240
  # Monte Carlo SMPC: 10,000 samples per step, vectorised in memory.
  mc_smpc_baseline:
    mem_mb: 16000
    runtime: 240
  validate:
    mem_mb: 16000
    runtime: 120
  decay_check:
    runtime: 60
  smpc:
    runtime: 120
