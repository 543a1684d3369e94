#!/usr/bin/env bash
# The plant FMUs' Windows binaries against their Linux binaries. The generic co-simulation
# drivers tests/c/fmi2_cs_driver.c (FMI 2.0) and tests/c/fmi3_cs_driver.c (FMI 3.0), compiled
# with gcc and with mingw-w64, step the .so natively and the .dll under wine (a fresh 64-bit
# prefix in a temporary directory, no display needed) through the same input signal;
# ci/compare_driver_outputs.py then demands every printed number of the two runs to agree within
# 4 ulps. The 2.0 and the 3.0 FMU share their co-simulation code, so their native runs must also
# be bit-identical (0 ulps). The 3.0 FMU runs a second time with its intermediate update (the
# inputs' wave evaluated inside each step by the driver's callback). Usage:
# ci/wine.sh [FMU2] [FMU3] [STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."

fmu2=${1:-build/HydraulicCylinderLuGre.fmu}
fmu3=${2:-build/fmi3/HydraulicCylinderLuGre.fmu}
steps=${3:-2000}
step_size=0.001
# input name:offset:amplitude:period in steps (triangle waves: valve signal and a force in N)
signals="U:0:0.8:250 F_d:0:300:700"
wine_time_limit=300  # s; a fresh prefix takes a few seconds, a hang would take forever

if ! command -v wine >/dev/null; then
    if ! command -v apt-get >/dev/null && [ -z "${CI:-}" ]; then
        echo "ci/wine.sh: skipped: wine is not installed and there is no apt-get to install" \
             "Debian's wine and wine64" >&2
        exit 0
    fi
    echo "== installing wine"
    sudo=""; [ "$(id -u)" -eq 0 ] || sudo=sudo
    $sudo apt-get update -qq
    $sudo env DEBIAN_FRONTEND=noninteractive \
        apt-get install -y -qq --no-install-recommends wine wine64
fi

work=$(mktemp -d)
# WINEARCH=win64: Debian's wine64 alone has no 32-bit half (the prefix set-up still says it cannot
# open syswow64\rundll32.exe: harmless, nothing here is 32-bit); mscoree/mshtml disabled: no offer
# to install Mono or Gecko into the fresh prefix.
export WINEPREFIX="$work/wineprefix" WINEARCH=win64 WINEDEBUG=-all
export WINEDLLOVERRIDES="mscoree,mshtml="
cleanup() { wineserver -k 2>/dev/null || true; rm -rf "$work"; }
trap cleanup EXIT

fmi_headers=$(.venv/bin/python -c \
    'import fmpy, pathlib; print(pathlib.Path(fmpy.__file__).parent / "c-code")')
flags=(-std=c99 -O2 -Wall -Wextra -Wpedantic -Werror -I "$fmi_headers")

# check_fmu FMU NAME [DRIVER_FLAG]: runs FMU's Linux binary natively and its Windows binary under
# wine with the driver of its FMI version (and DRIVER_FLAG); leaves the outputs in
# $work/NAME-linux.txt and -windows.txt.
check_fmu() {
    local fmu=$1 name=$2 flag=${3:-} info version identifier guid outputs inputs driver linux
    local windows
    .venv/bin/python -m zipfile -e "$fmu" "$work/$name"
    # FMI version, identifier, GUID or instantiation token, output value references and the
    # driver's input arguments, from the FMU (the output names into $work/NAME-outputs.txt)
    # shellcheck disable=SC2086  # $signals is a list of arguments
    info=$(.venv/bin/python - "$work/$name" $signals <<'PY'
import sys
from fmpy import read_model_description
md = read_model_description(sys.argv[1])
vr = {v.name: v.valueReference for v in md.modelVariables}
outputs = ",".join(str(v.valueReference) for v in md.modelVariables if v.causality == "output")
inputs = [f"{vr[name]}:{rest}" for name, rest in (s.split(":", 1) for s in sys.argv[2:])]
names = [v.name for v in md.modelVariables if v.causality == "output"]
open(f"{sys.argv[1]}-outputs.txt", "w").write("\n".join(names) + "\n")
print(md.fmiVersion[0], md.coSimulation.modelIdentifier, md.guid, outputs, " ".join(inputs))
PY
)
    read -r version identifier guid outputs inputs <<< "$info"
    # the binary folders' names: FMI 2.0's platform names, FMI 3.0's architecture-os pairs
    if [ "$version" = 2 ]; then linux=linux64 windows=win64; else
        linux=x86_64-linux windows=x86_64-windows; fi
    driver=tests/c/fmi${version}_cs_driver.c
    local so="$work/$name/binaries/$linux/$identifier.so"
    local dll="$work/$name/binaries/$windows/$identifier.dll"
    if [ ! -f "$dll" ]; then
        echo "ci/wine.sh: $fmu has no binaries/$windows/$identifier.dll (hydrocyl build-fmu" \
             "adds it when x86_64-w64-mingw32-gcc is installed; ci/setup.sh installs it)" >&2
        exit 1
    fi
    gcc "${flags[@]}" "$driver" -o "$work/$name-driver" -ldl
    # mingw's own C99 printf/strtod (not msvcrt's), static: the .exe needs no mingw DLL either
    x86_64-w64-mingw32-gcc "${flags[@]}" -D__USE_MINGW_ANSI_STDIO=1 "$driver" \
        -o "$work/$name-driver.exe" -static

    # shellcheck disable=SC2086  # $flag: none or one argument; $inputs: a list of arguments
    "$work/$name-driver" $flag "$so" "$guid" "$step_size" "$steps" "$outputs" $inputs \
        > "$work/$name-linux.txt"
    echo "== FMI $version: $(basename "$driver")${flag:+ $flag} for win64 under $(wine --version):" \
         "$steps steps of $fmu's $windows DLL"
    local start_ms elapsed_ms
    start_ms=$(( $(date +%s%N) / 1000000 ))
    # shellcheck disable=SC2086
    timeout "$wine_time_limit" wine "$work/$name-driver.exe" $flag "Z:${dll//\//\\}" "$guid" \
        "$step_size" "$steps" "$outputs" $inputs > "$work/$name-windows.txt"
    elapsed_ms=$(( $(date +%s%N) / 1000000 - start_ms ))
    printf '   wine took %d.%d s (prefix creation included if first; limit %d s)\n' \
        $((elapsed_ms / 1000)) $((elapsed_ms % 1000 / 100)) "$wine_time_limit"
    .venv/bin/python ci/compare_driver_outputs.py "$work/$name-linux.txt" \
        "$work/$name-windows.txt"
}

check_fmu "$fmu2" fmi2
check_fmu "$fmu3" fmi3
check_fmu "$fmu3" fmi3-intermediate --intermediate
if cmp -s "$work/fmi3-linux.txt" "$work/fmi3-intermediate-linux.txt"; then
    echo "ci/wine.sh: the intermediate update changed nothing: the callback was not used" >&2
    exit 1
fi
echo "== FMI 3.0 against FMI 2.0, both native: the same co-simulation code, bit for bit"
diff "$work/fmi2-outputs.txt" "$work/fmi3-outputs.txt" \
    || { echo "ci/wine.sh: the two FMUs' outputs differ in names or order" >&2; exit 1; }
.venv/bin/python ci/compare_driver_outputs.py "$work/fmi2-linux.txt" "$work/fmi3-linux.txt" \
    --max-ulps 0
