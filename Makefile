# The two commands of the README do all the set-up: `make run` and `make test`.
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
PIPELINE ?= pipelines/village.toml
OUT    ?= runs/village
ARGS   ?=
# pytest-xdist workers for `make test` (logical: one per logical CPU; 0 runs in this process).
JOBS   ?= logical

.PHONY: run test test-all lint bench table1 install clean

$(BIN)/vcc: pyproject.toml
	@command -v $(PYTHON) >/dev/null || { echo "need $(PYTHON) (set PYTHON=/path/to/python3.11)"; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[all,test,robots,dev]'
	@touch $(BIN)/vcc

install: $(BIN)/vcc

## Run the default pipeline (Village) into $(OUT).
run: $(BIN)/vcc
	$(BIN)/vcc run $(PIPELINE) --out $(OUT) $(ARGS)

## Run the fast test suite.
test: $(BIN)/vcc
	$(BIN)/python -m pytest -q -n $(JOBS) $(ARGS)

## The quality gate: ruff (lint and format), mypy on the core, import-linter contracts.
lint: $(BIN)/vcc
	bash .ci/quality

## Run every test, the slow end-to-end ones included.
test-all: $(BIN)/vcc
	$(BIN)/python -m pytest -q -n $(JOBS) -m "slow or not slow" $(ARGS)

bench: $(BIN)/vcc
	$(BIN)/python benchmarks/bench_visibility.py
	$(BIN)/python benchmarks/bench_village.py

## VCC against IOS on the paper's four scenes, into docs/results.md (hours on 2 cores;
## ARGS="--tiny --envs village" for a run of seconds).
table1: $(BIN)/vcc
	$(BIN)/python benchmarks/table1.py $(ARGS)

clean:
	rm -rf $(VENV) runs .pytest_cache *.egg-info
