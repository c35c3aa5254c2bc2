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
# JAX takes GPU memory as it needs it, so that `make -j` can run several IQL groups on one
# GPU (by default each process would reserve 75 % of it). No effect on the CPU.
export XLA_PYTHON_CLIENT_PREALLOCATE ?= false
# JAX keeps compiled programs (those taking over 0.1 s to compile) in build/jax-cache, so a
# stage whose update another stage compiled already loads it: a tiny IQL stage then takes
# 24 s instead of 34 (measured); the trained bits are the same (tests/iql/test_iql_threads.py).
# Below JAX's default of a second it also keeps the small programs that sbx and the tests
# compile again for every new model (the baselines' unit tests: 73 s -> 67 s from an empty
# cache, measured side by side). JAX's cache key holds its version, the backend and the XLA
# flags; the folder is per CPU model and instruction set (a checkout moved to another
# machine compiles afresh).
CPU_KEY := $(shell grep -m2 -E '^(model name|flags)' /proc/cpuinfo 2>/dev/null | md5sum | cut -c1-12)
export JAX_COMPILATION_CACHE_DIR ?= $(CURDIR)/build/jax-cache/$(CPU_KEY)
export JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS ?= 0.1
P := $(PROFILE)
# A profile's name becomes folders, targets and recipe words: letters, digits, _ and - only
# (pipeline/grid/profiles.py checks the same), refused here before any recipe sees it.
SAFE_CHARS := a b c d e f g h i j k l m n o p q r s t u v w x y z A B C D E F G H I J K L M \
	N O P Q R S T U V W X Y Z 0 1 2 3 4 5 6 7 8 9 _ -
UNSAFE_IN_P := $(P)
$(foreach c,$(SAFE_CHARS),$(eval UNSAFE_IN_P := $$(subst $(c),,$$(UNSAFE_IN_P))))
ifneq ($(UNSAFE_IN_P)$(filter-out 1,$(words $(P))),)
$(error PROFILE '$(P)' is not a safe name (letters, digits, _ and -))
endif
D := data/$(P)
R := results/$(P)
# Profile settings (profiles.toml): $(call prof,KEY[,DEFAULT]); pipeline/grid/profiles.py needs
# only the standard library.
prof = $(shell $(PYTHON_BASE) -m pipeline.grid.profiles $(P) $(1) $(2))

.PHONY: help setup setup-ray setup-gpu test test-full test-stored test-launch unit unit-fast lint data bench bench-scale \
	task-modes clean reproduce reproduce-inputs reproduce-outputs check status sitting store recordings tex paper \
	paper-build

help:
	@echo "make setup   - create .venv from environment.lock and check the Vulkan renderer"
	@echo "make setup-ray / setup-gpu - add the Ray extra / the CUDA build of JAX (own locks)"
	@echo "make test    - the checks for every change (what CI runs): fast unit tests, the tiny"
	@echo "               profile end to end, the stored results"
	@echo "make test-full - every unit test, the smoke profile end to end with its report, the"
	@echo "               launcher on tiny and smoke, stored results (before changing stored results)"
	@echo "make data    - write expert demos and unlabeled trajectories to $(DATA_DIR)"
	@echo "make bench   - the environment speed benchmark (benchmarks/env_speed.py; the others:"
	@echo "               .venv/bin/python benchmarks/<iql_speed|otr_speed|sb3_profile>.py)"
	@echo "make bench-scale - paper-profile slice and IQL seed layout on this device"
	@echo "               -> benchmarks/rates.json"
	@echo "make test-launch [LAUNCH_PROFILE=tiny LAUNCH_GROUPS=g1,g2] - the launcher vs make"
	@echo "make task-modes - trivial-policy table of every task mode -> results/task_modes/"
	@echo "make lint    - ruff"
	@echo "make reproduce [PROFILE=$$($(PYTHON_BASE) -c 'import tomllib; print("|".join(tomllib.load(open("profiles.toml", "rb"))))')]"
	@echo "               - every stage, figure, table and claim of that profile"
	@echo "make reproduce-inputs / reproduce-outputs - its datasets, labels and runs / what is made from them"
	@echo "make check [PROFILE=...]  - compare results/PROFILE with results/stored/PROFILE"
	@echo "make status [PROFILE=...] - run stages done, partial and to run; the time left"
	@echo "make sitting PROFILE=confirm UNTIL=HH:MM [JOBS=2] - run a resumable profile's stages till then,"
	@echo "               committing each finished stage's run folder"
	@echo "make store [PROFILE=...]  - accept results/PROFILE as the stored reference (standard: also the README's claims block)"
	@echo "make recordings [PROFILE=...] - rerun .rrd files of the expert and of OTR+IQL"
	@echo "make paper [PROFILE=...] - the LaTeX report from results/PROFILE -> results/PROFILE/paper/report.pdf"
	@echo "make paper-build [PROFILE=...] - the report from the outputs as they are (no pipeline step)"
	@echo "make unit / unit-fast - every unit test / those not marked slow"
	@echo "make test-stored - the committed results against the stored ones"
	@echo "make tex     - the LaTeX packages the report needs"
	@echo "make clean   - remove data/, build/ and the tool caches"

