# maeact developer entry points. Every target bootstraps .venv when it is missing.
PY      ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: setup quickstart test test-fast lint bench clean

$(STAMP): pyproject.toml
	@bash scripts/check_system_deps.sh
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q -e ".[dev,lerobot]"
	@touch $(STAMP)

setup: $(STAMP)

quickstart: $(STAMP)
	$(BIN)/maeact quickstart

test: $(STAMP)
	$(BIN)/python -m pytest tests -n auto --maxprocesses=4 --dist worksteal --durations=15

test-fast: $(STAMP)
	$(BIN)/python -m pytest tests -m "not simulation" -n auto --maxprocesses=4 --dist worksteal --durations=10

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/python -m bench.collect
	$(BIN)/python -m bench.policy

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
