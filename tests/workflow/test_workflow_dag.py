"""The DAG: rule declarations and partial reruns: each edit reruns exactly the rules that read it.

The rerun tests record Snakemake's own job metadata without running the stages:
every output of the quick DAG is created empty and ``snakemake --touch --forceall``
marks each job done with its params (that is how Snakemake decides params-triggered
reruns). An edit to config/quick.yaml must then schedule exactly the jobs whose
params changed and their descendants. The same checks on real artifacts run in
test_end_to_end.py.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
import yaml
from workflow_helpers import (
    CASES,
    CROSS_RUN_FILES,
    QUICK,
    bumped_setting,
    case_runs,
    copy_repo,
    dry_run,
    edit_config,
    figure_jobs,
    job_files,
    parse_jobs,
    quick_config,
    rule_counts,
    snakemake,
)

from pinnpce.config import (
    CASE_STAGES,
    RULE_NAMES,
    STAGE_SPECS,
    applicable_stages,
    load_config,
    merge_configs,
    multi_xi_cases,
)
from pinnpce.pdes import CASES as PDE_CASES
from pinnpce.stages.figures import FIGURES, figure_applies


@pytest.fixture(scope="module")
def fresh_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return copy_repo(tmp_path_factory.mktemp("dag") / "repo")


@pytest.fixture(scope="module")
def fresh_listing(fresh_copy: Path) -> str:
    result = snakemake(fresh_copy, "-n", "--configfile", QUICK, check=True)
    return result.stdout + result.stderr


@pytest.fixture(scope="module")
def touched_template(fresh_copy: Path, fresh_listing: str,
                     tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy whose quick DAG is recorded as done (empty outputs, real job metadata)."""
    repo = tmp_path_factory.mktemp("touched") / "repo"
    shutil.copytree(fresh_copy, repo, symlinks=True)
    for name in job_files(fresh_listing):
        path = repo / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.touch()
    snakemake(repo, "--touch", "--forceall", "-j1", "--configfile", QUICK, check=True)
    return repo


@pytest.fixture()
def touched_copy(touched_template: Path, tmp_path: Path) -> Path:
    """A private copy of the touched template (mtimes and .snakemake metadata kept)."""
    repo = tmp_path / "repo"
    shutil.copytree(touched_template, repo, symlinks=True)
    return repo


def test_dag_has_every_stage_for_every_case_that_runs_it(fresh_listing: str) -> None:
    """One job per case of each stage the case runs; a stage it cannot run (the actuator
    sweep of NS: no actuator shapes; of Allen-Cahn: no sweep configured) has no job and no
    figure."""
    dry_jobs = parse_jobs(fresh_listing)
    counts = rule_counts(dry_jobs)
    runs = case_runs()
    assert "actuator_sweep" not in runs["ns"] and "actuator_sweep" not in runs["allen_cahn"]
    assert "actuator_sweep" in runs["burgers"] and "actuator_sweep" in runs["kdv"]
    for stage in CASE_STAGES:
        cases = {case for case in CASES if stage in runs[case]}
        assert {case for rule, case in dry_jobs if rule == RULE_NAMES[stage]} == cases, stage
        assert counts[RULE_NAMES[stage]] == len(cases), (stage, counts)
    assert counts["tables"] == 1 and counts["provenance"] == 1 and counts["all"] == 1
    multi = multi_xi_cases(quick_config(), dict(PDE_CASES))
    figures = [name for name, needs in FIGURES.items()
               if all(c in CASES for c, _ in needs) and figure_applies(name, runs, multi)]
    assert figures, "no figure rule in the quick DAG"
    for name in figures:
        assert counts[f"figure_{name}"] == 1, name
    drawn = {rule for rule, _ in dry_jobs if rule.startswith("figure_")}
    assert drawn == {f"figure_{name}" for name in figures}
    assert "figure_fig_actuator_sweep_allen_cahn" not in drawn
    assert {case for rule, case in dry_jobs if case} == set(CASES)


