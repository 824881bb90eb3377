# Quickstart: `make run` (set up + the main job) and `make test` (set up + the whole test suite).
# Edit-test loop: `make test-fast` runs pytest without the tests marked `slow` (network training,
# SB3, Ray, the paper reproductions, compare runs); `make test` still runs everything.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BENCH_VENV := .venv-bench
BENCH_STAMP := $(BENCH_VENV)/.installed

.PHONY: run test test-fast docs bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 10), "Python 3.10+ is required"'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# torch first, pinned: a bare requirement would pull a multi-GB CUDA build here.
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

## run: set up and run the main job (apprenticeship learning on the paper's 128 x 128 gridworld)
run: $(STAMP)
	$(BIN)/apprenticeship learn --out runs/gridworld

## test: set up and run the whole suite: pytest (exit code 5, "no tests", is an error; its
## tests/test_docs.py builds the documentation site with warnings as errors, executing the
## gallery), the import-linter layer contracts of pyproject.toml, ruff, mypy
test: $(STAMP)
	$(BIN)/python -m pytest
	$(BIN)/lint-imports --no-cache
	$(BIN)/ruff check src tests benchmarks scripts examples docs
	$(BIN)/ruff format --check src tests benchmarks scripts examples docs
	$(BIN)/mypy

## test-fast: the fast tier for the edit-test loop: pytest -m "not slow" (no ruff, mypy, lint)
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

## docs: build the documentation site (Sphinx; the gallery's examples run) into docs/_build/html,
## warnings as errors; offline (intersphinx reads docs/_inventories/)
docs: $(STAMP)
	$(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

$(BENCH_STAMP): pyproject.toml
	$(PYTHON) -m venv $(BENCH_VENV)
	$(BENCH_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(BENCH_VENV)/bin/python -m pip install --quiet -e . pymdptoolbox
	touch $(BENCH_STAMP)

## bench: planning/feature-expectation benchmark against pymdptoolbox (its own virtualenv)
bench: $(BENCH_STAMP)
	$(BENCH_VENV)/bin/python benchmarks/bench_planning.py

clean:
	rm -rf $(VENV) $(BENCH_VENV) docs/_build docs/auto_examples