# pip compiles each installed file to bytecode on one thread (about 100 s of the 180 s the
# lock takes on 2 cores); compileall does it on every core afterwards (121 s in all,
# measured). A file this Python cannot compile is skipped, as pip skips it (torch ships one
# written for Python 3.12).
$(STAMP): environment.lock pyproject.toml
	@test -x $(PY) || $(PYTHON_BASE) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet --no-compile -r environment.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	$(PY) -c "import compileall, sysconfig; \
		compileall.compile_dir(sysconfig.get_paths()['purelib'], quiet=2, workers=0)"
	@touch $@

setup: $(STAMP)
	@PY=$(PY) bash .ci/vulkan_setup.sh

# Optional extras on top of the CPU lock (which stays the default): Ray for the launcher
# (pipeline/run/launch.py) and the CUDA 12 build of jaxlib for IQL on an NVIDIA GPU. Each
# installs its own pinned lock with environment.lock as constraints, so no pinned package
# moves.
$(VENV)/.installed-ray: environment-ray.lock $(STAMP)
	$(PY) -m pip install --quiet -r environment-ray.lock -c environment.lock
	@touch $@

$(VENV)/.installed-gpu: environment-gpu.lock $(STAMP)
	$(PY) -m pip install --quiet -r environment-gpu.lock -c environment.lock
	@touch $@

setup-ray: setup $(VENV)/.installed-ray

setup-gpu: setup $(VENV)/.installed-gpu
	$(PY) -c "import jax; d = jax.devices(); print('jax devices:', d); \
		assert jax.default_backend() == 'gpu', 'no CUDA device visible to JAX'"

unit: setup
	$(PY) -m pytest $(UNIT_ARGS)

# make test: the checks for every change on a clean clone (times in docs/setup.md). Unit
# tests without the slow ones, two at a time; the tiny profile end to end (every kind of
# stage once, checked against results/stored/tiny/); and the committed results
# (test-stored). make test-full: every unit test, every group of the grid (the smoke
# profile) end to end with its report, the Ray launcher on a few tiny stages and on the
# whole smoke profile against make's results, and test-stored with the full standard
# recheck; run it before changing stored results, the grid, the launcher or the pipeline's
# stages.
UNIT_ARGS = -q -n 2 -p no:cacheprovider
test: tex unit-fast
	$(MAKE) -j2 reproduce PROFILE=tiny
	$(MAKE) test-stored RECHECK="--roles headline,one_demo"

test-full: tex unit
	$(MAKE) -j2 reproduce PROFILE=tiny
	$(MAKE) test-launch
	$(MAKE) -j2 reproduce PROFILE=smoke
	$(MAKE) paper PROFILE=smoke
	$(MAKE) test-launch LAUNCH_PROFILE=smoke LAUNCH_GROUPS=
	$(MAKE) test-stored

unit-fast: setup
	$(PY) -m pytest $(UNIT_ARGS) -m "not slow"

