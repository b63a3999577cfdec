# trafficsmooth: `make figures` regenerates every figure and table; `make test` runs the tests.
# Both create the virtual environment .venv from environment.lock on first use.
SHELL := /bin/bash
PYTHON_BASE ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
I24_DATA ?= $(abspath ../shared/data/i24)
export I24_DATA
# make figures JOBS_BACKEND=ray [RAY_ADDRESS=host:port]: every study's runs on Ray (trafficsmooth.evaluation.jobs:
# the cluster at RAY_ADDRESS, else a local Ray); the default is a local process pool
ifdef JOBS_BACKEND
export TRAFFICSMOOTH_JOBS_BACKEND := $(JOBS_BACKEND)
endif
ifdef RAY_ADDRESS
export RAY_ADDRESS
endif
# numpy's run-time dispatch stops at AVX2 (X86_V3) on a CPU with AVX-512 too, so that the simulator's numpy math, and
# so every output, has the same last bits on AVX2 and AVX-512 hosts (issue 38: FS on drive 6 at 4 % crossed a
# throughput line one step apart, -0.5244 % against -0.5184 %). A no-op on an AVX2 CPU; set it empty to use AVX-512.
export NPY_DISABLE_CPU_FEATURES ?= X86_V4 AVX512_ICL AVX512_SPR
# One BLAS/torch thread per process: the simulator is array code on small arrays.
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

.PHONY: figures-check venv test test-fast lint typecheck notebooks notebooks-check data-check catalogue baseline bench bench-sumo sumo-tables bench-train train lock stress check-reproduction

venv: $(STAMP)
$(STAMP): environment.lock pyproject.toml
	$(PYTHON_BASE) -m venv $(VENV)
	$(PY) -m pip install --quiet -r environment.lock || { echo "could not install environment.lock: torch==2.13.0+cpu \
	  is the CPU build: give pip the PyTorch project's CPU wheel index (PIP_EXTRA_INDEX_URL) \
	  or a folder holding its wheel (PIP_FIND_LINKS)"; exit 1; }
	$(PY) -c "import sys, torch; sys.exit(0 if torch.version.cuda is None else \
	  f'torch {torch.__version__} is a CUDA build; this project pins the CPU build torch==2.13.0+cpu')"
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

test: lint                ## lint (ruff, mypy, the layer contracts) and all tests (about 15 min on 2 cores)
	$(PY) -m pytest -q

test-fast: $(STAMP)       ## tests without the slow ones
	$(PY) -m pytest -q -m "not slow"

lint: $(STAMP)            ## ruff, mypy (as make typecheck), then the layer contracts (import-linter, [tool.importlinter])
	$(PY) -m ruff check lib tests scripts notebooks
	$(PY) -m mypy
	$(VENV)/bin/lint-imports

typecheck: $(STAMP)       ## mypy over the package ([tool.mypy] in pyproject.toml)
	$(PY) -m mypy

notebooks: $(STAMP)       ## pair notebooks/X.py and X.ipynb (jupytext: the one edited last updates the other), clear outputs
	$(PY) -m jupytext --sync $(wildcard notebooks/*.py notebooks/*.ipynb)
	$(PY) scripts/notebook_pairs.py clear

notebooks-check: $(STAMP) ## fail if a notebook pair differs or a notebook has outputs (make figures runs it first)
	$(PY) scripts/notebook_pairs.py check

data-check: $(STAMP)      ## verify the I-24 files against data/SHA256SUMS
	$(PY) -m trafficsmooth.data check

catalogue: $(STAMP)       ## per-drive statistics -> data/catalogue.csv
	$(PY) -m trafficsmooth.data catalogue --out data/catalogue.csv

baseline: $(STAMP)        ## all-IDM evaluation of the six evaluation drives
	$(PY) -m trafficsmooth.evaluate --eval-index all --vehicles 200 --controller idm

bench: $(STAMP)           ## simulator speed: vehicle-steps per second (train and eval workloads)
	$(PY) scripts/bench_sim.py

bench-sumo: $(STAMP)      ## both engines' vehicle-steps per second on drive 6 (one lane), and SUMO's 3-lane highway
	$(PY) scripts/bench_sumo.py

sumo-tables: $(STAMP)     ## SUMO tables (figures/sumo_crosscheck, sumo_multilane, data/sumo_lc2013_calibrated.json): hours on 2 cores
	$(PY) -m trafficsmooth.sumo calibrate-lc --jobs 2
	$(PY) -m trafficsmooth.sumo table --jobs 2
	$(PY) -m trafficsmooth.sumo multilane --jobs 2

bench-train: $(STAMP)     ## PPO speed: environment steps per second, projected time of 2,500 iterations (PORTABLE=1: portable mode)
	$(PY) scripts/bench_train.py $(PORTABLE_FLAG)

check-reproduction: $(STAMP) ## retrain the golden run's 5 iterations (portable seed 0), compare with tests/golden (N=...: fewer)
	$(PY) scripts/check_reproduction.py $(if $(N),--iterations $(N))

figures-check: $(STAMP)   ## rerun every notebook in a scratch checkout of HEAD; per output: identical or what differs (exit 1 if any)
	$(PY) scripts/figures_check.py --jobs $(or $(JOBS),2)

stress: $(STAMP)          ## 10,000 fuzzed leader profiles; last line: stress <profiles> <collisions> <min gap> <min accel>
	$(PY) -m trafficsmooth.stress --profiles $(PROFILES)

PROFILES ?= 10000

lock:                     ## re-resolve requirements.in into environment.lock
	rm -rf /tmp/ts-lock-venv && $(PYTHON_BASE) -m venv /tmp/ts-lock-venv
	/tmp/ts-lock-venv/bin/pip install --quiet -r requirements.in
	( echo "# Fully pinned dependencies of trafficsmooth (pip requirements format)."; \
	  echo "# Regenerate with 'make lock' (reads requirements.in). torch is the CPU build 2.13.0 (local version label"; \
	  echo "# +cpu: the PyTorch project's CPU wheel index serves it; PyPI does not)."; \
	  echo "torch==2.13.0+cpu"; \
	  /tmp/ts-lock-venv/bin/pip freeze | grep -v -iE '^(torch==|trafficsmooth)' ) > environment.lock.tmp
	mv environment.lock.tmp environment.lock

train: $(STAMP)           ## one full-scale PPO training (seed SEED, default 0) into models/planner_seed$(SEED) (PORTABLE=1: portable mode)
	$(PY) -m trafficsmooth.train --out models/planner_seed$(SEED) --seed $(SEED) $(PORTABLE_FLAG)

SEED ?= 0
# PORTABLE=1: train and bench-train in portable mode (kernels pinned to AVX2, one thread, deterministic torch: the
# same bits on every AVX2 x86-64 CPU); the command restarts itself with the settings (trafficsmooth.common.portable).
PORTABLE ?=
PORTABLE_FLAG := $(if $(filter 1 true yes on,$(PORTABLE)),--portable)

# Notebook targets (figures, smoke-figures) live in notebooks.mk.
-include notebooks.mk
