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
	$(BIN)/python -m pytest -n 2 -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q -m "not slow"

# The batch benchmark runs the full pipeline on COBRA_BENCH_BATCH_MAPS generated maps (4 here, minutes);
# `make bench-batch` runs the issue's 50 maps with 1 and 2 workers and Dask (hours at today's plan times).
# `make bench` writes bench-results.json and the tables to docs/BENCHMARKS.md; `--only` runs (bench-batch)
# write a sibling page, docs/BENCHMARKS-<names>.md (benchmarks/run.py).
bench: $(STAMP)
	COBRA_BENCH_BATCH_MAPS=$${COBRA_BENCH_BATCH_MAPS:-4} $(BIN)/python -m benchmarks.run

bench-batch: $(STAMP)
	COBRA_BENCH_BATCH_MAPS=50 $(BIN)/python -m benchmarks.run --only batch

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf out .pytest_cache bench-results.json
