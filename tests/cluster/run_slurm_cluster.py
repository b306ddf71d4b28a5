#!/usr/bin/env python3
"""``make test-cluster``: the quick workflow through a real one-node SLURM, checked against a
local run.

What it does, in order (each step bounded by one overall deadline, ``--timeout``):

1. installs Debian's ``slurm-wlm`` and ``munge`` with apt-get (``apt-get update`` first),
   unless their programs are already there; without root or apt-get it says so in one
   line and exits 1;
2. writes a private one-node cluster into a fresh temporary folder: a munge key, a
   ``slurm.conf`` for this machine (its CPUs from ``nproc``, its memory from ``free``,
   ``ProctrackType=proctrack/linuxproc``, ``TaskPlugin=task/none``,
   ``SelectType=select/cons_tres``, no accounting database), its own state, spool, log,
   pid files and free TCP ports, so nothing of the machine's own SLURM is touched;
3. starts ``munged``, ``slurmctld`` and ``slurmd`` (in the foreground, as children of this
   script, so it knows their pids) and waits until ``sinfo`` shows the node ``idle``;
4. makes two copies of the working tree (``git clone`` of HEAD, then the working tree's
   uncommitted changes copied over, so both copies carry the same commit and dirty flag)
   and runs, side by side, ``snakemake -j2 --configfile config/quick.yaml`` in one and
   ``snakemake --profile profiles/slurm --configfile config/quick.yaml`` in the other
   (every rule one ``sbatch`` job; no GPU asked for: ``profiles/slurm`` is the CPU
   profile, ``profiles/slurm-gpu`` the one that asks for a GPU for ``train_pinn``);
   ``--local-run DIR`` reuses an earlier local quick run instead;
5. checks that every SLURM job completed and none asked for a GPU, that Snakemake has
   nothing left to do, that both runs wrote the same set of files, and that everything
   deterministic is equal: every dataset and attribute of every HDF5 artifact bitwise
   (each read through ``pinnpce.io.read_artifact``, which verifies its checksums),
   the trained weights in every ``pinn/model.pt`` bitwise, every metric of
   ``tables/metrics.json`` exactly, all except wall-clock measurements (names with
   seconds, _ms, speedup, wall, time or break_even: ``pinnpce.reporting.metric_kinds``,
   also the rule of ``tests/reliability/test_determinism.py``); and that both runs' files record the
   same provenance: the repository's HEAD commit and dirty flag, and per file the
   same config hash;
6. always (also on failure, Ctrl-C, SIGTERM or timeout) cancels the jobs, stops the
   daemons it started by pid, kills any process still running under its private
   ``SLURM_CONF`` and removes the cluster's state, spool and key (a failed run keeps
   the copies and logs and prints where).

Exit status: 0 pass, 1 failure (one line saying what), 124 timeout.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
QUICK = "config/quick.yaml"
PROFILE = "profiles/slurm"
#: Programs the cluster needs; all present means no apt-get install.
PROGRAMS = ("munged", "slurmctld", "slurmd", "sbatch", "sinfo", "squeue", "scancel", "srun")
PACKAGES = ("slurm-wlm", "munge")
#: Memory left to the operating system when sizing the node (MB).
MEMORY_MARGIN_MB = 1024
#: Seconds the cleanup may take beyond the deadline (cancel, stop, sweep).
CLEANUP_SECONDS = 60


class ClusterTestError(RuntimeError):
    """A failed check or step: the message is the one line printed."""


class Timeout(ClusterTestError):
    """The overall deadline passed."""


class Interrupted(ClusterTestError):
    """SIGINT, SIGTERM or SIGHUP."""


@dataclass
class Deadline:
    """The overall time limit; ``left()`` raises :class:`Timeout` once ``limit`` minus the
    cleanup reserve (:data:`CLEANUP_SECONDS`) has passed."""

    limit: float
    start: float = field(default_factory=time.monotonic)

    @property
    def seconds(self) -> float:
        return max(30.0, self.limit - CLEANUP_SECONDS)

    def left(self, doing: str) -> float:
        remaining = self.seconds - (time.monotonic() - self.start)
        if remaining <= 0:
            raise Timeout(f"timed out after {self.elapsed():.0f} s while {doing} (limit "
                          f"{self.limit:.0f} s with {CLEANUP_SECONDS} s kept for the cleanup; "
                          f"raise it with TEST_CLUSTER_TIMEOUT=<seconds> or --timeout)")
        return remaining

    def elapsed(self) -> float:
        return time.monotonic() - self.start


def say(message: str) -> None:
    print(f"test-cluster: {message}", flush=True)


# ----------------------------------------------------------------------------- preflight

def preflight(which=shutil.which, euid: int | None = None) -> bool:
    """Whether the packages must be installed; raises naming what is missing.

    Needs root (slurmd and munged run as root) and, when a program of :data:`PROGRAMS`
    is missing, apt-get.
    """
    euid = os.geteuid() if euid is None else euid
    missing = [name for name in PROGRAMS if which(name) is None]
    if euid != 0:
        raise ClusterTestError(
            f"needs root (it starts munged, slurmctld and slurmd; effective uid {euid})"
            + (f" and {', '.join(PACKAGES)} installed (missing: {' '.join(missing)})"
               if missing else "") + "; not run")
    if missing and which("apt-get") is None:
        raise ClusterTestError(f"needs apt-get to install {' and '.join(PACKAGES)} "
                               f"(missing programs: {' '.join(missing)}); not run")
    return bool(missing)


def install_packages(deadline: Deadline, log: Path) -> None:
    """``apt-get update`` then ``apt-get install slurm-wlm munge``, output in ``log``."""
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    with log.open("w") as out:
        for command in (["apt-get", "update"],
                        ["apt-get", "install", "-y", "--no-install-recommends", *PACKAGES]):
            say(" ".join(command))
            try:
                result = subprocess.run(command, stdout=out, stderr=subprocess.STDOUT, env=env,
                                        timeout=deadline.left(" ".join(command)))
            except subprocess.TimeoutExpired:
                deadline.left(" ".join(command))
                raise
            if result.returncode != 0:
                raise ClusterTestError(f"{' '.join(command)} failed (exit {result.returncode}); "
                                       f"see {log}")
    still = [name for name in PROGRAMS if shutil.which(name) is None]
    if still:
        raise ClusterTestError(f"after apt-get install, still missing: {' '.join(still)}")


# ----------------------------------------------------------------------------- node size

def machine_cpus() -> int:
    """CPUs this process may use (``nproc``, which would also obey OMP_NUM_THREADS: unset)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "OMP_THREAD_LIMIT")}
    return int(subprocess.run(["nproc"], capture_output=True, text=True, check=True,
                              env=env).stdout)


