# Build, test and benchmark the replication.
#
#   make book    venv + synthetic data (cached) + papermill + strict HTML build -> _build/html/
#   make test    venv + pytest, the fast tier (all but the tests marked slow)
#   make test-all  venv + pytest, every test (what CI runs)
#   make bench   venv + every bench/*.py (but the _helpers they share)
#   make data    render the synthetic videos into data/synth/{no,expressions,dialog,stress}[-take2]
#   make expected  record tests/expected/table1.json (the table CI checks, in standard errors)
#   make readme  the README's headline table and docs/headline.png, from the built book's results
#   make clean   remove _build/        make distclean   also remove data/ and .venv/
#
# Overridable: SEED (1), SEED2 (2, the second take), SIZE (320x240), FRAMES (empty: the generator's default length),
# PYTHON (python3, used only to create the venv), PYTEST_ARGS, TEST_WORKERS (the cores: pytest processes),
# WORKDIR (make expected: where the runs are kept).

SHELL  := /bin/bash
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.stamp

SEED      ?= 1
SEED2     ?= 2
SIZE      ?= 320x240
FRAMES    ?=
SCENARIOS := no expressions dialog stress
DATA_DIR  := data/synth
PYTEST_ARGS ?=
TEST_WORKERS ?= $(shell nproc 2>/dev/null || echo 2)

# Prints "[time] LABEL: N.N s wall, N.N s CPU (machine busy B core-s; load average L before, L after)"
# after running the rest of the line, as book/build.py does for its stages: on a shared machine the
# CPU seconds (of the command and its children: bash's `times`) are the work, the wall seconds
# include the waiting. The machine's busy core-seconds (/proc/stat's first line: all but idle and
# I/O wait) also count processes that are no child of the command's, such as the workers of the
# Dask cluster the sweep page starts, and whatever else the machine runs meanwhile.
# (Commas inside the command must be hidden in a variable: $(call) splits its arguments on them.)
# (`times` runs in this shell, written to a file: in a command substitution it would time the
# substitution's own subshell.)
load_average = $$(cut -d' ' -f1 /proc/loadavg)
busy_ticks = $$(awk 'NR == 1 { print $$2 + $$3 + $$4 + $$7 + $$8 + $$9 }' /proc/stat)
timed = t0=$$(date +%s%N); l0=$(load_average); b0=$(busy_ticks); $(2); rc=$$?; \
	dt=$$(( ($$(date +%s%N) - t0) / 100000000 )); db=$$(( ($(busy_ticks) - b0) * 10 / $$(getconf CLK_TCK) )); \
	tf=$$(mktemp); times > $$tf; cpu=$$(awk 'NR == 2 { split($$1, u, /[ms]/); split($$2, s, /[ms]/); \
	printf "%.1f", 60 * (u[1] + s[1]) + u[2] + s[2] }' $$tf); rm -f $$tf; \
	echo "[time] $(1): $$((dt / 10)).$$((dt % 10)) s wall, $$cpu s CPU (machine busy \
	$$((db / 10)).$$((db % 10)) core-s; load average $$l0 before, $(load_average) after)"; exit $$rc

.PHONY: all venv data book book-stages test test-all bench expected readme clean distclean

# One BLAS thread a process. The build runs as many processes as there are cores (the renders'
# workers, book/parallel.py's jobs, the notebooks' kernels), and OpenBLAS's own threads, one per
# core in each, only contend with them: validating the dialog's AAM capacity took 48 CPU s with
# two threads a process and 21 s with one. A sum's split over threads also sets its last bits, so
# with one thread book, test, expected and bench agree on a machine whatever its core count.
export OPENBLAS_NUM_THREADS ?= 1
# One OpenCV thread a process, for the same reason: OpenCV's pool threads wait for work spinning,
# so with every core already running a process of the build they only burn CPU. Rendering the
# dialog cost 6.6-7.4 ms of CPU a frame with two OpenCV threads and 3.7-3.9 ms with one, with
# the same wall time and the same frames bit for bit (tracking: the same c and T).
export OPENCV_FOR_THREADS_NUM ?= 1
# Python's compiled modules, written once and kept in the venv (PYTHONPYCACHEPREFIX: nothing is
# written into the checkout or site-packages). A machine that sets PYTHONDONTWRITEBYTECODE (this
# one's does) otherwise compiles every module again in every process: importing the notebooks'
# libraries took 7.0 s of CPU from source and 2.4 s from bytecode, and a build starts a fresh
# interpreter for every render, notebook kernel and HTML build.
export PYTHONPYCACHEPREFIX := $(abspath $(VENV))/pycache
export PYTHONDONTWRITEBYTECODE :=

all: book

