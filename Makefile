# The two commands of the README: `make repro` (the main job) and `make test`.
# Each creates/updates the local virtual environment .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
PROFILE ?=
export DVC_NO_ANALYTICS := 1
export PATH := $(abspath $(BIN)):$(PATH)

.PHONY: repro pipeline test lint bench install experiment experiments-report system-packages screenshots plots train-ddp

# Debian packages the product needs: Mesa's EGL and software rasteriser, for MuJoCo's off-screen
# render of the scene figure (src/latentcgan/world/render.py). Installed when missing and root.
APT_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri

$(BIN)/.installed: pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

# $(call apt_ensure,PACKAGES,WHAT): install the Debian packages that are missing (as root), or
# say which to install
apt_ensure = @command -v dpkg >/dev/null || exit 0; \
	missing=$$(for p in $(1); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	[ -z "$$missing" ] && exit 0; \
	if [ "$$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq $$missing; \
	else echo "note: run 'sudo apt-get install $$missing' for $(2)"; fi

system-packages:
	$(call apt_ensure,$(APT_PACKAGES),off-screen scene renders)

install: system-packages $(BIN)/.installed

## make repro [JOBS=2]: run every stale DVC stage in this checkout with params.yaml (the CPU
## profile): the data stages, the train@<variant> stages JOBS at a time (one core each,
## src/latentcgan/experiments/parallel_train.py), then the other stages JOBS at a time in
## dependency order (parallel_stages.py), each recorded in dvc.lock by `dvc commit` as `dvc repro`
## records it; a last `dvc repro` finds nothing left to do.
## make repro PROFILE=tiny|quick|paper: the same in the profile's own workspace .profiles/<name>/
## (profile_workspace.py); this checkout's models/, reports/, metrics/, dvc.lock and params.yaml
## stay as they are. The report: .profiles/<name>/reports/REPORT.md (printed at the end).
JOBS ?= 2
repro: install
ifeq ($(PROFILE),)
	@$(MAKE) --no-print-directory pipeline
else
	PYTHONPATH=src $(BIN)/python -m latentcgan.experiments.profile_workspace prepare $(PROFILE)
	@$(MAKE) --no-print-directory -C .profiles/$(PROFILE) pipeline VENV=$(abspath $(VENV))
	@PYTHONPATH=src $(BIN)/python -m latentcgan.experiments.profile_workspace report $(PROFILE)
endif

pipeline:
	$(BIN)/dvc repro conditions collect path_targets
	PYTHONPATH=src $(BIN)/python -m latentcgan.experiments.parallel_train --jobs $(JOBS)
	PYTHONPATH=src $(BIN)/python -m latentcgan.experiments.parallel_stages --jobs $(JOBS)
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

## make test [TEST_JOBS=2]: the test suite (tiny sizes, CPU) on TEST_JOBS pytest-xdist workers;
## --dist loadgroup keeps the tests of one xdist_group (the tiny pipeline's) on one worker and
## hands that group out first. TEST_JOBS=0: in this process, one test at a time
TEST_JOBS ?= 2
test: install
	$(BIN)/python -m pytest -n $(TEST_JOBS) --dist loadgroup

lint: install
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: install
	$(BIN)/python benchmarks/collision.py

## make experiment NAME=hn10 SET="-S train.hardneg_every=10" [VARIANT=full] [QUEUE=1]: one training
## experiment on the short evaluation path (train@VARIANT + evaluate@VARIANT + curves@VARIANT, the
## K = 16 candidates' dense success, and what they need)
## as a DVC experiment, in a temporary copy of the workspace (QUEUE=1: queued instead; run the
## queue with `dvc queue start -j 2`). VARIANT=flow_pathdistill with SET="-S
## variants.flow_pathdistill.KEY=…" or "-S path_targets.KEY=…": an experiment on the flow
## variant (its targets stage reruns first when they change). Then `make experiments-report`
## adds it to reports/experiments.{json,md}.
EXPERIMENT_VARIANT = $(VARIANT)
experiment: install
	@test -n "$(NAME)" || { echo "error: NAME=... is required (the experiment's name)"; exit 2; }
	$(BIN)/python -m latentcgan.experiments.sweeps --check-cache --variant $(EXPERIMENT_VARIANT)
	$(BIN)/dvc exp run $(if $(QUEUE),--queue,--temp) -n $(NAME) $(SET) evaluate@$(EXPERIMENT_VARIANT) curves@$(EXPERIMENT_VARIANT)

experiments-report: install
	$(BIN)/python -m latentcgan.experiments.sweeps

## make screenshots: the Rerun viewer, headless, on an exported trajectory, an evaluated episode
## and an exported MCAP (logs/rerun/, exports/ of `make repro`) ->
## reports/figures/rerun_{export,episode,mcap}.png (commit them by hand). The viewer renders with
## wgpu on Vulkan: Mesa's software rasteriser (lavapipe) where there is no GPU.
SCREENSHOT_APT_PACKAGES := mesa-vulkan-drivers libvulkan1
screenshots: install
	$(call apt_ensure,$(SCREENSHOT_APT_PACKAGES),the headless Rerun viewer)
	$(BIN)/python -m latentcgan.recording.viewer_screenshots

## make plots: the DVC plots (training curves, optimisation convergence, cost growth) as one
## self-contained page, dvc_plots/index.html, with Vega inlined from vl-convert-python: no network
plots: install
	$(BIN)/python -m latentcgan.experiments.offline_plots
