#!/usr/bin/env bash
# Memory check of the plant FMU: the C driver tests/c/fmu_loop.c dlopens the built binary and
# loops over instantiate / initialize / step / get / FMU states / serialize / errors / free under
# valgrind; any memory error or leak fails. tests/c/fmu3_loop.c does the same with the FMI 3.0 FMU
# (co-simulation with and without intermediate update, and model exchange instances).
# tests/c/fmu_hostile.c and fmu3_hostile.c: importers that free the instance from their callbacks
# and hand in a crafted FMU state.
# Usage: ci/memcheck.sh [FMU] [LOOPS] [FMU3]
set -euo pipefail
cd "$(dirname "$0")/.."

fmu=${1:-build/HydraulicCylinderLuGre.fmu}
loops=${2:-20}
fmu3=${3:-build/fmi3/HydraulicCylinderLuGre.fmu}
if ! command -v valgrind >/dev/null; then
    echo "== installing valgrind"
    if [ "$(id -u)" -eq 0 ]; then
        apt-get update -qq && apt-get install -y -qq valgrind
    else
        sudo apt-get update -qq && sudo apt-get install -y -qq valgrind
    fi
fi

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
.venv/bin/python -m zipfile -e "$fmu" "$work/fmu"
fmi_headers=$(.venv/bin/python -c 'import fmpy, pathlib; print(pathlib.Path(fmpy.__file__).parent / "c-code")')
gcc -std=c99 -O1 -g -Wall -Wextra -Wpedantic -Werror -I "$work/fmu/sources" -I "$fmi_headers" \
    tests/c/fmu_loop.c -o "$work/fmu_loop" -ldl -lm
echo "== valgrind over $loops instantiate/step/state/free loops of $fmu"
valgrind --quiet --leak-check=full --error-exitcode=1 \
    "$work/fmu_loop" "$work/fmu/binaries/linux64/HydraulicCylinderLuGre.so" "$loops"

.venv/bin/python -m zipfile -e "$fmu3" "$work/fmu3"
gcc -std=c99 -O1 -g -Wall -Wextra -Wpedantic -Werror -I "$work/fmu3/sources" -I "$fmi_headers" \
    tests/c/fmu3_loop.c -o "$work/fmu3_loop" -ldl -lm
echo "== valgrind over $loops co-simulation/model-exchange loops of $fmu3 (FMI 3.0)"
valgrind --quiet --leak-check=full --error-exitcode=1 \
    "$work/fmu3_loop" "$work/fmu3/binaries/x86_64-linux/HydraulicCylinderLuGre.so" "$loops"

# importers that free the instance from their callbacks and hand in a crafted FMU state
# (tests/fmu/test_fmu_hostile.py runs the same against the sanitizer builds)
gcc -std=c99 -O1 -g -Wall -Wextra -Wpedantic -Werror -I "$work/fmu/sources" -I "$fmi_headers" \
    tests/c/fmu_hostile.c -o "$work/fmu_hostile" -ldl
gcc -std=c99 -O1 -g -Wall -Wextra -Wpedantic -Werror -I "$work/fmu3/sources" -I "$fmi_headers" \
    tests/c/fmu3_hostile.c -o "$work/fmu3_hostile" -ldl
echo "== valgrind over the hostile importers of $fmu and $fmu3"
valgrind --quiet --leak-check=full --error-exitcode=1 \
    "$work/fmu_hostile" "$work/fmu/binaries/linux64/HydraulicCylinderLuGre.so"
valgrind --quiet --leak-check=full --error-exitcode=1 \
    "$work/fmu3_hostile" "$work/fmu3/binaries/x86_64-linux/HydraulicCylinderLuGre.so"

echo "== valgrind over the closed loop in C (tests/c/closed_loop.c): the plant, controller and" \
    "scenario-signals FMUs, Fig. 2, varying, every sensor noisy, 0.2 s, two whole runs"
gcc -std=c99 -O1 -g -Wall -Wextra -Wpedantic -Werror -I "$fmi_headers" tests/c/closed_loop.c \
    -o "$work/closed_loop" -ldl
.venv/bin/python -c "
import sys
from pathlib import Path
from hydrocyl.cli.bench_compiled import write_plan
from hydrocyl.cosim.scenario import load_scenario
scenario = load_scenario('fig2', {'duration': 0.2}).with_mode('varying').with_noise_case('all_sensors')
write_plan(scenario, True, Path(sys.argv[1]))" "$work/loop"
valgrind --quiet --leak-check=full --error-exitcode=1 \
    "$work/closed_loop" "$work/loop/plan.txt" "$work/loop/y.csv" 2 >/dev/null
