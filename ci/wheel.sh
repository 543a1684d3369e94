#!/usr/bin/env bash
# The test that a release works (make test runs it; docs/install.md): ci/dist.sh builds the sdist,
# from it the wheel and the release FMUs; the wheel goes into a fresh virtual environment
# outside the checkout, its dependencies at the lock's versions from the package registry, the
# wheel itself only from the folder it was built in (--no-index). Then, in an empty folder, with
# no compiler on PATH (gcc, cc and the others are traps that record any call), the commands a
# user of the wheel runs: run, reproduce (Fig. 1 alone), validate (a case for each FMI version),
# sweep (the shipped smoke spec), export-fmu, cross-check (each folder checked by fmpy's
# validate_test_fmu), export-ssp (the closed loop of Fig. 1 with the packaged controller and
# scenario FMUs), validate-controller (the controller FMU stepped against the Python controller,
# Fig. 1, fixed, 0.05 s) and hydrocyl.fmu_path() with fmpy. Fails when any of them fails, when a
# trap was called, or when a file in site-packages was added or changed.
set -euo pipefail
cd "$(dirname "$0")/.."
checkout=$(pwd)
PYTHON=${PYTHON:-python3}

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
bash ci/dist.sh "$work/dist"

echo "== a fresh virtual environment outside the checkout, the wheel installed into it"
"$PYTHON" -m venv --without-pip "$work/venv"
pip=("$checkout/.venv/bin/python" -m pip --python "$work/venv/bin/python")
# the wheel's own requirements (no extra), each at the lock's version
"$checkout/.venv/bin/python" - "$work"/dist/hydrocyl-*.whl > "$work/requirements.txt" <<'PY'
import sys
import zipfile
from email.parser import Parser

with zipfile.ZipFile(sys.argv[1]) as wheel:
    (name,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    metadata = Parser().parsestr(wheel.read(name).decode())
print("\n".join(r for r in metadata.get_all("Requires-Dist") if "extra ==" not in r))
PY
"${pip[@]}" install --quiet --no-compile -c requirements/lock.txt -r "$work/requirements.txt"
"${pip[@]}" install --quiet --no-compile --no-index --find-links "$work/dist" hydrocyl
"${pip[@]}" check
site=$("$work/venv/bin/python" -c 'import sysconfig; print(sysconfig.get_path("platlib"))')
listing() { (cd "$site" && find . -path '*/__pycache__' -prune -o -type f -printf '%p %s %T@\n' | sort); }
listing > "$work/site-before"

echo "== the wheel's commands, with no compiler and no checkout"
mkdir "$work/traps" "$work/user"
for compiler in gcc cc c99 clang tcc x86_64-w64-mingw32-gcc x86_64-linux-gnu-gcc; do
    printf '#!/bin/sh\necho "%s $*" >> %s\nexit 1\n' "$compiler" "$work/compiler-calls" \
        > "$work/traps/$compiler"
    chmod +x "$work/traps/$compiler"
done
user() { (cd "$work/user" && PATH="$work/venv/bin:$work/traps" "$@"); }
user hydrocyl run fig1 --out results
user hydrocyl reproduce --scenario fig1 --out reproduction > /dev/null
user hydrocyl validate --case step_positive
user hydrocyl validate --fmi-version 3 --case chirp
user hydrocyl sweep smoke --workers 1 --out sweep
user hydrocyl export-fmu --out exported
user hydrocyl cross-check --out cross-check
user hydrocyl export-ssp fig1 --mode fixed --out loop.ssp
user hydrocyl validate-controller --scenario fig1 --mode fixed --duration 0.05
user python - "$checkout" <<'PY'
import os
import sys
import zipfile
from pathlib import Path

import fmpy
from fmpy.cross_check.validate_vendor_repo import validate_test_fmu

import hydrocyl

checkout = Path(sys.argv[1])
package = Path(hydrocyl.__file__).parent
assert checkout not in package.parents and hydrocyl.paths.CHECKOUT is None, package
for version in (2, 3):
    fmu = hydrocyl.fmu_path(fmi_version=version)
    assert fmu.is_relative_to(package), fmu
    result = fmpy.simulate_fmu(str(fmu), stop_time=0.1, start_values={"U": 0.2})
    print(f"hydrocyl.fmu_path(fmi_version={version}) = {fmu}: y(0.1 s) = {result['y'][-1]:.4f} m")
    for model in (hydrocyl.PLANT_IDENTIFIER, hydrocyl.CONTROLLER_IDENTIFIER,
                  hydrocyl.SCENARIO_SIGNALS_IDENTIFIER):
        shipped = hydrocyl.fmu_path(version, model)
        exported = Path("exported") / f"{version}.0" / f"{model}.fmu"
        assert shipped.is_relative_to(package), shipped
        assert exported.read_bytes() == shipped.read_bytes(), exported
# the SSP holds the packaged FMUs
with zipfile.ZipFile("loop.ssp") as ssp:
    for model in (hydrocyl.PLANT_IDENTIFIER, hydrocyl.CONTROLLER_IDENTIFIER,
                  hydrocyl.SCENARIO_SIGNALS_IDENTIFIER):
        assert ssp.read(f"resources/{model}.fmu") == hydrocyl.fmu_path(2, model).read_bytes(), model
print("export-fmu and export-ssp: the packaged plant, controller and scenario FMUs")
# every cross-check folder, found by walking the layout as the cross-check repository's own
# check does (fmus/<version>/<type>/<platform>/<tool>/<tool version>/<model>)
folders = [Path(root) for root, _, _ in os.walk("cross-check/fmus")
           if len(Path(root).relative_to("cross-check/fmus").parts) == 6]
expected = {(v, t, p) for v in ("2.0", "3.0") for t in ("cs", "me") for p in ("linux64", "win64")}
found = {folder.relative_to("cross-check/fmus").parts[:3] for folder in folders}
assert found == expected, sorted(found ^ expected)
problems = [problem for folder in folders for problem in validate_test_fmu(str(folder))]
assert not problems, problems
print(f"{len(folders)} cross-check folders, validate_test_fmu: {len(problems)} problems")
for name in ("results/fig1_varying.json", "reproduction/results.md", "reproduction/fig1.png",
             "sweep/runs.csv"):
    assert Path(name).stat().st_size > 0, name
PY

echo "== nothing compiled, nothing written into the installed package"
if [ -e "$work/compiler-calls" ]; then
    echo "a compiler was called:" >&2
    cat "$work/compiler-calls" >&2
    exit 1
fi
listing > "$work/site-after"
if ! diff "$work/site-before" "$work/site-after" >&2; then
    echo "files in $site changed (above)" >&2
    exit 1
fi
echo "the wheel works without a compiler or a checkout"
