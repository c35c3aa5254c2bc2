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

PROFILE ?= standard
P := $(PROFILE)
D := data/$(P)
R := results/$(P)
# Profile settings (profiles.toml); pipeline/profiles.py needs only the standard library.
prof = $(shell $(PYTHON_BASE) -m pipeline.profiles $(P) $(1))

.PHONY: help setup test unit lint data bench task-modes clean reproduce check store recordings tex paper \
	paper-build

help:
	@echo "make setup   - create .venv from environment.lock and check the Vulkan renderer"
	@echo "make test    - setup, then run the test suite"
	@echo "make data    - write expert demos and unlabeled trajectories to $(DATA_DIR)"
	@echo "make bench   - run the speed benchmarks in benchmarks/"
	@echo "make task-modes - trivial-policy table of every task mode -> results/task_modes/"
	@echo "make lint    - ruff"
	@echo "make reproduce [PROFILE=smoke|standard|paper] - every stage, figure, table and claim"
	@echo "make check [PROFILE=...]  - compare results/PROFILE with results/stored/PROFILE"
	@echo "make store [PROFILE=...]  - accept results/PROFILE as the stored reference (standard: also the README's claims block)"
	@echo "make recordings [PROFILE=...] - rerun .rrd files of the expert and of OTR+IQL"
	@echo "make paper [PROFILE=...] - the LaTeX report from results/PROFILE -> results/PROFILE/paper/report.pdf"

$(STAMP): environment.lock pyproject.toml
	@test -x $(PY) || $(PYTHON_BASE) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet -r environment.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	@touch $@

setup: $(STAMP)
	@PY=$(PY) bash .ci/vulkan_setup.sh

unit: setup
	$(PY) -m pytest -q

# Unit tests, then the smoke profile end to end and its check; then, for standard, its
# deterministic stages (datasets, OTR labels) regenerated for real and checked against the
# stored summary, and a consistency check: the committed runs re-aggregated must give the
# stored summary. TeX is checked (and installed where possible) first; the report is built
# for smoke and, from the committed results, for standard, whose generated inputs must
# equal the committed ones.
test: tex unit
	$(MAKE) reproduce PROFILE=smoke
	$(MAKE) paper PROFILE=smoke
	@if [ -f results/stored/standard/summary.json ]; then \
		$(PY) -m pipeline.recheck --profile standard && \
		$(PY) -m pipeline.summary --profile standard --out build/standard-summary.json && \
		$(PY) -m pipeline.check --profile standard --summary build/standard-summary.json && \
		$(PY) -m pipeline.paper_inputs --profile standard --check && \
		$(MAKE) paper-build PROFILE=standard && \
		$(PY) -m pipeline.readme --check; \
	else echo "no stored standard results yet: skipping their checks"; fi

lint: setup
	$(VENV)/bin/ruff check .

data: setup
	$(PY) -m env collect --out $(DATA_DIR) --seed $(DATA_SEED)

bench: setup
	$(PY) benchmarks/env_speed.py

task-modes: setup
	$(PY) -m env trivial --out results/task_modes --episodes 100

clean:
	rm -rf data build .pytest_cache .ruff_cache

# ---------------------------------------------------------------------------------------
# The pipeline: data -> OTR labels -> runs -> summary -> notebooks -> claims.
# Its stages follow from experiments.toml (the grid) and profiles.toml (budgets):
# pipeline/grid.py writes their rules into build/grid/$(P).mk, with one command file per
# stage, rewritten only when that stage's command changes. Run stages finish with an
# untracked stamp under build/stamps/$(P)/, so a fresh clone reruns every stage; a run
# interrupted in this checkout resumes from its checkpoint.

GRID_MK := build/grid/$(P).mk
$(GRID_MK): experiments.toml profiles.toml pipeline/grid.py pipeline/profiles.py
	$(PYTHON_BASE) -m pipeline.grid makefile --profile $(P) --out $@
ifeq ($(filter help setup unit lint clean tex,$(MAKECMDGOALS)),)
ifneq ($(MAKECMDGOALS),)
include $(GRID_MK)
endif
endif