def machine_memory_mb() -> int:
    """Total memory in MB (the ``total`` column of ``free -m``)."""
    out = subprocess.run(["free", "-m"], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        if line.startswith("Mem:"):
            return int(line.split()[1])
    raise ClusterTestError(f"free -m printed no 'Mem:' line: {out!r}")


def profile_max_mem_mb(profile_file: Path) -> int:
    """The largest ``mem_mb`` the profile asks for (default or per rule)."""
    import yaml

    settings = yaml.safe_load(profile_file.read_text()) or {}
    values = [int((settings.get("default-resources") or {}).get("mem_mb", 0))]
    values += [int(res.get("mem_mb", 0)) for res in (settings.get("set-resources") or {}).values()]
    return max(values)


def free_ports(count: int) -> list[int]:
    """``count`` TCP ports free on localhost now."""
    sockets = []
    try:
        for _ in range(count):
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.bind(("127.0.0.1", 0))
            sockets.append(sock)
        return [sock.getsockname()[1] for sock in sockets]
    finally:
        for sock in sockets:
            sock.close()


# ----------------------------------------------------------------------------- the cluster

class ClusterFiles:
    """Where the private cluster keeps everything (all under ``base``)."""

    def __init__(self, base: Path) -> None:
        self.base = base
        self.conf = base / "slurm.conf"
        self.munge_dir = base / "munge"
        self.socket = self.munge_dir / "munge.socket"
        self.key = self.munge_dir / "munge.key"
        self.state = base / "state"
        self.spool = base / "spool"
        self.logs = base / "log"
        self.bin = base / "bin"

    def make(self) -> None:
        for folder in (self.munge_dir, self.state, self.spool, self.logs, self.bin):
            folder.mkdir(parents=True, exist_ok=True)
        # munged wants its socket folder and every parent traversable by all
        self.base.chmod(0o755)
        self.munge_dir.chmod(0o755)


def render_slurm_conf(files: ClusterFiles, node: str, cpus: int, memory_mb: int,
                      ports: Sequence[int], cluster: str = "pinnpce-test") -> str:
    """A one-node ``slurm.conf`` (SLURM 22.05) for this machine, everything under ``files``.

    No accounting database: ``AccountingStorageType=accounting_storage/none`` makes
    ``sacct`` fail ("accounting storage is disabled"), so the executor plugin is told to
    poll with ``squeue --states=all``, which sees finished jobs for ``MinJobAge`` seconds
    (one hour here; the plugin needs at least three status intervals). Memory is counted
    per core only (``CR_Core``): a request above ``RealMemory`` is still refused, but the
    profile's 16 GB requests for train/validate/baseline (sized for the paper config) do
    not run one at a time on a test node.
    """
    ctl_port, node_port = ports
    lines = [
        f"ClusterName={cluster}",
        f"SlurmctldHost={node}(127.0.0.1)",
        f"SlurmctldPort={ctl_port}",
        f"SlurmdPort={node_port}",
        "SlurmUser=root",
        "SlurmdUser=root",
        "AuthType=auth/munge",
        "CredType=cred/munge",
        f"AuthInfo=socket={files.socket}",
        f"StateSaveLocation={files.state}",
        f"SlurmdSpoolDir={files.spool}",
        f"SlurmctldPidFile={files.base / 'slurmctld.pid'}",
        f"SlurmdPidFile={files.base / 'slurmd.pid'}",
        f"SlurmctldLogFile={files.logs / 'slurmctld.log'}",
        f"SlurmdLogFile={files.logs / 'slurmd.log'}",
        "ProctrackType=proctrack/linuxproc",
        "TaskPlugin=task/none",
        "SelectType=select/cons_tres",
        "SelectTypeParameters=CR_Core",
        "JobAcctGatherType=jobacct_gather/none",
        "AccountingStorageType=accounting_storage/none",
        "JobCompType=jobcomp/none",
        "MpiDefault=none",
        "ReturnToService=2",
        "MinJobAge=3600",
        "SlurmdParameters=config_overrides",
        f"NodeName={node} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={memory_mb} State=UNKNOWN",
        f"PartitionName=test Nodes={node} Default=YES MaxTime=INFINITE State=UP",
    ]
    return "\n".join(lines) + "\n"


@dataclass
class Daemon:
    name: str
    process: subprocess.Popen[bytes]


class Cluster:
    """munged + slurmctld + slurmd of one test, started and stopped by pid."""

    def __init__(self, files: ClusterFiles, node: str, cpus: int, memory_mb: int) -> None:
        self.files = files
        self.node = node
        self.cpus = cpus
        self.memory_mb = memory_mb
        self.daemons: list[Daemon] = []

    @property
    def env(self) -> dict[str, str]:
        """The environment SLURM clients (and the jobs) need: ``SLURM_CONF``, and the
        ``srun`` wrapper first on ``PATH`` (:meth:`write_srun_wrapper`)."""
        return dict(os.environ, SLURM_CONF=str(self.files.conf),
                    PATH=f"{self.files.bin}{os.pathsep}{os.environ.get('PATH', '')}")

    def write_srun_wrapper(self) -> None:
        """``bin/srun``: the real srun with ``SLURM_CONF`` set again.

        Inside a job the executor plugin's job step removes every ``SLURM_*`` variable
        before it calls ``srun`` (snakemake-executor-plugin-slurm-jobstep), so an srun
        there looks for /etc/slurm/slurm.conf, which this private cluster does not
        write (the machine's own SLURM files stay untouched).
        """
        real = shutil.which("srun")
        if real is None:
            raise ClusterTestError("srun not found on PATH")
        wrapper = self.files.bin / "srun"
        wrapper.write_text(f"#!/bin/sh\nSLURM_CONF={self.files.conf} exec {real} \"$@\"\n")
        wrapper.chmod(0o755)

    def start(self, deadline: Deadline) -> None:
        self.files.make()
        self.files.key.write_bytes(os.urandom(1024))
        self.files.key.chmod(0o400)
        self.files.conf.write_text(render_slurm_conf(
            self.files, self.node, self.cpus, self.memory_mb, free_ports(2)))
        self.write_srun_wrapper()
        munge = self.files.munge_dir
        self._spawn("munged", ["munged", "--foreground", f"--socket={self.files.socket}",
                               f"--key-file={self.files.key}",
                               f"--pid-file={munge / 'munged.pid'}",
                               f"--seed-file={munge / 'munged.seed'}",
                               f"--log-file={self.files.logs / 'munged.log'}"])
        self._wait_for(lambda: self.files.socket.exists(), "munged's socket", deadline, 30)
        self._spawn("slurmctld", ["slurmctld", "-D", "-f", str(self.files.conf)])
        self._spawn("slurmd", ["slurmd", "-D", "-f", str(self.files.conf)])
        self._wait_for(self.node_idle, f"sinfo to show node {self.node} idle", deadline, 90)

    def _spawn(self, name: str, command: list[str]) -> None:
        out = (self.files.logs / f"{name}.out").open("wb")
        # own session: a Ctrl-C reaches this script, which stops the daemons in order
        process = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT,
                                   env=self.env, start_new_session=True)
        self.daemons.append(Daemon(name, process))

    def _wait_for(self, ready, what: str, deadline: Deadline, limit: float) -> None:
        give_up = time.monotonic() + limit
        while not ready():
            deadline.left(f"waiting for {what}")
            for daemon in self.daemons:
                if daemon.process.poll() is not None:
                    raise ClusterTestError(
                        f"{daemon.name} exited with status {daemon.process.returncode} while "
                        f"waiting for {what}; see {self.files.logs}")
            if time.monotonic() > give_up:
                raise ClusterTestError(f"no {what} after {limit:.0f} s; see {self.files.logs}")
            time.sleep(0.5)

    def run(self, *command: str, timeout: float = 30) -> str:
        """A SLURM client command's stdout (raises naming the command on failure)."""
        result = subprocess.run(list(command), capture_output=True, text=True, env=self.env,
                                timeout=timeout)
        if result.returncode != 0:
            raise ClusterTestError(f"{' '.join(command)} failed: {result.stderr.strip()}")
        return result.stdout

    def node_idle(self) -> bool:
        try:
            states = self.run("sinfo", "--noheader", "--Node", "--format=%T", timeout=10)
        except (ClusterTestError, subprocess.TimeoutExpired):
            return False
        return states.split() == ["idle"]

    def jobs(self) -> list[dict[str, str]]:
        """Every job slurmctld knows (finished ones for ``MinJobAge``): id, name, state, GRES."""
        out = self.run("squeue", "--noheader", "--states=all", "--format=%i|%j|%T|%b|%C|%m")
        keys = ("id", "name", "state", "gres", "cpus", "memory")
        return [dict(zip(keys, line.split("|"), strict=True))
                for line in out.splitlines() if line.strip()]

    def stop(self) -> list[str]:
        """Cancel every job, stop slurmd, slurmctld, munged by pid; returns what went wrong."""
        problems: list[str] = []
        if self.daemons and all(d.process.poll() is None for d in self.daemons):
            with contextlib.suppress(Exception):
                pending = [job["id"] for job in self.jobs()
                           if job["state"] in ("PENDING", "RUNNING", "CONFIGURING", "COMPLETING")]
                if pending:
                    self.run("scancel", *pending)
                    give_up = time.monotonic() + 30
                    while time.monotonic() < give_up and any(
                            job["state"] in ("RUNNING", "COMPLETING", "CONFIGURING")
                            for job in self.jobs()):
                        time.sleep(1)
        for daemon in reversed(self.daemons):
            if not stop_process(daemon.process):
                problems.append(f"{daemon.name} (pid {daemon.process.pid}) did not stop")
        stray = processes_using(str(self.files.conf), str(self.files.base))
        for pid in stray:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        if stray:
            problems.append(f"killed {len(stray)} stray job process(es): {stray}")
        self.daemons = []
        return problems


