# `make run` and `make test` each build .venv on first use, then run.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CONFIG ?= configs/paper_case_study.yaml

# Everything Prefect, rerun and Dask need to stay local and offline.
export PREFECT_HOME := $(CURDIR)/.prefect
export DO_NOT_TRACK := 1
export PREFECT_SERVER_ANALYTICS_ENABLED := false
export PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS := 120
export PREFECT_LOGGING_LEVEL ?= WARNING
export RERUN_ANALYTICS := 0
export MPLBACKEND := Agg

.PHONY: run test bench lint clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/capreq run $(CONFIG)

test: $(STAMP)
	$(BIN)/python -m pytest -q

# Every benchmark, each printing its table and writing data/bench/<name>.json.
bench: $(STAMP)
	$(BIN)/capreq bench learn
	$(BIN)/capreq bench sim
	$(BIN)/capreq bench allocate --quick
	$(BIN)/capreq bench pipeline

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .prefect .pytest_cache