# The committed results: for standard, its deterministic stages (datasets, OTR labels;
# make test: the headline dataset and its two OTR labels, since the tiny profile checks
# every dataset and labeller kind at small sizes) regenerated for real and checked against
# the stored summary; a consistency check (the
# committed runs re-aggregated must give the stored summary, and the stored verdicts must
# follow from it); the report built from them, whose generated inputs must equal the
# committed ones. The committed extended runs must give the stored extended summary and
# curves table. The committed table2 runs (a resumable profile, run in sittings) must be
# what today's commands would resume (pipeline/run/verify_runs.py); once all are done and stored,
# they must give the stored table2 summary, claims, curves, verdicts beside the standard
# profile's and README block (where it has one); the same for every profile in
# LONG_PROFILES (run in sittings, committed, included in the report where run), with its
# curves and verdicts beside a shorter profile's where it has them.
LONG_PROFILES := table2 libraries confirm
test-stored: tex
	@if [ -f results/stored/standard/summary.json ]; then \
		$(PY) -m pipeline.run.recheck --profile standard $(RECHECK) && \
		$(PY) -m pipeline.analysis.summary --profile standard --out build/standard-summary.json && \
		$(PY) -m pipeline.analysis.check --profile standard --summary build/standard-summary.json && \
		$(PY) -m pipeline.analysis.claims --profile standard --check && \
		$(PY) -m pipeline.publish.paper_inputs --profile standard --check && \
		$(MAKE) paper-build PROFILE=standard && \
		$(PY) -m pipeline.publish.readme --check; \
	else echo "no stored standard results yet: skipping their checks"; fi
	@if [ -f results/stored/extended/summary.json ]; then \
		$(PY) -m pipeline.analysis.summary --profile extended --out build/extended-summary.json && \
		$(PY) -m pipeline.analysis.check --profile extended --summary build/extended-summary.json && \
		$(PY) -m pipeline.analysis.curves --profile extended --check; \
	else echo "no stored extended results: skipping their checks"; fi
	@for p in $(LONG_PROFILES); do \
		if [ -d results/$$p/runs ]; then $(PY) -m pipeline.run.verify_runs --profile $$p || exit 1; \
		else echo "no committed $$p runs: nothing to verify"; fi; done
	@for p in $(LONG_PROFILES); do \
		if [ -f results/stored/$$p/summary.json ]; then \
		$(PY) -m pipeline.analysis.summary --profile $$p --out build/$$p-summary.json && \
		$(PY) -m pipeline.analysis.check --profile $$p --summary build/$$p-summary.json && \
		$(PY) -m pipeline.analysis.claims --profile $$p --check && \
		{ [ "$$($(PYTHON_BASE) -m pipeline.grid.profiles $$p curves_against none)" = none ] || \
			{ $(PY) -m pipeline.analysis.curves --profile $$p --check && \
			$(PY) -m pipeline.analysis.verdict_change --profile $$p --check; }; } && \
		$(PY) -m pipeline.publish.readme --profile $$p --check --if-block || exit 1; \
		else echo "no stored $$p results (its stages are not all done): skipping their checks"; \
		fi; done

# The Ray launcher on LAUNCH_PROFILE (default tiny; LAUNCH_GROUPS: the groups it runs, with
# the stages that make their inputs, by default the first of each learner kind; empty: every
# group), in a copy of this working tree
# (build/launch-test/) that starts from make's datasets and labels (their tasks find them
# fresh) and splits every group into one-seed chunks. Its summary must equal make's:
# identical, except that an IQL seed trained alone is vmapped differently from one trained
# beside another, which moved per-seed returns by up to 0.033 on smoke (measured; hence
# --atol 0.05 there).
LAUNCH_TEST := build/launch-test
LAUNCH_PROFILE ?= tiny
LAUNCH_GROUPS ?= $(shell $(PYTHON_BASE) -m pipeline.run.makefile groups --profile $(LAUNCH_PROFILE) \
	--one-per-kind)
