# The two commands of the README: `make repro` (the main job) and `make test`.
# Each creates/updates the local virtual environment .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
PROFILE ?=
export DVC_NO_ANALYTICS := 1
export PATH := $(abspath $(BIN)):$(PATH)

.PHONY: repro test lint bench install train-ddp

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

## make train-ddp NPROC=2 VARIANT=full [TORCHRUN='--nnodes 2 --nproc_per_node 8 --rdzv_backend c10d
## --rdzv_endpoint HOST:29400 --rdzv_id JOB']: the train@VARIANT stage as data-parallel training
## under torchrun (gloo on CPU, NCCL with train.device cuda/auto), then recorded in dvc.lock
NPROC ?= 2
VARIANT ?= full
TORCHRUN ?= --standalone --nproc_per_node $(NPROC)
train-ddp: install
	$(BIN)/dvc repro conditions collect
	PYTHONPATH=src $(BIN)/torchrun $(TORCHRUN) pipeline/train.py $(VARIANT)
	$(BIN)/dvc commit -f train@$(VARIANT)

## make test: the test suite (tiny sizes, CPU)
test: install
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: install
	$(BIN)/python benchmarks/collision.py
