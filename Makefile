# Hornet SITL: one-command set-up, run and test.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# The versions CI tested (constraints.txt): a fresh machine builds and runs with the same ones.
PIP_INSTALL := $(PY) -m pip install --quiet --constraint constraints.txt

.PHONY: setup build run test test-pure lint bench clean

# (Re)create the virtual environment whenever pyproject.toml or the pins change.
$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP_INSTALL) --upgrade pip
	$(PIP_INSTALL) -e '.[build,test,interop]'
	$(PIP_INSTALL) --no-deps 'MAVProxy>=1.8.70'
	touch $(STAMP)

setup: $(STAMP)

# Compile the hot path (sitl/compiled.py lists it) with mypyc when a source changed. mypyc
# type-checks the modules first (mypy, pyproject.toml [tool.mypy]): a type error fails here.
# Without a C compiler it says so in one line and the interpreted sources run.
build: setup
	HORNET_PURE=1 $(PY) -m sitl.compile

# Start one vehicle on the default ports (Ctrl-C stops it).
run: build
	$(VENV)/bin/sitl

lint: setup
	$(PY) -m ruff check .

# The whole suite on the compiled build, then the quick subset on the interpreted sources.
test: lint build
	$(PY) -m pytest
	$(MAKE) --no-print-directory test-pure

test-pure: setup
	HORNET_PURE=1 $(PY) -m pytest -m "not slow and not interop" -q

# RotorPy, the peer of the physics bench, lives in bench/.venv, never in the project's env.
bench: build
	bash bench/setup_rotorpy.sh
	$(PY) bench/physics.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache .mypy_cache