def test_every_job_logs_benchmarks_and_declares_resources(fresh_listing: str) -> None:
    blocks = fresh_listing.split("\nrule ")[1:]
    assert blocks
    for block in blocks:
        name = block.split(":", 1)[0]
        if name == "all":
            continue
        for field in ("log:", "benchmark:", "resources:"):
            assert f"\n    {field}" in block, f"rule {name} has no {field}"
        assert "results/logs/" in block and "results/benchmarks/" in block, name
        resources = block.split("resources:", 1)[1].splitlines()[0]
        assert "mem_mb=" in resources and "runtime=" in resources, (name, resources)


def test_rules_take_threads_and_resources_from_the_stage_registry(fresh_listing: str) -> None:
    """Every stage's rule asks for exactly its spec's threads, mem_mb and runtime."""
    blocks = {block.split(":", 1)[0]: block for block in fresh_listing.split("\nrule ")[1:]}
    for spec in STAGE_SPECS.values():
        rules = [name for name in blocks if name == spec.rule
                 or (spec.name == "figures" and name.startswith("figure_"))]
        assert rules, spec.rule
        for name in rules:
            resources = blocks[name].split("resources:", 1)[1].splitlines()[0]
            assert f"mem_mb={spec.resources.mem_mb}," in resources, (name, resources)
            assert f"runtime={spec.resources.runtime}," in resources, (name, resources)
            threads = [line.split(":", 1)[1].strip() for line in blocks[name].splitlines()
                       if line.strip().startswith("threads:")]
            assert threads in ([], ["1"]) if spec.resources.threads == 1 else \
                threads == [str(spec.resources.threads)], (name, threads)


def test_a_generated_rule_runs_its_own_stage(fresh_copy: Path, tmp_path: Path) -> None:
    """The per-case rules are defined in one loop (stages.smk): a job must run its own stage
    with its own paths, not the loop's last (a shell body evaluated late would)."""
    repo = tmp_path / "repo"
    shutil.copytree(fresh_copy, repo, symlinks=True)
    snakemake(repo, "-j1", "results/ns/reference/reference.h5", "--configfile", QUICK,
              check=True)
    metrics = json.loads((repo / "results" / "ns" / "reference" / "metrics.json").read_text())
    assert "ns.reference.solve_seconds" in metrics
    assert "start reference case=ns" in (repo / "results" / "logs" / "reference" /
                                         "ns.log").read_text()


def test_rules_pass_only_their_own_section(fresh_copy: Path) -> None:
    """Each shell command carries the stage's params (not the whole config)."""
    result = snakemake(fresh_copy, "-n", "-p", "--configfile", QUICK, check=True)
    commands = [line for line in result.stdout.splitlines() if "pinnpce.cli run " in line]
    assert len(commands) >= sum(len(stages) for stages in case_runs().values())
    for line in commands:
        if "pinnpce.cli run smpc " in line:
            assert '"pinn"' not in line and '"reference"' not in line, line


def test_no_edit_schedules_nothing(touched_copy: Path) -> None:
    assert dry_run(touched_copy, "--configfile", QUICK) == []


@pytest.mark.parametrize("case", [CASES[0], CASES[-1]])
def test_smpc_edit_reruns_only_smpc_and_downstream(touched_copy: Path, case: str) -> None:
    key, value = bumped_setting(case, "smpc")
    edit_config(touched_copy / QUICK, case, "smpc", key, value)
    jobs = set(dry_run(touched_copy, "--configfile", QUICK))
    # The Monte Carlo baseline solves the same problem (cost, horizon, bounds) and the
    # actuator sweep runs the same loop with other actuators: they read the smpc section
    # too (bumped_setting picks a top-level number, neither chance nor verification, which
    # the sweep leaves out), so they rerun with it.
    sweep = {("actuator_sweep", case)} if "actuator_sweep" in case_runs()[case] else set()
    expected = ({("smpc", case), ("mc_smpc_baseline", case), *sweep,
                 ("tables", None), ("provenance", None), ("all", None)}
                | figure_jobs({(case, "smpc"), (case, "baseline"), (case, "actuator_sweep")}))
    assert jobs == expected, (f"edit {case}.smpc.{key}={value}: unexpected "
                              f"{sorted(jobs - expected, key=str)}, missing "
                              f"{sorted(expected - jobs, key=str)}")


