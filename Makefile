# Two entry points for a fresh machine: `make run` (the main job) and `make test`.
# Both create the virtual environment in .venv and install the project into it.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed

.PHONY: run test test-pythons lint results fmu bytecode kernels dist clean chromium mutation

$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(INSTALLED)

fmu: $(INSTALLED)
	$(BIN)/cosim build-fmu --fmi 2
	$(BIN)/cosim build-fmu --fmi 3

# The project's own modules compiled to bytecode, as pip compiles what it installs: where
# PYTHONDONTWRITEBYTECODE is set (as on this machine) no process writes them, and each
# one compiled every module it imports from source again (0.3 s per interpreter; a run
# starts two, a sweep one per worker, the test suite hundreds). A no-op when up to date.
bytecode: $(INSTALLED)
	$(BIN)/python -m compileall -q cosim controller tests benchmarks tools

# The C libraries built with the system C compiler into the user cache (a few seconds
# once; a no-op when up to date): the controller's core (controller/csrc), the compiled
# loop's kernel (cosim/loop/csrc), the Model Exchange step (cosim/fmi/csrc) and the CSV
# rows' C pass (cosim/results/csrc).
kernels: bytecode
	$(BIN)/python -m cosim.loop.compiled
	$(BIN)/python -m cosim.results.csv_format

run: kernels
	$(BIN)/cosim run scenarios/paper-s1.toml -o results

# The comparison study: every method on every scenario, the results block of docs/comparison.md;
# the hardware scenarios put every method on the same 30 N actuator and sensors.
# Timed (its cosim compare, 65 runs of 60 s, --jobs 2, on a shared 2-core machine loaded
# by other work): 1618 s when the hardware scenarios' 26 runs took the Python loop (load
# 10-20 during it); 432 s with every run on the compiled loop (load 5-7). The loads
# differ: the ratio, 3.7, is indicative only.
results: kernels
	$(BIN)/cosim compare scenarios/paper-s1.toml scenarios/paper-s2.toml scenarios/bias-only.toml \
		scenarios/hardware-s1.toml scenarios/hardware-s2.toml \
		-o results/comparison --jobs 2 --results-page docs/comparison.md

# The report tests drive a real headless Chromium (Debian's chromium package).
chromium:
	sh tools/install_chromium.sh

# The style and the layers are held by the tools (configured in pyproject.toml), and the
# documentation site builds (mkdocs.yml: a broken link or a page missing from the nav fails
# it; into site/, git-ignored); then the suite runs.
lint: $(INSTALLED)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(BIN)/lint-imports --no-cache
	# not --quiet: it hides the warnings from --strict too, so a broken link would pass
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

# Two pytest workers (pytest-xdist): most slow tests wait on child processes, timeouts
# and the browser, so two workers on two cores nearly halve the suite's wall time.
# A module's tests stay on one worker (--dist loadfile): its module fixtures are made once.
TEST_WORKERS ?= 2

# COSIM_REQUIRE_BROWSER: the browser tests fail, not skip, without the Chromium installed above.
# --durations=20: the slowest tests are listed at the end, where a suite that grows past its budget shows why.
test: kernels chromium lint
	COSIM_REQUIRE_BROWSER=1 $(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile --durations=20 -m "not other_pythons"

# The wheel under Python 3.12 and 3.13 (pyenv's), each in a fresh venv with every
# dependency from the registry: minutes per Python, so apart from `make test`.
test-pythons: $(INSTALLED)
	$(BIN)/python -m pytest -m other_pythons tests/e2e/test_wheel.py

# Mutation testing (docs/mutation.md): mutmut over the metrics, the mapping's conversions,
# the loop's error and zero-order hold, the sweep's sampling, the isolation's failure records
# and the design checks, with the fast tests that cover them; not part of `make test`.
# Budget: MUTATION_BUDGET seconds for mutmut (it stops there and the run fails: results so
# far are written); MUTATION_JOBS mutants at a time. Writes the score and the survivors
# into docs/mutation.md; fails on a survivor tools/mutation_accepted.toml does not accept.
# MUTATION_ARGS=--keep goes on from the last run's mutants/ (only the mutants not killed run).
MUTATION_BUDGET ?= 2400
MUTATION_JOBS ?= 2
MUTATION_ARGS ?=

mutation: kernels
	$(BIN)/python tools/mutation.py --budget $(MUTATION_BUDGET) --jobs $(MUTATION_JOBS) $(MUTATION_ARGS)

# The wheel (FMU sources and scenarios inside): dist/cartpendulum_cosim-<version>-py3-none-any.whl
dist: $(INSTALLED)
	rm -rf build/lib  # setuptools would package modules that no longer exist
	$(BIN)/python -m pip wheel --no-deps --no-build-isolation -w dist .

clean:
	rm -rf build results dist mutants site
