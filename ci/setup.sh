#!/usr/bin/env bash
# Set-up for a fresh machine: virtual environment in .venv, the project and its dependencies,
# and the plant FMU. Safe to run again: each step is quick when there is nothing to do.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON=${PYTHON:-python3}
# The toolchain: a C compiler (the FMU), mingw-w64 (its win64 binary) and venv; Debian's packages
# where they are missing.
missing=""
command -v gcc >/dev/null || missing="$missing gcc libc6-dev"
command -v x86_64-w64-mingw32-gcc >/dev/null || missing="$missing gcc-mingw-w64-x86-64-win32"
"$PYTHON" -c "import ensurepip, venv" 2>/dev/null || missing="$missing python3-venv"
if [ -n "$missing" ]; then
    echo "== installing$missing"
    sudo=""; [ "$(id -u)" -eq 0 ] || sudo=sudo
    $sudo apt-get update -qq
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
fi
if [ ! -x .venv/bin/python ]; then
    echo "== creating the virtual environment in .venv"
    "$PYTHON" -m venv .venv
fi
stamp=.venv/.hydrocyl-installed
lock=requirements/lock.txt
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ "$lock" -nt "$stamp" ]; then
    echo "== installing hydrocyl and its dependencies (the versions of $lock)"
    # every dependency, pip and the build backend included, at the lock's version; then the
    # project itself, built with that backend, adding nothing (refresh the lock: ci/lock.sh)
    .venv/bin/python -m pip install --quiet -r "$lock"
    .venv/bin/python -m pip install --quiet --no-deps --no-build-isolation -e .
    touch "$stamp"
fi
echo "== building the plant FMU"
.venv/bin/hydrocyl build-fmu
echo "== building the controller FMU and the scenario signals' FMU"
.venv/bin/hydrocyl build-fmu --model fmu_src/AdaptiveController --table models/controller.toml
.venv/bin/hydrocyl build-fmu --model fmu_src/ScenarioSignals --table models/scenario_signals.toml
