#!/usr/bin/env bash
# Create bench/.venv with RotorPy (PyPI package `rotorpy`, 3.x) for bench/physics.py.
#
# RotorPy is a reference to measure against, not a dependency of Hornet SITL: it lives in its
# own virtual environment beside this script and never enters the project's .venv.
# Idempotent: when bench/.venv already imports rotorpy, nothing is installed.
#
# Usage: bash bench/setup_rotorpy.sh            (from the repository root or anywhere)
#        PYTHON=python3.12 bash bench/setup_rotorpy.sh   to choose the interpreter
set -euo pipefail

BENCH_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="$BENCH_DIR/.venv"
PYTHON="${PYTHON:-python3}"
ROTORPY_SPEC="${ROTORPY_SPEC:-rotorpy>=3,<4}"

if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c "import rotorpy" 2>/dev/null; then
    version="$("$VENV/bin/python" -c "from importlib.metadata import version; print(version('rotorpy'))")"
    echo "bench/.venv already has rotorpy $version: nothing to do"
    exit 0
fi

if [ ! -x "$VENV/bin/python" ]; then
    echo "creating $VENV with $("$PYTHON" --version 2>&1)"
    "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --upgrade pip
echo "installing $ROTORPY_SPEC and its dependencies into $VENV"
"$VENV/bin/python" -m pip install --quiet "$ROTORPY_SPEC"
"$VENV/bin/python" -c "import rotorpy.vehicles.multirotor" \
    || { echo "rotorpy installed but rotorpy.vehicles.multirotor does not import" >&2; exit 1; }
version="$("$VENV/bin/python" -c "from importlib.metadata import version; print(version('rotorpy'))")"
echo "bench/.venv ready: rotorpy $version"