def stop_process(process: subprocess.Popen, grace: float = 15) -> bool:
    """SIGTERM, then SIGKILL after ``grace`` seconds; whether it is gone."""
    if process.poll() is not None:
        return True
    process.terminate()
    try:
        process.wait(timeout=grace)
        return True
    except subprocess.TimeoutExpired:
        process.kill()
    try:
        process.wait(timeout=5)
        return True
    except subprocess.TimeoutExpired:
        return False


def processes_using(*markers: str) -> list[int]:
    """Pids (not this one) whose environment or command line mentions one of ``markers``."""
    found = []
    wanted = [marker.encode() for marker in markers]
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            blob = (entry / "environ").read_bytes() + (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if any(marker in blob for marker in wanted):
            found.append(int(entry.name))
    return found


# ----------------------------------------------------------------------------- the two runs

def copy_tree(dest: Path) -> Path:
    """A clone of the repository's HEAD with the working tree's uncommitted changes on top."""
    subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(REPO), str(dest)],
                   check=True, capture_output=True)
    listing = subprocess.run(["git", "ls-files", "-z", "--modified", "--others",
                              "--exclude-standard"], cwd=REPO, check=True, capture_output=True)
    for rel in filter(None, listing.stdout.decode().split("\0")):
        source = REPO / rel
        if source.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, dest / rel)
        else:  # deleted in the working tree
            (dest / rel).unlink(missing_ok=True)
    return dest


