#!/usr/bin/env bash
# Property-based FMI call-sequence test of every model of the generic FMI layer (the plant
# HydraulicCylinderLuGre, the controller AdaptiveController, the scenario signals ScenarioSignals)
# against their builds with AddressSanitizer and UndefinedBehaviorSanitizer, the two sanitizer
# builds of each model: FMI 2.0 (build/sanitize/) and FMI 3.0 (build/sanitize/fmi3/). A fixed
# budget of random call sequences, checked against the FMI 2.0 and the FMI 3.0 state machines
# (tests/fmu/test_fmu_fuzz.py, tests/fmu/test_fmu3_fuzz.py: the same state machines for the three
# models; the plant also with the seeded model exchange fuzz tests/fmu/test_fmu_fuzz_me.py, the
# fixed sequences of tests/fmu/test_fmu3.py and the intermediate update's tests); a sanitizer
# report aborts the run (and fails CI). Then the controller's FMI 2.0 sanitizer build in the
# closed loop against the Python controller. Writes the counts to build/fmu-fuzz-summary.json
# (FMI 2.0) and build/fmu3-fuzz-summary.json (FMI 3.0), an entry per run.
# Usage: ci/fuzz.sh [SEQUENCES [SEQUENCES3 [OTHERS]]] (defaults 2000 for the plant's FMI 2.0 run,
# 150 per FMI 3.0 run of the plant, 150 per run of the controller and of the scenario signals)
set -euo pipefail
cd "$(dirname "$0")/.."

sequences=${1:-2000}
sequences3=${2:-150}
others=${3:-150}
echo "== the sanitizer builds (FMI 2.0 and 3.0) of the plant, the controller, the scenario signals"
.venv/bin/hydrocyl build-fmu --sanitize
.venv/bin/hydrocyl build-fmu --model fmu_src/AdaptiveController --table models/controller.toml \
    --sanitize
.venv/bin/hydrocyl build-fmu --model fmu_src/ScenarioSignals \
    --table models/scenario_signals.toml --sanitize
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
export LD_PRELOAD="${preload# }"
# detect_leaks=0: Python's own allocations are not the FMUs'; the FMI 2.0 fuzz accounts for every
# block an FMU allocates through its callbacks instead (the FMI 3.0 FMUs malloc without callbacks:
# ci/memcheck.sh checks the plant's for leaks)
export ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export HYDROCYL_FUZZ_CONTROLLER_SEQUENCES="$others" HYDROCYL_FUZZ_SCENARIO_SEQUENCES="$others"
echo "== FMI 2.0 call-sequence fuzz of the ASan+UBSan builds: $sequences sequences of the plant," \
    "$others of the controller and of the scenario signals; the plant's model exchange fuzz"
HYDROCYL_FUZZ_FMU=build/sanitize/HydraulicCylinderLuGre.fmu \
HYDROCYL_FUZZ_CONTROLLER_FMU=build/sanitize/AdaptiveController.fmu \
HYDROCYL_FUZZ_SCENARIO_FMU=build/sanitize/ScenarioSignals.fmu \
HYDROCYL_FUZZ_SEQUENCES="$sequences" \
HYDROCYL_FUZZ_SUMMARY=build/fmu-fuzz-summary.json \
    .venv/bin/python -m pytest tests/fmu/test_fmu_fuzz.py tests/fmu/test_fmu_fuzz_me.py -q -s \
    -p no:cacheprovider -p no:randomly
echo "== FMI 3.0 call-sequence fuzz of the ASan+UBSan builds: $sequences3 sequences per interface" \
    "of the plant, $others of the controller and of the scenario signals (co-simulation), the" \
    "fixed sequences of tests/fmu/test_fmu3.py and the intermediate update's tests"
HYDROCYL_FUZZ_FMU3=build/sanitize/fmi3/HydraulicCylinderLuGre.fmu \
HYDROCYL_FUZZ_CONTROLLER_FMU3=build/sanitize/fmi3/AdaptiveController.fmu \
HYDROCYL_FUZZ_SCENARIO_FMU3=build/sanitize/fmi3/ScenarioSignals.fmu \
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
.venv/bin/hydrocyl validate-controller --duration 1.0 \
    --controller-fmu build/sanitize/AdaptiveController.fmu