NOTEBOOKS = $(sort $(wildcard notebooks/[0-9][0-9]_*.py))
NOTEBOOK_OUTPUTS = $(patsubst notebooks/%.py,$(R)/notebooks/%.ipynb,$(NOTEBOOKS))
SUMMARY_SOURCES = pipeline/summary.py pipeline/aggregate.py pipeline/stats.py pipeline/grid.py \
	$(wildcard infra/*.py)

ifneq ($(filter reproduce,$(MAKECMDGOALS)),)
$(info profile $(P): $(call prof,description))
$(info expected duration on 2 CPU cores: about $(call prof,expected_minutes) minutes)
endif

reproduce: $(R)/claims.md $(NOTEBOOK_OUTPUTS)
	@echo
	@echo "figures: $(R)/figures/   tables: $(R)/tables/   notebooks: $(R)/notebooks/"
	@cat $(R)/claims.md
	@if [ -f results/stored/$(P)/summary.json ]; then $(PY) -m pipeline.check --profile $(P); \
	else echo "no stored results for profile $(P): nothing to check against"; fi

$(R)/summary.json: $(GRID_RUN_STAMPS) $(GRID_SUMMARY_CMD) $(SUMMARY_SOURCES)
	$(PY) -m pipeline.summary --profile $(P)

$(R)/claims.md: $(R)/summary.json paper/claims.toml pipeline/claims.py pipeline/stats.py
	$(PY) -m pipeline.claims --profile $(P) > /dev/null

$(R)/notebooks/%.ipynb: notebooks/%.py $(R)/summary.json pipeline/report.py
	$(PY) -m pipeline.notebooks $< --profile $(P)

check: setup
	$(PY) -m pipeline.check --profile $(P)

store: setup
	mkdir -p results/stored/$(P) && cp $(R)/summary.json results/stored/$(P)/summary.json
	@if [ "$(P)" = standard ]; then $(PY) -m pipeline.readme --profile standard; fi

# Rerun recordings (not committed): the expert and OTR+IQL (10 demos, seed 0) at the first,
# middle and last evaluation, on the first three evaluation episodes of seed 0.
REC_EPISODES = 0 1 2
recordings: build/stamps/$(P)/otr10.done | setup
	for j in $(REC_EPISODES); do \
		$(PY) -m env record --policy expert --run-seed 0 --eval-episode $$j \
			--out recordings/$(P)/expert/seed0_ep$$j.rrd; done
	$(PY) -m iql record --run $(R)/runs/otr10 --seed 0 --episodes 3 \
		--out-dir recordings/$(P)/otr10

# ---------------------------------------------------------------------------------------
# The report: paper/report.tex with numbers and tables generated from results/$(P).
# `paper` first brings the pipeline's outputs up to date; `paper-build` uses them as they are.
PAPER_BUILD = build/paper/$(P)
# -g: always run (latexmk does not track figures found through \graphicspath);
# max_print_line: unwrapped log lines, so pipeline.paper_check reads every warning whole.
LATEXMK = SOURCE_DATE_EPOCH=0 FORCE_SOURCE_DATE=1 max_print_line=100000 latexmk -pdf -g \
	-interaction=nonstopmode -halt-on-error -file-line-error -output-directory=$(PAPER_BUILD)

# After setup, so that two apt-get runs never overlap under make -j.
tex: | setup
	@bash .ci/tex_setup.sh

paper: tex
	$(MAKE) $(R)/claims.md $(NOTEBOOK_OUTPUTS) PROFILE=$(P)
	$(MAKE) paper-build PROFILE=$(P)
	cp $(PAPER_BUILD)/report.pdf $(R)/paper/.report.pdf.tmp
	mv $(R)/paper/.report.pdf.tmp $(R)/paper/report.pdf
	@echo "report: $(R)/paper/report.pdf"

paper-build: tex
	$(PY) -m pipeline.paper_inputs --profile $(P)
	mkdir -p $(PAPER_BUILD)
	$(LATEXMK) -pdflatex='pdflatex %O "\def\resultsdir{$(R)}\input{%S}"' paper/report.tex \
		> $(PAPER_BUILD)/latexmk.out 2>&1 || \
		{ $(PY) -m pipeline.paper_check --profile $(P) --build $(PAPER_BUILD) || true; \
		  echo "error: latexmk failed (log: $(PAPER_BUILD)/report.log)" >&2; exit 1; }
	$(PY) -m pipeline.paper_check --profile $(P) --build $(PAPER_BUILD)
