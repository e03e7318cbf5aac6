# Two entry points for a fresh machine: `make run` (baseline evaluation) and `make test` (the test suite).
# Both create .venv, install the project with what it needs, then run.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RESULTS ?= results/baseline-$(shell date +%Y%m%d-%H%M%S)

# The suite on 2 xdist workers: tests sharing a session-cached episode carry one xdist_group (--dist loadgroup), and
# the work is queued in the order tests/conftest.py gives it (longest first), not re-sorted by xdist.
PYTEST_XDIST := -n 2 --dist loadgroup --no-loadscope-reorder

.PHONY: run test test-fast lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# torch first, pinned to the CPU build on this machine's disk, so stable-baselines3 never pulls a CUDA build
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[rl,plots,ray,dev]'
	# the DIGIT, detector and fruit kernels compiled once into numba's on-disk cache (~20 s), not by every process
	$(BIN)/vt-gym warmup
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/vt-gym evaluate --out $(RESULTS)

test: $(STAMP)
	$(BIN)/python -m pytest -q $(PYTEST_XDIST) --durations=15

# The edit loop: every test but the episode ones (no full episode, no training), well under a minute.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q $(PYTEST_XDIST) -m "not episode"

lint: $(STAMP)
	$(BIN)/ruff check vt_gym tests

bench: $(STAMP)
	$(BIN)/vt-gym bench env
	$(BIN)/vt-gym bench tactile
	$(BIN)/vt-gym bench detector

clean:
	rm -rf $(VENV)
