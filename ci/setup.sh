#!/usr/bin/env bash
# Set-up for a fresh machine: virtual environment in .venv, the project and its dependencies,
# and the plant FMU. Safe to run again: each step is quick when there is nothing to do.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    echo "== creating the virtual environment in .venv"
    "$PYTHON" -m venv .venv
fi
stamp=.venv/.hydrocyl-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    echo "== installing hydrocyl and its dependencies"
    .venv/bin/python -m pip install --quiet --upgrade pip
    .venv/bin/python -m pip install --quiet -e ".[test]"
    touch "$stamp"
fi
if .venv/bin/hydrocyl build-fmu --help >/dev/null 2>&1; then
    echo "== building the plant FMU"
    .venv/bin/hydrocyl build-fmu
fi