def test_actuator_edit_reruns_only_the_sweep(touched_copy: Path) -> None:
    """Issue 12 item 4: editing only smpc.actuators reruns the sweep and what draws it."""
    case = CASES[0]
    sets = quick_config()[case]["smpc"]["actuators"]
    sweep = [*sets.get("sweep", []), {"kind": "fourier", "count": 8}]
    edit_config(touched_copy / QUICK, case, "smpc", "actuators", {**sets, "sweep": sweep})
    jobs = set(dry_run(touched_copy, "--configfile", QUICK))
    expected = ({("actuator_sweep", case), ("tables", None), ("provenance", None),
                 ("all", None)} | figure_jobs({(case, "actuator_sweep")}))
    assert jobs == expected, (f"unexpected {sorted(jobs - expected, key=str)}, missing "
                              f"{sorted(expected - jobs, key=str)}")


def test_pinn_edit_reruns_only_that_case_chain(touched_copy: Path) -> None:
    case = CASES[0]
    key, value = bumped_setting(case, "pinn")
    edit_config(touched_copy / QUICK, case, "pinn", key, value)
    jobs = set(dry_run(touched_copy, "--configfile", QUICK))
    chain = [s for s in CASE_STAGES if s != "reference"]
    expected = ({(RULE_NAMES[s], case) for s in chain}
                | {("tables", None), ("provenance", None), ("all", None)}
                | figure_jobs({(case, s) for s in chain}))
    assert jobs == expected, (f"edit {case}.pinn.{key}={value}: unexpected "
                              f"{sorted(jobs - expected, key=str)}, missing "
                              f"{sorted(expected - jobs, key=str)}")
    assert not any(c not in (case, None) for _, c in jobs)


@pytest.fixture(scope="module")
def paper_listing(fresh_copy: Path) -> str:
    paper = snakemake(fresh_copy, "-n", check=True)
    return paper.stdout + paper.stderr


def test_paper_config_schedules_the_same_jobs(paper_listing: str, fresh_listing: str) -> None:
    assert rule_counts(parse_jobs(paper_listing)) == rule_counts(parse_jobs(fresh_listing))


def job_priorities(listing: str) -> dict[tuple[str, str], int]:
    """(rule, case) -> the ``priority:`` Snakemake's dry run prints (0 where it prints none)."""
    out: dict[tuple[str, str], int] = {}
    for block in listing.split("\nrule ")[1:]:
        rule = block.split(":", 1)[0]
        case = re.search(r"\bcase=([A-Za-z0-9_]+)", block.split("\n\n", 1)[0])
        priority = re.search(r"^\s+priority: (\d+)$", block, flags=re.MULTILINE)
        if case:
            out[(rule, case.group(1))] = int(priority.group(1)) if priority else 0
    return out


def test_the_longest_chain_starts_first(paper_listing: str) -> None:
    """The paper DAG's priorities (pinnpce.config.stage_priority) put Burgers' smpc chain,
    the longest of the measured run, first: its training and reference outrank every other
    ready job, its smpc every other smpc, and no job outranks one it waits for."""
    priorities = job_priorities(paper_listing)
    paper_jobs = applicable_stages(load_config(["config/config.yaml"], known_cases=PDE_CASES),
                                   dict(PDE_CASES))
    assert len(priorities) == sum(map(len, paper_jobs.values())), sorted(priorities)
    rule_of = {spec.name: spec.rule for spec in STAGE_SPECS.values()}
    starts = {job: p for job, p in priorities.items() if job[0] in ("train_pinn", "reference")}
    assert max(starts, key=starts.__getitem__) == ("train_pinn", "burgers"), starts
    assert sorted(starts, key=starts.__getitem__)[-2:] == [("reference", "burgers"),
                                                           ("train_pinn", "burgers")], starts
    smpc = {case: p for (rule, case), p in priorities.items() if rule == "smpc"}
    assert max(smpc, key=smpc.__getitem__) == "burgers", smpc
    assert priorities[("smpc", "burgers")] > max(
        p for (rule, case), p in priorities.items() if case != "burgers"), priorities
    for spec in STAGE_SPECS.values():
        for upstream in spec.inputs.values():
            for case in CASES:
                if spec.name in paper_jobs[case]:
                    assert priorities[(rule_of[upstream.stage], case)] >= \
                        priorities[(spec.rule, case)], (upstream.stage, spec.name, case)


