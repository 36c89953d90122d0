# Quick start: `make demo` and `make test`. Everything installs itself into .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
MAP ?= maps/narrow_corridor.yaml

.PHONY: install demo test test-fast bench bench-batch lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/cobra plan $(MAP) --out out/demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -n 2 -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q -m "not slow"

# The batch benchmark runs the full pipeline on COBRA_BENCH_BATCH_MAPS held-out generated maps (4 here,
# 2 runs each, minutes); `make bench-batch` runs 50 x 3 runs, then the scaling batches with 1, 2, 2, 1
# workers and Dask (hours at today's plan times). Knobs: benchmarks/bench_batch.py.
# `make bench` writes bench-results.json and the tables to docs/BENCHMARKS.md; `--only` runs (bench-batch)
# write a sibling page, docs/BENCHMARKS-<names>.md (benchmarks/run.py).
bench: $(STAMP)
	COBRA_BENCH_BATCH_MAPS=$${COBRA_BENCH_BATCH_MAPS:-4} $(BIN)/python -m benchmarks.run

bench-batch: $(STAMP)
	COBRA_BENCH_BATCH_MAPS=50 $(BIN)/python -m benchmarks.run --only batch

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports

clean:
	rm -rf out .pytest_cache bench-results.json
