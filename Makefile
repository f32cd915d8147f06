# The two commands of the README: `make repro` (the main job) and `make test`.
# Each creates/updates the local virtual environment .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
PROFILE ?=
export DVC_NO_ANALYTICS := 1
export PATH := $(abspath $(BIN)):$(PATH)

.PHONY: repro test lint bench install experiment experiments-report

$(BIN)/.installed: pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

install: $(BIN)/.installed

## make repro [PROFILE=tiny|paper]: run every DVC stage (default: the CPU profile in params.yaml)
repro: install
	@if [ -n "$(PROFILE)" ]; then $(BIN)/python -m latentcgan.config apply profiles/$(PROFILE).yaml; fi
	$(BIN)/dvc repro

## make test: the test suite (tiny sizes, CPU)
test: install
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: install
	$(BIN)/python benchmarks/collision.py

## make experiment NAME=hn10 SET="-S train.hardneg_every=10" [QUEUE=1]: one training experiment on
## the short evaluation path (train@full + evaluate@full) as a DVC experiment, in a temporary copy
## of the workspace (QUEUE=1: queued instead; run the queue with `dvc queue start -j 2`). Then
## `make experiments-report` adds it to reports/experiments.{json,md}.
experiment: install
	@test -n "$(NAME)" || { echo "error: NAME=... is required (the experiment's name)"; exit 2; }
	$(BIN)/dvc exp run $(if $(QUEUE),--queue,--temp) -n $(NAME) $(SET) evaluate@full

experiments-report: install
	$(BIN)/python -m latentcgan.experiments.sweeps