def job_env(tree: Path, base: dict[str, str]) -> dict[str, str]:
    """One thread per job and the tree's own ``src`` first on ``PYTHONPATH`` (both runs)."""
    env = dict(base)
    env["PYTHONPATH"] = os.pathsep.join([str(tree / "src"),
                                         *filter(None, [env.get("PYTHONPATH")])])
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env[name] = "1"
    env["PYTHONHASHSEED"] = "0"
    env.pop("SNAKEMAKE_PROFILE", None)
    return env


def local_command() -> list[str]:
    return [sys.executable, "-m", "snakemake", "-j2", "--configfile", QUICK]


def slurm_command() -> list[str]:
    """The profile run, plus what a bare test cluster needs (documented in the README).

    ``--slurm-status-command squeue``: there is no accounting database, so ``sacct``
    fails; ``--slurm-init-seconds-before-status-checks 5``: the quick jobs take seconds
    to minutes, so the first status check comes after 5 s instead of 40 s (each later
    one 10 s later than the one before, until a job has finished).
    """
    return [sys.executable, "-m", "snakemake", "--profile", PROFILE, "--configfile", QUICK,
            "--slurm-status-command", "squeue",
            "--slurm-init-seconds-before-status-checks", "5"]


def start_run(name: str, command: list[str], tree: Path, env: dict[str, str],
              log: Path) -> subprocess.Popen[bytes]:
    say(f"{name} run: {' '.join(command[1:])}  (in {tree}, log {log})")
    out = log.open("wb")
    return subprocess.Popen(command, cwd=tree, env=env, stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True)