LAUNCH_ONLY = $(if $(LAUNCH_GROUPS),--groups $(LAUNCH_GROUPS))
test-launch: setup-ray
	$(PY) -m pytest -q -p no:cacheprovider tests/pipeline/test_launch_ray.py
	$(MAKE) results/$(LAUNCH_PROFILE)/summary.json PROFILE=$(LAUNCH_PROFILE)
	rm -rf $(LAUNCH_TEST) && mkdir -p $(LAUNCH_TEST)/build/grid $(LAUNCH_TEST)/data \
		$(LAUNCH_TEST)/results/$(LAUNCH_PROFILE)
	git ls-files -z -co --exclude-standard | grep -zv '^\.venv$$' | tar --null -T - -cf - \
		| tar -xf - -C $(LAUNCH_TEST)
	ln -s $(abspath $(VENV)) $(LAUNCH_TEST)/.venv
	cp -a data/$(LAUNCH_PROFILE) $(LAUNCH_TEST)/data/
	cp -a build/grid/$(LAUNCH_PROFILE) build/grid/$(LAUNCH_PROFILE).mk $(LAUNCH_TEST)/build/grid/
	cp -a results/$(LAUNCH_PROFILE)/datasets results/$(LAUNCH_PROFILE)/labels \
		$(LAUNCH_TEST)/results/$(LAUNCH_PROFILE)/
	cd $(LAUNCH_TEST) && $(PY) -m pipeline.run.launch --profile $(LAUNCH_PROFILE) \
		--seeds-per-task 1 $(LAUNCH_ONLY)
	cd $(LAUNCH_TEST) && $(PY) -m pipeline.analysis.summary --profile $(LAUNCH_PROFILE) --partial \
		> /dev/null
	$(PY) -m pipeline.analysis.check --profile $(LAUNCH_PROFILE) \
		--summary $(LAUNCH_TEST)/results/$(LAUNCH_PROFILE)/summary.json \
		--against results/$(LAUNCH_PROFILE)/summary.json --atol 0.05 $(LAUNCH_ONLY)

lint: setup
	$(VENV)/bin/ruff check .

data: setup
	$(PY) -m env collect --out $(DATA_DIR) --seed $(DATA_SEED)

bench: setup
	$(PY) benchmarks/env_speed.py

# One IQL group of the paper profile (10 seeds x 20k steps) on this machine's JAX device and
# SAC/DDPG rates -> benchmarks/rates.json, which make reproduce PROFILE=paper's estimate reads.
bench-scale: setup
	$(PY) benchmarks/paper_slice.py
	$(PY) benchmarks/iql_speed.py --seeds 1 --pairs 2 10 --rates

task-modes: setup
	$(PY) -m env trivial --out results/task_modes --episodes 100

clean:
	rm -rf data build .pytest_cache .ruff_cache

# ---------------------------------------------------------------------------------------
# The pipeline: data -> OTR labels -> runs -> summary -> notebooks -> claims.
# Its stages follow from experiments.toml (the grid) and profiles.toml (budgets):
# pipeline/grid/stages.py resolves each into a spec, which pipeline/run/makefile.py writes
# to a file under build/grid/$(P)/ (rewritten only when that stage changes), beside
# build/grid/$(P).mk, whose rules hold only each stage's dependencies (inputs, the project
# files its command loads, its spec) and one command, `python -m pipeline.run.stage <spec>`.
# Run stages finish with an untracked stamp under build/stamps/$(P)/, so a fresh clone
# reruns every stage; a run interrupted in this checkout resumes from its checkpoint.

GRID_MK := build/grid/$(P).mk
# Regenerated on any edit of the project's code (cheap): the specs list the files each
# stage's command imports, and a spec file changes only when its stage does (the rules file
# is touched even when unchanged, so make does not regenerate it again).
$(GRID_MK): experiments.toml profiles.toml notebooks/inputs.toml $(wildcard $(R)/timing.json) \
	$(wildcard infra/*.py contract/*.py env/*.py otr/*.py iql/*.py baselines/*.py pipeline/*.py pipeline/*/*.py)
	$(PYTHON_BASE) -m pipeline.run.makefile makefile --profile $(P) --out $@
	@touch $@
ifeq ($(filter help setup setup-ray setup-gpu unit unit-fast lint clean tex,$(MAKECMDGOALS)),)
ifneq ($(MAKECMDGOALS),)
include $(GRID_MK)
endif
endif

