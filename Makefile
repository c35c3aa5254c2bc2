# Reproduction of "Leveraging Optimal Transport for Enhanced Offline RL in Surgical Robotic
# Environments". Run `make help` for the targets.
SHELL := bash
.SHELLFLAGS := -euo pipefail -c
.DELETE_ON_ERROR:
MAKEFLAGS += --no-builtin-rules

PYTHON_BASE ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DATA_SEED ?= 0
DATA_DIR ?= data/seed$(DATA_SEED)

.PHONY: help setup test lint data bench clean

help:
	@echo "make setup   - create .venv from environment.lock and check the Vulkan renderer"
	@echo "make test    - setup, then run the test suite"
	@echo "make data    - write expert demos and unlabeled trajectories to $(DATA_DIR)"
	@echo "make bench   - run the speed benchmarks in benchmarks/"
	@echo "make lint    - ruff"

$(STAMP): environment.lock pyproject.toml
	@test -x $(PY) || $(PYTHON_BASE) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet -r environment.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	@touch $@

setup: $(STAMP)
	@PY=$(PY) bash .ci/vulkan_setup.sh

test: setup
	$(PY) -m pytest -q

lint: setup
	$(VENV)/bin/ruff check .

data: setup
	$(PY) -m env collect --out $(DATA_DIR) --seed $(DATA_SEED)

bench: setup
	$(PY) benchmarks/env_speed.py

clean:
	rm -rf data build .pytest_cache .ruff_cache
