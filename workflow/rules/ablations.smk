# ablations: results/tables/ablations.{md,csv}, each finished ablation's headline metrics
# beside the paper run's (pinnpce.reporting.ablation_table), read from the runs' merged
# metrics.json. A run is finished when results/runs/<run>/tables/metrics.json exists (or,
# for the run being built, when this DAG writes it). Part of `all` of an ablation run once
# the paper run has its metrics.json, and of the paper run once any ablation finished.
PAPER_RESULTS = str(pinnpce_config.run_root(pinnpce_config.PAPER_RUN))
ABLATION_METRICS = {
    path.parents[1].name: str(path)
    for path in sorted(
        (Path(PAPER_RESULTS) / pinnpce_config.RUNS_DIR).glob("*/tables/metrics.json")
    )
}
if RUN != pinnpce_config.PAPER_RUN:
    ABLATION_METRICS[RUN] = TABLE_OUTPUTS["metrics"]
    ABLATION_METRICS = dict(sorted(ABLATION_METRICS.items()))
PAPER_METRICS = f"{PAPER_RESULTS}/tables/{pinnpce_config.TABLE_FILES['metrics']}"
ABLATIONS = {
    "md": f"{PAPER_RESULTS}/tables/ablations.md",
    "csv": f"{PAPER_RESULTS}/tables/ablations.csv",
}
WANT_ABLATIONS = bool(ABLATION_METRICS) and (
    RUN == pinnpce_config.PAPER_RUN or Path(PAPER_METRICS).exists()
)


rule ablations:
    input:
        paper=PAPER_METRICS,
        paper_values=config["paper_values"],
        runs=list(ABLATION_METRICS.values()),
    output:
        md=ABLATIONS["md"],
        csv=ABLATIONS["csv"],
    log:
        f"{PAPER_RESULTS}/logs/ablations/all.log",
    benchmark:
        f"{PAPER_RESULTS}/benchmarks/ablations/all.tsv"
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        runs=" ".join(
            f"--run {shlex.quote(f'{name}={path}')}" for name, path in ABLATION_METRICS.items()
        ),
    shell:
        PINNPCE + " ablations --paper {input.paper:q} {params.runs} "
        "--paper-values {input.paper_values:q} --md {output.md:q} --csv {output.csv:q} "
        "> {log:q} 2>&1"