def profile_settings(repo: Path, profile: str) -> dict:
    return yaml.safe_load((repo / "profiles" / profile / "config.yaml").read_text()) or {}


def test_profiles_name_existing_rules(fresh_copy: Path) -> None:
    listed = snakemake(fresh_copy, "--list-rules", check=True).stdout.split()
    for profile in ("default", "slurm", "slurm-gpu"):
        settings = profile_settings(fresh_copy, profile)
        for rule in {**settings.get("set-resources", {}), **settings.get("set-threads", {})}:
            assert rule in listed, f"profiles/{profile}: no rule {rule!r}"


def test_gpu_is_asked_for_only_by_the_gpu_profile(fresh_copy: Path) -> None:
    """profiles/slurm asks for no GPU (make test-cluster runs it on a GPU-less node);
    profiles/slurm-gpu is the same profile plus one GPU for train_pinn, nothing else."""
    cpu, gpu = profile_settings(fresh_copy, "slurm"), profile_settings(fresh_copy, "slurm-gpu")
    assert cpu["executor"] == gpu["executor"] == "slurm"
    assert not any("gpu" in str(key) for res in cpu["set-resources"].values() for key in res)
    assert gpu["set-resources"]["train_pinn"].pop("gpu") == 1
    assert gpu == cpu


def test_workflow_profile_does_not_override_cluster_settings(fresh_copy: Path) -> None:
    """Snakemake loads profiles/default as the workflow profile on top of any --profile
    (its keys win), so it must not set what a cluster profile sets."""
    default = profile_settings(fresh_copy, "default")
    clashing = {"resources", "latency-wait", "executor", "jobs", "default-resources",
                "set-resources", "retries"} & default.keys()
    assert not clashing, f"profiles/default sets {sorted(clashing)}: it would override " \
                         "profiles/slurm on a cluster"


def test_slurm_profile_dry_run(fresh_copy: Path) -> None:
    pytest.importorskip("snakemake_executor_plugin_slurm",
                        reason="pip install -e '.[slurm]' to check the SLURM profile")
    result = snakemake(fresh_copy, "-n", "--profile", "profiles/slurm", "--configfile", QUICK,
                       check=True)
    assert rule_counts(parse_jobs(result.stdout + result.stderr))["train_pinn"] == len(CASES)


def test_one_figure_target_schedules_only_what_it_draws(fresh_copy: Path) -> None:
    """README: `snakemake results/figures/fig_pce_decay.pdf` builds that figure's chain only."""
    jobs = set(dry_run(fresh_copy, "results/figures/fig_pce_decay.pdf", "--configfile", QUICK))
    assert jobs == {("train_pinn", "burgers"), ("decay_check", "burgers"),
                    ("figure_fig_pce_decay", None)}, jobs


