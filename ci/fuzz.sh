#!/usr/bin/env bash
# Property-based FMI call-sequence test of the plant FMU (tests/fmu/test_fmu_fuzz.py: co-simulation;
# tests/fmu/test_fmu_fuzz_me.py: model exchange, seeded) against the build with AddressSanitizer and
# UndefinedBehaviorSanitizer: a fixed budget of random call sequences, checked against the FMI 2.0
# state machines; a sanitizer report aborts the run (and fails CI). Then the same for FMI 3.0
# against its sanitizer build: the random sequences of tests/fmu/test_fmu3_fuzz.py (a co-simulation
# and a model exchange run, checked against the FMI 3.0 state machine) and the fixed sequences of
# tests/fmu/test_fmu3.py. Then the controller FMU's sanitizer build: random FMI 2.0 call sequences
# (tests/fmu/test_controller_fmu_fuzz.py) and the closed loop against the Python controller.
# Writes the counts to build/fmu-fuzz-summary.json (FMI 2.0) and build/fmu3-fuzz-summary.json
# (FMI 3.0). Usage: ci/fuzz.sh [SEQUENCES [SEQUENCES3]] (defaults 2000 and 150 per FMI 3.0 run)
set -euo pipefail
cd "$(dirname "$0")/.."

sequences=${1:-2000}
sequences3=${2:-150}
.venv/bin/hydrocyl build-fmu --sanitize
# Python itself is not instrumented: the sanitizer runtimes must be loaded first.
preload=""
for runtime in libasan.so libubsan.so; do
    path=$(gcc -print-file-name="$runtime")
    if [ ! -f "$path" ]; then
        echo "ci/fuzz.sh: gcc has no $runtime (install libasan and libubsan)" >&2
        exit 1
    fi
    preload="$preload $path"
done
echo "== FMI call-sequence fuzz of the ASan+UBSan build: $sequences sequences"
# detect_leaks=0: Python's own allocations are not the FMU's; the test accounts for every block
# the FMU allocates through its callbacks instead.
LD_PRELOAD="${preload# }" \
ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1 \
UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
HYDROCYL_FUZZ_FMU=build/sanitize/HydraulicCylinderLuGre.fmu \
HYDROCYL_FUZZ_SEQUENCES="$sequences" \
HYDROCYL_FUZZ_SUMMARY=build/fmu-fuzz-summary.json \
    .venv/bin/python -m pytest tests/fmu/test_fmu_fuzz.py tests/fmu/test_fmu_fuzz_me.py -q -s \
    -p no:cacheprovider -p no:randomly
echo "== FMI 3.0 call-sequence fuzz of the ASan+UBSan build: $sequences3 sequences per interface," \
    "the fixed sequences of tests/fmu/test_fmu3.py and the intermediate update's tests"
# (detect_leaks=0 as above; the FMI 3.0 FMU mallocs without callbacks: ci/memcheck.sh checks
# it for leaks)
LD_PRELOAD="${preload# }" \
ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1 \
UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
HYDROCYL_FUZZ_FMU3=build/sanitize/fmi3/HydraulicCylinderLuGre.fmu \
HYDROCYL_FUZZ_SEQUENCES="$sequences3" \
HYDROCYL_FUZZ3_SUMMARY=build/fmu3-fuzz-summary.json \
    .venv/bin/python -m pytest tests/fmu/test_fmu3_fuzz.py tests/fmu/test_fmu3.py \
    tests/fmu/test_fmu3_intermediate_update.py \
    -k "test_random_fmi3_call_sequences or test_sequence_ or intermediate" -q -s \
    -p no:cacheprovider -p no:randomly
echo "== the controller FMU's ASan+UBSan build in the closed loop: hydrocyl validate-controller" \
    "(Figs. 1-3, every adaptive mode and noise case, 1 s each)"
# (not a fuzz of call sequences: the controller's arithmetic, rings and noise under the
# sanitizers, against the Python controller)
.venv/bin/hydrocyl build-fmu --model fmu_src/AdaptiveController --table models/controller.toml \
    --sanitize --fmi-version 2
echo "== the controller FMU's ASan+UBSan build: random FMI 2.0 call sequences" \
    "(tests/fmu/test_controller_fmu_fuzz.py, reduced: one instance, the state machine's table)"
LD_PRELOAD="${preload# }" \
ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1 \
UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
HYDROCYL_FUZZ_CONTROLLER_FMU=build/sanitize/AdaptiveController.fmu \
    .venv/bin/python -m pytest tests/fmu/test_controller_fmu_fuzz.py -q -s \
    -p no:cacheprovider -p no:randomly
LD_PRELOAD="${preload# }" \
ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1 \
UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    .venv/bin/hydrocyl validate-controller --duration 1.0 \
    --controller-fmu build/sanitize/AdaptiveController.fmu