def wait_runs(runs: dict[str, subprocess.Popen[bytes]], logs: dict[str, Path],
              deadline: Deadline) -> dict[str, float]:
    """Wait for every run; the first failure stops the others. Returns each run's wall time."""
    started = time.monotonic()
    walls: dict[str, float] = {}
    while len(walls) < len(runs):
        deadline.left(f"waiting for the {' and '.join(n for n in runs if n not in walls)} run")
        for name, process in runs.items():
            if name in walls or process.poll() is None:
                continue
            walls[name] = time.monotonic() - started
            if process.returncode != 0:
                raise ClusterTestError(
                    f"the {name} run failed (snakemake exit {process.returncode}); last lines "
                    f"of {logs[name]}:\n{tail(logs[name])}")
            say(f"{name} run finished in {walls[name]:.0f} s")
        time.sleep(2)
    return walls


def tail(path: Path, lines: int = 40) -> str:
    with contextlib.suppress(OSError):
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    return ""


# ----------------------------------------------------------------------------- the checks

def result_files(tree: Path) -> set[str]:
    """Relative paths of every file under ``tree/results`` (what a run wrote)."""
    root = tree / "results"
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


def is_timing(key: str) -> bool:
    """A wall-clock metric or array name (``pinnpce.reporting.metric_kinds``)."""
    from pinnpce.reporting.metric_kinds import is_wall_clock

    return is_wall_clock(key)


