"""The FMU stays memory-safe whatever an importer does from its callbacks, and refuses a crafted
FMU state: the C importers tests/c/fmu_hostile.c (FMI 2.0) and tests/c/fmu3_hostile.c (FMI 3.0)
against the AddressSanitizer and UndefinedBehaviorSanitizer builds of both FMUs, compiled with
the same sanitizers (LeakSanitizer on: an instance freed from a callback is freed, once). Before
the fix, a logger that frees the instance on an error message gave a heap-use-after-free in
fail (instance.c), an intermediateUpdate callback that frees it one in intermediate_inputs_at
(fmi3Functions.c), and a state with m = -1 and a recomputed checksum was accepted."""
from __future__ import annotations

import os
import subprocess
import zipfile
from pathlib import Path

import pytest

from hydrocyl.fmu.build import FMI_HEADERS, SANITIZE_FLAGS, build_fmu, default_fmu_path
from hydrocyl.fmu.fmi3 import build_fmu3, default_fmu3_path
from hydrocyl.fmu.model import PLANT_MODEL
from hydrocyl.paths import CHECKOUT, PLANT_IDENTIFIER

DRIVERS = {2: ("fmu_hostile.c", f"binaries/linux64/{PLANT_IDENTIFIER}.so"),
           3: ("fmu3_hostile.c", f"binaries/x86_64-linux/{PLANT_IDENTIFIER}.so")}
CASES = {2: ["logger_frees", "logger_frees_then_calls", "free_memory_frees", "crafted_state"],
         3: ["intermediate_frees", "intermediate_frees_then_sets", "logger_frees",
             "crafted_state"]}


@pytest.mark.parametrize("version", [2, 3])
def test_hostile_callbacks_and_a_crafted_state_under_the_sanitizers(tmp_path, version):
    fmu = (default_fmu_path(PLANT_MODEL, sanitize=True) if version == 2
           else default_fmu3_path(PLANT_MODEL, sanitize=True))
    (build_fmu if version == 2 else build_fmu3)(sanitize=True)
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(tmp_path / "fmu")
    source, binary = DRIVERS[version]
    driver = tmp_path / "driver"
    subprocess.run(["gcc", "-std=c99", "-O1", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                    *SANITIZE_FLAGS, f"-I{tmp_path / 'fmu' / 'sources'}", f"-I{FMI_HEADERS}",
                    str(CHECKOUT / "tests" / "c" / source), "-o", str(driver), "-ldl"],
                   check=True)
    environment = os.environ | {"ASAN_OPTIONS": "detect_leaks=1:halt_on_error=1",
                                "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
    run = subprocess.run([str(driver), str(tmp_path / "fmu" / binary)], capture_output=True,
                         text=True, env=environment, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.splitlines() == [f"ok {case}" for case in CASES[version]]
    assert "Sanitizer" not in run.stderr, run.stderr
