# Fresh-machine entry points: `make demo` and `make test` (see README.md).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lint install bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/vicopt demo problems/paper_1d.yaml -o out
	$(BIN)/vicopt compare problems/paper_1d.yaml -o out/compare
	$(BIN)/vicopt solve problems/paper_1d.yaml --storage v4 --quiet -o out/offline_v4.csv
	$(BIN)/vicopt check problems/paper_1d.yaml out/offline_v4.csv --storage v4
	$(BIN)/vicopt simulate problems/needle_insertion.yaml --method all -o out/needle
	$(BIN)/vicopt export problems/paper_1d.yaml out/offline_v4.csv --format json -o out/offline_v4_export.json

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/python -m ruff check .
	$(BIN)/python -m mypy

bench: $(STAMP)
	$(BIN)/python benchmarks/problem_load.py
	$(BIN)/python benchmarks/continuous_filters.py --count 300
	$(BIN)/python benchmarks/filters.py
	$(BIN)/python benchmarks/sampled.py
	$(BIN)/python benchmarks/solve.py
	$(BIN)/python benchmarks/simulate.py
	$(BIN)/python benchmarks/sweep.py
	$(BIN)/python benchmarks/hostile_limits.py

clean:
	rm -rf out .pytest_cache