def compare_metrics(one: dict[str, float], two: dict[str, float]) -> list[str]:
    """Differences between two merged ``metrics.json``: non-timing keys, then their values.

    Wall-clock metrics are left out of both (``pinnpce.reporting.metric_kinds``): some of
    them exist only where a measured time came out one way (``break_even_loops_<v>``).
    """
    from pinnpce.reporting.metric_kinds import deterministic_keys

    problems = []
    kept_one, kept_two = deterministic_keys(one), deterministic_keys(two)
    if kept_one != kept_two:
        problems.append(f"metric keys differ: only local {sorted(kept_one - kept_two)}, "
                        f"only SLURM {sorted(kept_two - kept_one)}")
    for key in sorted(kept_one & kept_two):
        a, b = one[key], two[key]
        same = a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)
        if not same:
            problems.append(f"metric {key}: local {a!r}, SLURM {b!r}")
    return problems


def compare_arrays(label: str, one: dict, two: dict) -> list[str]:
    """Bitwise differences between two name -> array maps, timing names left out."""
    import numpy as np

    problems = []
    if one.keys() != two.keys():
        problems.append(f"{label}: names differ: {sorted(one)} vs {sorted(two)}")
    for name in sorted(one.keys() & two.keys()):
        if is_timing(name):
            continue
        a, b = np.asarray(one[name]), np.asarray(two[name])
        if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
            problems.append(f"{label}:{name} differs (dtype {a.dtype}/{b.dtype}, shape "
                            f"{a.shape}/{b.shape})")
    return problems


#: artifact attributes that record how a run got to its result, not the result: the step a
#: training resumed from (``train_log.h5``; 0 for a run never interrupted). A run killed and
#: resumed ends with the same weights and datasets bitwise (compared), yet says where it
#: resumed, so the fault campaign's runs differ from the clean one there by design.
RUN_HISTORY_ATTRS = frozenset({"resumed_from_step"})


def compare_attrs(label: str, one: dict, two: dict) -> list[str]:
    """Differences between two artifacts' attributes (as canonical JSON), timing names and
    :data:`RUN_HISTORY_ATTRS` out."""
    from pinnpce.io import canonical_json

    return [f"{label}: attribute {name}: local {one.get(name)!r}, SLURM {two.get(name)!r}"
            for name in sorted(one.keys() | two.keys())
            if not is_timing(name) and name not in RUN_HISTORY_ATTRS
            and canonical_json(one.get(name)) != canonical_json(two.get(name))]


def compare_provenance(label: str, one: dict, two: dict, head: tuple[str, bool] | None
                       ) -> list[str]:
    """Same config hash and git state in both runs, and the repository's HEAD if known."""
    problems = []
    for key in ("config_sha256", "git_commit", "git_dirty"):
        if one.get(key) != two.get(key):
            problems.append(f"{label}: provenance {key}: local {one.get(key)!r}, "
                            f"SLURM {two.get(key)!r}")
    if head is not None and (two.get("git_commit"), two.get("git_dirty")) != head:
        problems.append(f"{label}: records commit {two.get('git_commit')} "
                        f"(dirty {two.get('git_dirty')}), the repository is at {head[0]} "
                        f"(dirty {head[1]})")
    return problems


def model_weights(path: Path) -> dict:
    """The state dict of a ``model.pt`` as numpy arrays."""
    import torch

    payload = torch.load(path, map_location="cpu", weights_only=True)
    state = payload.get("state_dict") if isinstance(payload, dict) else None
    if state is None:
        raise ClusterTestError(f"{path}: no 'state_dict' in the model file")
    return {name: tensor.numpy() for name, tensor in state.items()}


