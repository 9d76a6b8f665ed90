# scabench - see README.md. `make help` lists the targets.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export HYPOTHESIS_PROFILE ?= $(if $(CI),ci,dev)

.DEFAULT_GOAL := help
.PHONY: help setup test test-slow lint report bench bench-check bench-check-quick bench-baseline bench-record package-check clean

help: ## List the targets
	@grep -hE '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*?## "}; {printf "  \033[36m%-15s\033[0m %s\n", $$1, $$2}'

$(STAMP): pyproject.toml requirements.lock
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c requirements.lock -e '.[dev]'
	@touch $(STAMP)

setup: $(STAMP) ## Create .venv and install the project with its dev extras (idempotent)

test: setup ## Run the test suite (excludes slow oracle sweeps and benchmarks)
	$(BIN)/python -m pytest -q -m "not slow" --ignore=tests/benchmarks

test-slow: setup ## Run the slow oracle sweeps (2000 pairs per pair type)
	$(BIN)/python -m pytest -q -m slow --ignore=tests/benchmarks

lint: setup ## Lint with ruff
	$(BIN)/ruff check reference_impl scabench tests

report: setup ## Run the default suite and write reports/latest/
	$(BIN)/scabench run --out reports --name latest --resume $(if $(wildcard .benchmarks/check.json),--benchmarks .benchmarks/check.json) $(if $(wildcard tests/benchmarks/history.jsonl),--history tests/benchmarks/history.jsonl)

bench: setup ## Run the pytest-benchmark benchmarks and write JSON to .benchmarks/
	$(BIN)/python -m pytest -q tests/benchmarks --benchmark-enable --benchmark-json=.benchmarks/latest.json

bench-check: setup ## Run the benchmarks and fail if a kernel/coal ratio worsened by >25% vs the baseline
	$(BIN)/python -m scabench.perf.benchcheck check --json .benchmarks/check.json

bench-check-quick: setup ## The quick check CI runs after the tests (smaller batches, fewer rounds)
	$(BIN)/python -m scabench.perf.benchcheck check --quick --retries 4

bench-baseline: setup ## Refresh tests/benchmarks/baseline.json (full and quick ratios) on purpose
	$(BIN)/python -m scabench.perf.benchcheck baseline --json .benchmarks/check.json
	$(BIN)/python -m scabench.perf.benchcheck baseline --quick

bench-record: setup ## Append the newest benchmark run (.benchmarks/check.json, else latest.json) to tests/benchmarks/history.jsonl
	$(BIN)/python -m scabench.perf.history record --json $(firstword $(wildcard .benchmarks/check.json .benchmarks/latest.json) .benchmarks/check.json)

package-check: ## Build the wheel, install it into fresh venvs and use it from outside the checkout (as CI does)
	.ci/run package

clean: ## Remove caches (keeps .venv)
	rm -rf .pytest_cache .hypothesis .ruff_cache .benchmarks
