# The two commands a fresh machine needs: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Bytecode caches on, whatever the shell says: a machine that sets PYTHONDONTWRITEBYTECODE makes
# every process of every run compile our sources again (0.3 s of CPU each: a third of a small
# `swarm up`'s CPU, measured 5.1 s against 3.3 s). Empty means unset to Python.
export PYTHONDONTWRITEBYTECODE :=
TEST_STAMP := $(VENV)/.installed-test

.PHONY: demo test test-fast chaos bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# Reinstalled whenever pyproject.toml is newer than the stamp (new dependencies).
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e .
	@touch $@

$(TEST_STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $@ $(STAMP)

demo: $(STAMP)
	$(PY) -m deploy.cli demo

# The example user package (examples/spin-controller) installed beside the project, as a
# user would: the whole suite then runs with a foreign plugin present, and so do its own tests.
EXAMPLE := examples/spin-controller
EXAMPLE_STAMP := $(VENV)/.installed-example
$(EXAMPLE_STAMP): $(TEST_STAMP) $(wildcard $(EXAMPLE)/pyproject.toml $(EXAMPLE)/spin_controller/*.py)
	$(PY) -m pip install --quiet ./$(EXAMPLE)
	@touch $@

# The example driver (examples/husky-driver), with its own optional dependency: pybullet, a
# ~100 MB wheel (5 s to install from a local index), never built from source (that takes many
# minutes). Where no wheel installs, the driver goes in without it and its simulator's tests
# skip, saying why.
HUSKY := examples/husky-driver
HUSKY_STAMP := $(VENV)/.installed-husky
$(HUSKY_STAMP): $(TEST_STAMP) $(wildcard $(HUSKY)/pyproject.toml $(HUSKY)/husky_driver/*.py)
	$(PY) -m pip install --quiet --only-binary pybullet './$(HUSKY)[sim]' || $(PY) -m pip install --quiet ./$(HUSKY)
	@touch $@

# Two workers (pytest-xdist): the machines this runs on have 2 cores, and most tests wait on
# real processes. PYTEST_WORKERS=0 runs it in one process. loadgroup: a module whose fixture
# makes expensive runs (marked xdist_group) stays on one worker instead of making them on both.
PYTEST_WORKERS ?= 2
PYTEST_DIST := --dist loadgroup
test: $(EXAMPLE_STAMP) $(HUSKY_STAMP)
	$(PY) -m pytest -q -p no:cacheprovider -n $(PYTEST_WORKERS) $(PYTEST_DIST) $(PYTEST_ARGS)
	cd $(EXAMPLE) && ../../$(PY) -m pytest -q -p no:cacheprovider
	cd $(HUSKY) && ../../$(PY) -m pytest -q -p no:cacheprovider

# The unit tests only (no test marked integration: those start real processes), on the
# same workers: the quick loop while editing; make test is what lands.
test-fast: $(TEST_STAMP)
	$(PY) -m pytest -q -p no:cacheprovider -n $(PYTEST_WORKERS) $(PYTEST_DIST) -m "not integration" $(PYTEST_ARGS)

# The long forms of tests/chaos: random fault schedules replayed both ways (30 schedules of
# 300 ticks) and 10,000 fuzzed messages per kind through every handler (under 30 minutes).
chaos: $(TEST_STAMP)
	SWARM_CHAOS=long $(PY) -m pytest -q -p no:cacheprovider --timeout 1700 tests/chaos $(PYTEST_ARGS)

bench: $(TEST_STAMP)
	$(PY) bench/bus.py
	$(PY) bench/world.py

clean:
	rm -rf $(VENV) runs build *.egg-info $(EXAMPLE)/build $(EXAMPLE)/*.egg-info $(HUSKY)/build $(HUSKY)/*.egg-info