def repository_head() -> tuple[str, bool] | None:
    """(HEAD commit, dirty) of the repository under test, or None outside a git checkout."""
    def git(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(["git", "--no-optional-locks", *args], cwd=REPO,
                              capture_output=True, text=True, check=False)

    head = git("rev-parse", "--verify", "HEAD")
    if head.returncode != 0:
        return None
    status = git("status", "--porcelain", "--untracked-files=no")
    return head.stdout.strip(), bool(status.stdout.strip())


def compare_runs(local: Path, slurm: Path, head: tuple[str, bool] | None = None
                 ) -> tuple[list[str], int]:
    """Every difference between the two runs' files (module doc, step 5), and how many
    files were compared."""
    from pinnpce.io import read_json

    problems, compared = compare_files(local, slurm, head)
    metrics = "results/tables/metrics.json"
    problems += compare_metrics(read_json(local / metrics), read_json(slurm / metrics))
    return problems, compared + 1


def compare_files(local: Path, slurm: Path, head: tuple[str, bool] | None = None
                  ) -> tuple[list[str], int]:
    """:func:`compare_runs` less the merged metrics: the same files, none empty, every HDF5
    artifact and model file equal, the same provenance; and how many files were compared
    (also the check of a run of a few targets, ``benchmarks/fault_campaign.py``)."""
    import h5py

    from pinnpce.io import ArtifactError, read_artifact, read_provenance

    problems = []
    files_local, files_slurm = result_files(local), result_files(slurm)
    if files_local != files_slurm:
        problems.append(f"the runs wrote different files: only local "
                        f"{sorted(files_local - files_slurm)[:10]}, only SLURM "
                        f"{sorted(files_slurm - files_local)[:10]}")
    empty = sorted(f for f in files_slurm if (slurm / "results" / f).stat().st_size == 0
                   and not f.endswith(".log"))
    if empty:
        problems.append(f"empty files in the SLURM run: {empty[:10]}")
    compared = 0
    for rel in sorted(files_local & files_slurm):
        one, two = local / "results" / rel, slurm / "results" / rel
        if rel.endswith(".h5"):
            with h5py.File(one, "r") as h5:
                kind = h5.attrs.get("pinnpce_kind", b"")
            kind = kind.decode() if isinstance(kind, bytes) else str(kind)
            a, b = read_artifact(one, kind), read_artifact(two, kind)
            problems += compare_arrays(rel, a.datasets, b.datasets)
            problems += compare_attrs(rel, a.attrs, b.attrs)
        elif rel.endswith(".pt"):
            problems += compare_arrays(rel, model_weights(one), model_weights(two))
        else:
            continue
        try:
            records = read_provenance(one), read_provenance(two)
        except ArtifactError as error:
            problems.append(str(error))
        else:
            problems += compare_provenance(rel, *records, head)
        compared += 1
    return problems, compared


def check_jobs(jobs: list[dict[str, str]], expected: int) -> list[str]:
    """Every SLURM job completed, none asked for a GPU, as many as Snakemake submitted."""
    problems = []
    if len(jobs) != expected:
        problems.append(f"slurmctld knows {len(jobs)} jobs, Snakemake submitted {expected}")
    bad = [f"{j['id']}:{j['state']}" for j in jobs if j["state"] != "COMPLETED"]
    if bad:
        problems.append(f"jobs not COMPLETED: {bad}")
    gpu = [j["id"] for j in jobs if "gpu" in j["gres"].lower()]
    if gpu:
        problems.append(f"jobs that asked for a GPU under the CPU profile: {gpu}")
    return problems


def submitted_jobs(log: Path) -> int:
    """How many jobs the SLURM run's Snakemake log says it submitted to SLURM."""
    return sum("Job " in line and "has been submitted with SLURM jobid" in line
               for line in log.read_text(errors="replace").splitlines())


def nothing_to_do(tree: Path, env: dict[str, str], deadline: Deadline) -> bool:
    result = subprocess.run([sys.executable, "-m", "snakemake", "-n", "--configfile", QUICK],
                            cwd=tree, env=env, capture_output=True, text=True,
                            timeout=min(300, deadline.left("snakemake -n")))
    return result.returncode == 0 and "Nothing to be done" in result.stdout + result.stderr


# ----------------------------------------------------------------------------- main

@contextlib.contextmanager
def signals_raise() -> Iterator[None]:
    """SIGINT/SIGTERM/SIGHUP raise :class:`Interrupted`, so the cleanup still runs."""

    def handler(signum, frame):
        raise Interrupted(f"stopped by {signal.Signals(signum).name}")

    previous = {sig: signal.signal(sig, handler)
                for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timeout", type=float,
                        default=float(os.environ.get("TEST_CLUSTER_TIMEOUT", 2400)),
                        help="overall limit in seconds, cleanup included (default 2400: "
                             "about twice the slowest run measured, 1017 s at load 9-15)")
    parser.add_argument("--local-run", type=Path, default=None,
                        help="a tree holding a finished local quick run (results/) of the same "
                             "commit to compare with, instead of running one")
    parser.add_argument("--keep", action="store_true",
                        help="keep the temporary folder (copies, logs) also on success")
    args = parser.parse_args(argv)
    deadline = Deadline(args.timeout)
    base: Path | None = None
    cluster: Cluster | None = None
    runs: dict[str, subprocess.Popen[bytes]] = {}
    status, failed = 0, False
    with signals_raise():
        try:
            needs_install = preflight()
            base = Path(tempfile.mkdtemp(prefix="pinnpce-slurm-"))
            base.chmod(0o755)  # munged: every folder above its socket traversable by all
            files = ClusterFiles(base / "cluster")
            files.make()
            if needs_install:
                install_packages(deadline, files.logs / "apt-get.log")
            cpus, memory = machine_cpus(), machine_memory_mb() - MEMORY_MARGIN_MB
            wanted = profile_max_mem_mb(REPO / PROFILE / "config.yaml")
            if memory < wanted:
                raise ClusterTestError(f"{PROFILE} asks for up to {wanted} MB per job but this "
                                       f"machine offers {memory} MB to SLURM; not run")
            node = socket.gethostname().split(".")[0]
            say(f"one-node cluster {node}: {cpus} CPUs, {memory} MB, in {files.base}")
            cluster = Cluster(files, node, cpus, memory)
            cluster.start(deadline)
            say(f"sinfo: node {node} idle after {deadline.elapsed():.0f} s")
            logs = {"SLURM": base / "slurm-run.log"}
            head = repository_head()  # what the copies are made from (HEAD may move later)
            trees = {"SLURM": copy_tree(base / "slurm-tree")}
            if args.local_run is None:
                logs["local"] = base / "local-run.log"
                trees["local"] = copy_tree(base / "local-tree")
                runs["local"] = start_run("local", local_command(), trees["local"],
                                          job_env(trees["local"], os.environ), logs["local"])
            else:
                trees["local"] = args.local_run.resolve()
            runs["SLURM"] = start_run("SLURM", slurm_command(), trees["SLURM"],
                                      job_env(trees["SLURM"], cluster.env), logs["SLURM"])
            wait_runs(runs, logs, deadline)
            problems = check_jobs(cluster.jobs(), submitted_jobs(logs["SLURM"]))
            if not nothing_to_do(trees["SLURM"], job_env(trees["SLURM"], os.environ),
                                 deadline):
                problems.append("snakemake -n in the SLURM tree still has jobs to run")
            differences, compared = compare_runs(trees["local"], trees["SLURM"], head)
            problems += differences
            if problems:
                raise ClusterTestError("the SLURM run differs from the local run:\n  "
                                       + "\n  ".join(problems))
            say(f"PASS: {len(cluster.jobs())} sbatch jobs completed (no GPU asked for); "
                f"{len(result_files(trees['SLURM']))} files as in the local run; {compared} "
                f"artifacts equal to the local run's (HDF5 datasets and attributes, model "
                f"weights bitwise; metrics exactly; timings aside) with the same provenance; "
                f"{deadline.elapsed():.0f} s in all")
        except ClusterTestError as error:
            failed = True
            status = 124 if isinstance(error, Timeout) else 1
            say(f"FAIL: {error}")
        except Exception as error:  # an unexpected error still stops the daemons
            failed = True
            status = 1
            say(f"FAIL: {type(error).__name__}: {error}")
        finally:
            for process in runs.values():
                stop_process(process, grace=20)
            if cluster is not None:
                for problem in cluster.stop():
                    say(f"cleanup: {problem}")
            if base is not None:
                shutil.rmtree(base / "cluster" / "state", ignore_errors=True)
                shutil.rmtree(base / "cluster" / "spool", ignore_errors=True)
                shutil.rmtree(base / "cluster" / "munge", ignore_errors=True)
                if failed or args.keep:
                    say(f"kept {base} (copies and logs)")
                else:
                    shutil.rmtree(base, ignore_errors=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
