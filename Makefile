# The two commands of the README: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test lint install install-test install-dev bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

install: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .

install-test: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'

install-dev: $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test,dev]'

demo: install
	$(BIN)/ambicap demo

test: install-test
	$(BIN)/python -m pytest -q

# ruff (lint and format) over the whole tree, mypy on the typed packages (pyproject.toml).
lint: install-dev
	$(BIN)/ruff check ambicap benchmarks tests
	$(BIN)/ruff format --check ambicap benchmarks tests
	$(BIN)/mypy

bench: install
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	$(BIN)/python -m benchmarks.bench_kinematics

clean:
	rm -rf $(VENV) ambicap-demo .pytest_cache
