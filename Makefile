# Two entry points for a fresh machine: `make run` (the main job) and `make test`.
# Both create the virtual environment in .venv and install the project into it.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed

.PHONY: run test fmu clean

$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(INSTALLED)

fmu: $(INSTALLED)
	$(BIN)/cosim build-fmu --fmi 2
	$(BIN)/cosim build-fmu --fmi 3

run: $(INSTALLED)
	$(BIN)/cosim run scenarios/paper-s1.toml -o results

test: $(INSTALLED)
	$(BIN)/python -m pytest

clean:
	rm -rf build results