NOTEBOOKS = $(sort $(wildcard notebooks/[0-9][0-9]_*.py))
NOTEBOOK_OUTPUTS = $(patsubst notebooks/%.py,$(R)/notebooks/%.ipynb,$(NOTEBOOKS))
SUMMARY_SOURCES = pipeline/analysis/summary.py pipeline/analysis/aggregate.py pipeline/analysis/stats.py pipeline/grid/experiments.py \
	$(wildcard infra/*.py)

ifneq ($(filter reproduce,$(MAKECMDGOALS)),)
$(info profile $(P): $(call prof,description))
ifeq ($(P),paper)
# From the rates benchmarks/paper_slice.py stored in benchmarks/rates.json (pipeline/run/estimate.py).
ESTIMATE := $(shell $(PYTHON_BASE) -m pipeline.run.estimate --profile $(P) 1>&2)
else
$(info expected duration on 2 CPU cores: about $(call prof,expected_minutes) minutes)
endif
endif

# A curves-only profile (profiles.toml `curves_only`) stops at its summary and its learning
# curves read against another profile's budgets (pipeline/analysis/curves.py).
# A profile with `notebooks = false` (table2) writes the authors' comparison table instead
# of the notebooks; one with `curves_against` also its curves read at that profile's budget
# and its verdicts beside that profile's for the same rules.
ifneq ($(filter reproduce reproduce-inputs reproduce-outputs,$(MAKECMDGOALS)),)
CURVES_ONLY := $(call prof,curves_only,false)
WITH_NOTEBOOKS := $(call prof,notebooks,True)
CURVES_AGAINST := $(filter-out none,$(call prof,curves_against,none))
endif
ifeq ($(CURVES_ONLY),True)
REPRODUCE_INPUTS = $(GRID_RUN_INPUTS)
REPRODUCE_OUTPUTS = $(R)/tables/curves.md
else
REPRODUCE_INPUTS = $(GRID_RUN_INPUTS) $(GRID_EXPORTS)
REPRODUCE_OUTPUTS = $(R)/claims.md $(GRID_EXPORTS) \
	$(if $(filter True,$(WITH_NOTEBOOKS)),$(NOTEBOOK_OUTPUTS),$(R)/tables/comparison_authors.md) \
	$(if $(CURVES_AGAINST),$(R)/tables/curves.md $(R)/tables/verdicts_against_$(CURVES_AGAINST).md)
endif

# The groups' hyper-parameters are checked against their learners first
# (pipeline/grid/hyperparameters.py). Then two passes of make: first every input of the runs
# (datasets, labels) and the Minari exports, then the runs, longest first (GRID_RUN_STAMPS,
# pipeline/run/makefile.py), and what follows them. In one pass make would reach a run whose label
# was still being made only after starting every other ready stage, so the longest runs
# started last.
reproduce: | setup
	$(PY) -m pipeline.grid.hyperparameters --profile $(P)
	$(MAKE) --no-print-directory reproduce-inputs
	$(MAKE) --no-print-directory reproduce-outputs
	@echo
	@echo "figures: $(R)/figures/   tables: $(R)/tables/   notebooks: $(R)/notebooks/"
	@cat $(if $(filter True,$(CURVES_ONLY)),$(R)/tables/curves.md,$(R)/claims.md)
	@if [ -f results/stored/$(P)/summary.json ]; then $(PY) -m pipeline.analysis.check --profile $(P); \
	else echo "no stored results for profile $(P): nothing to check against"; fi

reproduce-inputs: $(REPRODUCE_INPUTS)
reproduce-outputs: $(REPRODUCE_OUTPUTS)

$(R)/summary.json: $(GRID_RUN_STAMPS) $(GRID_GROUPS_FILE) $(SUMMARY_SOURCES)
	$(PY) -m pipeline.analysis.summary --profile $(P)

$(R)/claims.md: $(R)/summary.json paper/claims.toml pipeline/analysis/claims.py pipeline/analysis/stats.py
	$(PY) -m pipeline.analysis.claims --profile $(P) > /dev/null

# The curves read the shorter profile's stored summary too (its own final per group).
$(R)/tables/curves.md: $(R)/summary.json pipeline/analysis/curves.py pipeline/analysis/stats.py profiles.toml \
	$(if $(CURVES_AGAINST),$(wildcard results/stored/$(CURVES_AGAINST)/summary.json))
	$(PY) -m pipeline.analysis.curves --profile $(P)

$(R)/tables/comparison_authors.md: $(R)/summary.json pipeline/analysis/comparison.py pipeline/analysis/tables.py
	$(PY) -m pipeline.analysis.comparison --profile $(P) --task authors

# Each claim beside the same rule's verdict on the shorter profile's claims (curves_against).
$(R)/tables/verdicts_against_%.md: $(R)/claims.md results/%/claims.json pipeline/analysis/verdict_change.py
	$(PY) -m pipeline.analysis.verdict_change --profile $(P) --against $*

$(R)/notebooks/%.ipynb: notebooks/%.py $(R)/summary.json notebooks/inputs.toml pipeline/publish/report.py \
	pipeline/publish/notebook_inputs.py
	$(PY) -m pipeline.publish.notebooks $< --profile $(P)

check: setup
	$(PY) -m pipeline.analysis.check --profile $(P)

# Which run stages of a profile are done, partial or to run (from the records on disk, so a
# fresh clone of committed runs counts them), and the time left at the measured rates.
status: setup
	$(PY) -m pipeline.run.status --profile $(P)

# One sitting of a resumable profile (pipeline/run/sitting.py): its stages on JOBS CPU threads
# (an IQL stage takes them all, an online stage one per seed), each committed as it
# finishes; UNTIL (HH:MM) is when the last one should end.
# UNTIL and JOBS (threads, default 2) reach the sitting through the environment,
# never through the recipe's text.
sitting: export SITTING_UNTIL = $(value UNTIL)
sitting: export SITTING_JOBS = $(value JOBS)
sitting: | setup
	@test -n "$$SITTING_UNTIL" || { echo "error: make sitting needs UNTIL=HH:MM" >&2; exit 2; }
	$(PY) -m pipeline.run.sitting --profile $(P) --until "$$SITTING_UNTIL" \
		--jobs "$${SITTING_JOBS:-2}" --commit

store: setup
	mkdir -p results/stored/$(P) && cp $(R)/summary.json results/stored/$(P)/summary.json
	$(PY) -m pipeline.publish.readme --profile $(P) --if-block

# Rerun recordings (not committed): the expert and the headline group (OTR+IQL, 10 demos,
# seed 0; the `headline` role of experiments.toml) at the first, middle and last
# evaluation, on the first three evaluation episodes of seed 0.
REC_EPISODES = 0 1 2
HEADLINE = $(shell $(PYTHON_BASE) -m pipeline.run.makefile role headline)
recordings: build/stamps/$(P)/$(HEADLINE).done | setup
	for j in $(REC_EPISODES); do \
		$(PY) -m env record --policy expert --run-seed 0 --eval-episode $$j \
			--out recordings/$(P)/expert/seed0_ep$$j.rrd; done
	$(PY) -m iql record --run $(R)/runs/$(HEADLINE) --seed 0 --episodes 3 \
		--out-dir recordings/$(P)/$(HEADLINE)

# ---------------------------------------------------------------------------------------
# The report: paper/report.tex with numbers and tables generated from results/$(P).
# `paper` first brings the pipeline's outputs up to date; `paper-build` uses them as they are.
PAPER_BUILD = build/paper/$(P)
# -g: always run (latexmk does not track figures found through \graphicspath);
# max_print_line: unwrapped log lines, so pipeline.publish.paper_check reads every warning whole.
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
	$(PY) -m pipeline.publish.paper_inputs --profile $(P)
	mkdir -p $(PAPER_BUILD)
	$(LATEXMK) -pdflatex='pdflatex %O "\def\resultsdir{$(R)}\input{%S}"' paper/report.tex \
		> $(PAPER_BUILD)/latexmk.out 2>&1 || \
		{ $(PY) -m pipeline.publish.paper_check --profile $(P) --build $(PAPER_BUILD) || true; \
		  echo "error: latexmk failed (log: $(PAPER_BUILD)/report.log)" >&2; exit 1; }
	$(PY) -m pipeline.publish.paper_check --profile $(P) --build $(PAPER_BUILD)
