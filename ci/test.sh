#!/usr/bin/env bash
# The whole test suite, as CI runs it (the README's test command runs this).
# Fails when any step fails; pytest's "no tests collected" (exit 5) is a failure too.
# The main pytest run comes last, so that its summary closes the log.
set -euo pipefail
cd "$(dirname "$0")/.."

bash ci/setup.sh
echo "== validation of the plant FMU against the Python reference"
bash ci/validate.sh
echo "== validation of the controller FMU against the Python controller (Figs. 1-3)"
.venv/bin/hydrocyl validate-controller
echo "== memory check of the plant FMU"
bash ci/memcheck.sh
echo "== the win64 binary under wine against the linux64 binary"
bash ci/wine.sh
echo "== FMI call-sequence fuzz of the plant, controller and scenario-signals FMUs under ASan+UBSan"
bash ci/fuzz.sh
echo "== the release: sdist, wheel and FMUs; the wheel in a clean venv with no compiler"
bash ci/wheel.sh
echo "== pytest"
# in the order of the files (pytest-randomly, installed for shuffled runs, is off: docs/testing.md)
.venv/bin/python -m pytest -p no:randomly "$@"
