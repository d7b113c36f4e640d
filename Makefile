# Hornet SITL: one-command set-up, run and test.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup run test lint bench clean

# (Re)create the virtual environment whenever pyproject.toml changes.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,interop]'
	$(PY) -m pip install --quiet --no-deps 'MAVProxy>=1.8.70'
	touch $(STAMP)

setup: $(STAMP)

# Start one vehicle on the default ports (Ctrl-C stops it).
run: setup
	$(VENV)/bin/sitl

lint: setup
	$(PY) -m ruff check .

test: setup lint
	$(PY) -m pytest

# RotorPy, the peer of the physics bench, lives in bench/.venv, never in the project's env.
bench: setup
	bash bench/setup_rotorpy.sh
	$(PY) bench/physics.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
