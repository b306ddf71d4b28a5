# Two entry points: `make reproduce` and `make test`. Each creates .venv when missing,
# from the lock: torch first (requirements-torch.txt, the CPU wheel), then every other
# package at its locked version with its hash checked (requirements-lock.txt), then this
# package itself without dependencies. Never `pip -U`. Refresh the lock: `make lock`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
CORES  ?= 2
# Memory cap of `make reproduce` (sum of the jobs' declared mem_mb running at once).
MEM_MB ?= 16000
LOCK   := requirements-lock.txt
TORCH  := requirements-torch.txt
# Extra pip options for torch only, e.g. --index-url https://download.pytorch.org/whl/cpu
TORCH_PIP_ARGS ?=
# pip-tools for `make lock`, in its own environment (not part of the locked set).
LOCK_VENV := .venv-lock
PIP_TOOLS := pip-tools==7.5.3
CONDA_ENV := workflow/envs/pinnpce.yaml

.PHONY: reproduce test test-cluster lint venv lock clean-results

$(BIN)/activate: $(LOCK) $(TORCH) pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --no-compile --no-deps -r $(TORCH) $(TORCH_PIP_ARGS)
	$(BIN)/pip install --quiet --no-compile --require-hashes -r $(LOCK)
	$(BIN)/pip install --quiet --no-compile --no-deps --no-build-isolation -e .
	@# Bytecode for every installed module, on all cores (pip compiles on one): without it,
	@# a machine with PYTHONDONTWRITEBYTECODE set recompiles torch and scipy at every import.
	@# A file that does not compile (torch ships a Python-3.12-only test fixture) is skipped, as
	@# pip skips it.
	@$(BIN)/python -m compileall -q -j 0 "$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_path("purelib"))')" > /dev/null || true
	$(BIN)/pip check
	@$(BIN)/python -c "import torch; print('venv: torch', torch.__version__)"
	touch $@

venv: $(BIN)/activate

reproduce: venv
	. $(BIN)/activate && snakemake -j$(CORES) --resources mem_mb=$(MEM_MB) --profile profiles/default

# The whole suite as two pytest sessions side by side (tests/run_suite.py): the tests that
# read the shared quick run (-m quick_run) and, at nice 19, the rest in two pytest-xdist
# workers, which fill the cores the quick run leaves idle.
test: venv lint
	. $(BIN)/activate && python tests/run_suite.py

# ruff, import layering, Snakefile formatting and Snakemake's own linter.
lint: venv
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/lint-imports
	$(BIN)/snakefmt --check Snakefile workflow/rules
	. $(BIN)/activate && snakemake --lint

# The quick workflow through a real one-node SLURM (installs slurm-wlm and munge with
# apt-get; needs root), checked against a local run: tests/cluster/run_slurm_cluster.py.
test-cluster: venv
	$(BIN)/python tests/cluster/run_slurm_cluster.py

# Re-resolve the lock from pyproject.toml: existing pins are kept where they still fit;
# `make lock UPGRADE=1` moves every package to its newest allowed version. Then rebuild
# the venv (rm -rf .venv; make venv), run `make test` and commit both files.
lock:
	test -x $(LOCK_VENV)/bin/pip-compile || \
	    ($(PYTHON) -m venv $(LOCK_VENV) && $(LOCK_VENV)/bin/pip install --quiet $(PIP_TOOLS))
	CUSTOM_COMPILE_COMMAND="make lock" $(LOCK_VENV)/bin/pip-compile --quiet --generate-hashes \
	    --extra test --extra slurm --strip-extras --no-emit-index-url --no-emit-find-links \
	    --unsafe-package torch --unsafe-package pip --unsafe-package distribute \
	    $(if $(UPGRADE),--upgrade) -c $(TORCH) -o $(LOCK) pyproject.toml
	$(PYTHON) workflow/envs/conda_env_from_lock.py $(LOCK) $(TORCH) $(CONDA_ENV)

clean-results:
	rm -rf results/*/ results/figures results/tables results/logs results/benchmarks