def test_budget_epsilon_makes_validation_an_smpc_input(touched_copy: Path) -> None:
    """smpc.chance.epsilon_p: budget reads ε_P from validation.h5, so the rule declares it
    (conditional_inputs) and passes it to the stage; the other cases are unchanged."""
    case = CASES[0]
    data = yaml.safe_load((touched_copy / QUICK).read_text())
    chance = dict(data[case]["smpc"].get("chance") or {}, epsilon_p="budget")
    edit_config(touched_copy / QUICK, case, "smpc", "chance", chance)
    result = snakemake(touched_copy, "-n", "-p", "--configfile", QUICK, check=True)
    text = result.stdout + result.stderr
    smpc_cmds = [line for line in text.splitlines() if "pinnpce.cli run smpc" in line]
    assert len(smpc_cmds) == 1, smpc_cmds
    assert f"budget=results/{case}/validation/validation.h5" in smpc_cmds[0]
    assert ("smpc", case) in parse_jobs(text) and ("validate", case) not in parse_jobs(text)


ABLATIONS = sorted((Path(__file__).resolve().parents[2] / "config" / "ablations").glob("*.yaml"))


def changed_stages(overlay: dict) -> set[tuple[str, str]]:
    """(case, stage) pairs an overlay changes: a stage reading an overlaid section (``pce``
    params carry the quadrature) or a global key, and every stage downstream of one; a
    stage the run's case does not run (M > 1 uncertain parameters: SINGLE_XI_STAGES) is
    not part of it."""
    merged = merge_configs(quick_config(), {k: v for k, v in overlay.items() if k != "run"})
    runs = applicable_stages(merged, dict(PDE_CASES))
    changed: set[tuple[str, str]] = set()
    top = {key for key in overlay if key not in CASES and key != "run"}
    for case in CASES:
        sections = set(overlay.get(case) or {})
        if "quadrature" in sections:
            sections.add("pce")
        for stage in runs.get(case, ()):
            spec = STAGE_SPECS[stage]
            upstream = {up.stage for up in spec.inputs.values()}
            read = {s for s in sections & set(spec.reads)  # keys the stage excludes: not read
                    if s not in overlay[case]  # pce: the quadrature it carries changed
                    or not set(overlay[case][s]) <= set(spec.excludes.get(s, ()))}
            if (read or top & set(spec.reads)
                    or any((case, up) in changed for up in upstream)) \
                    and stage in runs.get(case, CASE_STAGES):
                changed.add((case, stage))
    return changed


def run_figure_jobs(overlay: dict, changed: set[tuple[str, str]]) -> set[tuple[str, None]]:
    """:func:`figure_jobs` of ``changed`` in the overlaid run (its M > 1 cases draw their
    multi-parameter figures and none of the single-parameter ones:
    :func:`pinnpce.stages.figures.figure_applies`)."""
    merged = merge_configs(quick_config(), {k: v for k, v in overlay.items() if k != "run"})
    return figure_jobs(changed, merged)


@pytest.mark.parametrize("ablation", ABLATIONS, ids=lambda path: path.stem)
def test_an_ablation_reruns_only_what_differs_and_writes_only_its_run(
        touched_copy: Path, ablation: Path) -> None:
    """With the quick "paper" run done, an ablation overlay schedules exactly the stages
    whose params differ and their downstream, in results/runs/<run>/ (the paper's shared
    artifacts are read, not rewritten), plus the cross-run results/tables/ablations.*."""
    overlay = yaml.safe_load(ablation.read_text())
    run = overlay["run"]
    relative = f"config/ablations/{ablation.name}"
    result = snakemake(touched_copy, "-n", "--configfile", QUICK, relative, check=True)
    text = result.stdout + result.stderr
    changed = changed_stages(overlay)
    assert changed, f"{ablation.name} changes nothing in the quick config"
    expected = ({(RULE_NAMES[stage], case) for case, stage in changed}
                | run_figure_jobs(overlay, changed)
                | {("tables", None), ("provenance", None), ("ablations", None), ("all", None)})
    jobs = set(parse_jobs(text))
    assert jobs == expected, (f"{ablation.name}: unexpected {sorted(jobs - expected, key=str)}"
                              f", missing {sorted(expected - jobs, key=str)}")
    outside = [path for path in job_files(text)
               if not path.startswith(f"results/runs/{run}/")
               and not path.startswith(CROSS_RUN_FILES)]
    assert not outside, f"{ablation.name} would write into the paper run: {outside}"
