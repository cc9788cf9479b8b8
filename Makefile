# `make run` and `make test` each build .venv on first use, then run.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.installed-bench
CONFIG ?= configs/paper_case_study.yaml

# Everything Prefect, rerun and Dask need to stay local and offline.
export PREFECT_HOME := $(CURDIR)/.prefect
export DO_NOT_TRACK := 1
export PREFECT_SERVER_ANALYTICS_ENABLED := false
export PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS := 120
export PREFECT_LOGGING_LEVEL ?= WARNING
export RERUN_ANALYTICS := 0
export MPLBACKEND := Agg

.PHONY: run test lint format bench bench-full ui picture clean mutation server-status server-stop

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# The suite and the full benchmarks also need the routing peers (OR-Tools, PyVRP): the [bench] extra.
$(BENCH_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,bench]'
	touch $(BENCH_STAMP)

# The case study end to end: trials, labels, A and b, the plan, its execution, recordings, figures.
run: $(STAMP)
	$(BIN)/capreq run $(CONFIG)

# The lint (ruff and mypy), then the whole suite with the [bench] extra (the peer test needs it);
# CI runs exactly this. -ra (pyproject's addopts) names every skipped test and its reason.
test: lint $(BENCH_STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

format: $(STAMP)
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

# A smoke run of the benchmarks (about a minute): small options, numbers into data/bench-smoke/,
# so the recorded data/bench/ stays as the docs quote it. `bench pipeline` needs full case-study
# runs, so only bench-full runs it.
SMOKE := data/bench-smoke
bench: $(STAMP)
	$(BIN)/capreq bench learn --cases 0-1 --naive-cases 0 --repeats 1 --no-memory --no-negatives --out $(SMOKE)/learn.json
	$(BIN)/capreq bench sim --n-trials 10 --no-sweep --out $(SMOKE)/sim.json
	$(BIN)/capreq bench allocate --seeds 1 --sizes 5 --time-limit 5 --out $(SMOKE)/allocate.json

# Every benchmark as recorded, each printing its table and writing data/bench/<name>.json
# (docs/benchmarks.md; about an hour on a quiet 2-core machine; the peers are the [bench] extra).
bench-full: $(BENCH_STAMP)
	$(BIN)/capreq bench learn
	$(BIN)/capreq bench sim
	$(BIN)/capreq bench allocate --sizes 10,20,50 --seeds 1 --time-limit 30 --formulations strong --peers ortools,pyvrp --peer-sizes 20,50
	$(BIN)/capreq bench pipeline
	$(BIN)/capreq bench active --cases 0-7 --seeds 1 --max-per-task 250
	$(BIN)/capreq bench uncertainty

# Mutation testing of every module that decides a result (tests/mutation.py MODULES), one module at
# a time (CPU-heavy: hours for all of them; `make mutation MUTATE="labels rules"` runs some); kill
# rates and survivors to data/bench/mutation.json (docs/development.md).
MUTATE ?=
mutation: $(STAMP)
	rm -rf mutants
	$(BIN)/python -m tests.mutation $(MUTATE)

# The Prefect UI on this project's runs (.prefect/), offline, at http://127.0.0.1:4200.
ui: $(STAMP)
	$(BIN)/capreq ui

# The README's picture: the case study's plan map, redrawn from a `make run`.
picture: $(STAMP)
	test -f data/paper_case_study/allocation_report.json || $(MAKE) run
	$(BIN)/capreq figures data/paper_case_study --config $(CONFIG)
	cp data/paper_case_study/report/plan_map.png docs/img/plan_map.png

# The project's Prefect server (started by the first `capreq run`, stopped after 30 idle minutes).
server-status: $(STAMP)
	$(BIN)/capreq server status

server-stop: $(STAMP)
	$(BIN)/capreq server stop

# The server goes first: its database is in .prefect.
clean:
	if test -x $(BIN)/capreq; then $(BIN)/capreq server stop; fi
	rm -rf $(VENV) .prefect .pytest_cache .mypy_cache
