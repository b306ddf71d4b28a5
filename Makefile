# Two entry points: `make reproduce` and `make test`. Each creates .venv when missing.
# torch==2.13.0 is installed first (the CPU wheel on disk); never `pip -U`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
CORES  ?= 2

.PHONY: reproduce test lint venv clean-results

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[test]"

venv: $(BIN)/activate

reproduce: venv
	. $(BIN)/activate && snakemake -j$(CORES) --profile profiles/default

test: venv
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/lint-imports
	. $(BIN)/activate && pytest -q --timeout=900

lint: venv
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/lint-imports

clean-results:
	rm -rf results/*/ results/figures results/tables results/logs results/benchmarks
