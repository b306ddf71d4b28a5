# provenance: one table of where every file of the run came from (git commit and dirty
# flag, the hash of its rule's params, package versions), read from the files
# themselves (pinnpce.reporting.provenance_table); shown in `snakemake --report`.
from pinnpce.reporting.provenance_table import RECORDED_SUFFIXES

PROVENANCE = {
    "md": f"{RESULTS}/tables/provenance.md",
    "csv": f"{RESULTS}/tables/provenance.csv",
}


# Every output that carries a provenance record: per-case artifacts, figures, tables.
RECORDED_FILES = [
    path
    for path in [
        *(
            path
            for case in CASE_NAMES
            for stage in CASE_STAGE_SETS[case]
            for path in stage_paths(stage, case=case)["outputs"].values()
        ),
        *FIGURE_FILES,
        *TABLE_OUTPUTS.values(),
    ]
    if Path(path).suffix in RECORDED_SUFFIXES
]


rule provenance:
    input:
        recorded=RECORDED_FILES,
    output:
        md=PROVENANCE["md"],
        csv=report(
            PROVENANCE["csv"],
            category="Provenance",
            caption=str(REPORT_DIR / "table_provenance_csv.rst"),
        ),
    log:
        f"{RESULTS}/logs/provenance/all.log",
    benchmark:
        f"{RESULTS}/benchmarks/provenance/all.tsv"
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    shell:
        PINNPCE + " provenance --md {output.md:q} --csv {output.csv:q} {input.recorded:q} "
        "> {log:q} 2>&1"