# --- virtualenv: rebuilt only when the pins or the package metadata change -----------------------
# pip installs only uv (its pin in requirements.txt), reading no configuration file
# (PIP_CONFIG_FILE=/dev/null): a machine's pip.conf may name indexes that do not exist, and pip
# warns about each for every package. uv then installs the pins from PyPI, reading no uv.toml
# (UV_NO_CONFIG=1) and no pip configuration, so the set-up depends on no machine's settings.
# The pins are installed from uv's cache when it holds them all (--offline), and from PyPI when
# it does not: every pin is exact and a release's files never change, so both give the same
# packages. Online, uv revalidates every cached file with PyPI, and for face-recognition-models
# (a 100 MB source distribution) that gave a new download and build every time: 13.7 s of the
# 17.6 s of a set-up with a warm cache, and another 100 MB in uv's cache each time.
UV_PIN := $(shell grep -E '^uv==' requirements.txt)
UV     := UV_NO_CONFIG=1 $(VENV)/bin/uv pip install --python $(PY) --quiet
PINS   := -r requirements.txt -r requirements-dlib.txt

venv: $(STAMP)

$(STAMP): requirements.txt requirements-dlib.txt pyproject.toml
	@test -x $(PY) || { echo "[venv] creating $(VENV) with $$(command -v $(PYTHON))"; $(PYTHON) -m venv $(VENV); }
	@$(call timed,venv uv,PIP_CONFIG_FILE=/dev/null $(PY) -m pip install --quiet --disable-pip-version-check $(UV_PIN))
	@$(call timed,venv packages,{ $(UV) --offline $(PINS) 2>/dev/null || \
		{ echo "[venv] some pins are not in uv's cache: installing from PyPI"; $(UV) $(PINS); }; } && \
		$(UV) --no-deps --no-build-isolation -e .)
	@touch $@

# --- synthetic data: always invoked; the generator skips scenarios that are up to date ------------
# each scenario twice: the training video (SEED) and another take of the same behaviour (SEED2),
# the reference ceiling of Table 1. Each take renders 500-frame segments on every core, in
# processes of their own (so the same bytes however they are scheduled). A short video is one or
# three segments, which leave a core idle: its two takes render at once, the second's progress bar
# left out so that one bar owns the line. The dialog's takes are 40 segments each, which fill the
# cores: they render one after the other (50 s each here, against 111 s for the two side by side,
# where four renderers and their encoders share two cores).
ONE_TAKE_AT_A_TIME := dialog
# $(call take,SEED,FOLDER SUFFIX): the command rendering one take of scenario $s
take = $(PY) -m data_synth $$s --seed $(1) --size $(SIZE) $(if $(FRAMES),--frames $(FRAMES)) --out $(DATA_DIR)/$$s$(2)
data: venv
	@for s in $(SCENARIOS); do \
		if [[ " $(ONE_TAKE_AT_A_TIME) " == *" $$s "* ]]; then \
			( $(call timed,data $$s,$(call take,$(SEED))) ) && ( $(call timed,data $$s-take2,$(call take,$(SEED2),-take2)) ) || exit 1; \
		else \
			( $(call timed,data $$s-take2,$(call take,$(SEED2),-take2) --quiet) ) & take2=$$!; \
			( $(call timed,data $$s,$(call take,$(SEED))) ) || { wait; exit 1; }; \
			wait $$take2 || exit 1; \
		fi; \
	done

# --- the book: papermill every notebook into _build/src/, then jupyter-book build -W -------------
# (run as a second make, so that the last line times it all: set-up, data, notebooks and HTML)
book:
	@$(call timed,make book end to end,$(MAKE) --no-print-directory book-stages)

book-stages: venv data
	@$(call timed,book,$(PY) book/build.py --data-dir $(abspath $(DATA_DIR)))
	@echo "[book] HTML: $(abspath _build/html/index.html)"

# The test files share the cores (pytest-xdist), a file to a worker, so that a module's fixtures
# (the reduced Table 1 run, rendered clips) are computed once. `make test` is the fast tier: every
# test but those marked slow (the whole-book build, the Table 1 run, signals, the wheel, the
# sweeps); `make test-all` runs them all, as CI does. Both print the slowest tests.
PYTEST := $(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile --durations=15
test: venv
	@$(call timed,test,$(PYTEST) -m "not slow" $(PYTEST_ARGS))

test-all: venv
	@$(call timed,test-all,$(PYTEST) $(PYTEST_ARGS))

# record tests/expected/table1.json: the reference run and its ensemble of whole runs with other arithmetic
# (tests/table_run.py; an hour and more on two cores; --workdir keeps the runs, and a rerun resumes)
# (explain the change in its commit)
expected: venv
	@$(call timed,expected,$(PY) tests/table_run.py $(if $(WORKDIR),--workdir $(WORKDIR)))

# the README's headline results and picture, computed from the last `make book` (commit both)
readme: venv
	@$(PY) docs/headline.py

bench: venv
	@shopt -s nullglob; scripts=(bench/[!_]*.py); \
	if [ $${#scripts[@]} -eq 0 ]; then echo "[bench] no bench/*.py scripts"; exit 0; fi; \
	for f in "$${scripts[@]}"; do \
		echo "[bench] $$f"; ( $(call timed,$$f,$(PY) $$f) ) || exit 1; \
	done

clean:
	rm -rf _build

distclean: clean
	rm -rf data $(VENV)
