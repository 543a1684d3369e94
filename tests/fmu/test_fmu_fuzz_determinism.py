"""The FMI call-sequence fuzzes (tests/fmu/test_fmu_fuzz.py: FMI 2.0, its run of each model;
tests/fmu/test_fmu3_fuzz.py: FMI 3.0, both of its runs) make the same calls whatever ran before
them in the process. In a
suite, the tests before them have imported the project's modules (Hypothesis reads literals from
the modules loaded) and allocated and freed memory (FMU states get other addresses): each fuzz
is run alone and after both, in fresh interpreters, and the digests of their calls (function,
state, status of each, in order) must be equal."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fuzz_common import FUZZ_MODELS
from test_fmu3_fuzz import RUNS as FMI3_RUNS

TESTS = Path(__file__).parent
SEQUENCES = 40   # the plant's; the controller's and the scenario signals' OTHER_SEQUENCES
OTHER_SEQUENCES = 20

# argv[1]: "alone", or "after_the_rest" (every project module imported, the heap churned first)
RUN_FUZZ = """
import ctypes, importlib, pkgutil, sys
import pytest
if sys.argv[1] == "after_the_rest":
    import hydrocyl
    for package in (hydrocyl,):
        for module in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if not module.name.endswith("__main__"):
                importlib.import_module(module.name)
    libc = ctypes.CDLL(None)
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    blocks = [libc.malloc(16 + 24 * (i % 50)) for i in range(3000)]
    for block in blocks[::2]:
        libc.free(block)
sys.exit(pytest.main([sys.argv[2], "-q", "-p", "no:randomly", "-p", "no:cacheprovider"]))
"""
# each fuzz: its test, the variable that names its summary file, its runs (the summary holds an
# entry per run)
FUZZES = {
    "fmi2": ("test_fmu_fuzz.py", "HYDROCYL_FUZZ_SUMMARY",
             tuple(model.identifier for model in FUZZ_MODELS)),
    "fmi3": ("test_fmu3_fuzz.py", "HYDROCYL_FUZZ3_SUMMARY",
             tuple(f"{model.identifier} {interface}" for model, interface in FMI3_RUNS)),
}
BUDGETS = {"HYDROCYL_FUZZ_SEQUENCES": SEQUENCES,
           "HYDROCYL_FUZZ_CONTROLLER_SEQUENCES": OTHER_SEQUENCES,
           "HYDROCYL_FUZZ_SCENARIO_SEQUENCES": OTHER_SEQUENCES}


def fuzz_summaries(fuzz: str, order: str, tmp_path: Path) -> dict[str, dict]:
    """The summary of each run of the fuzz, run in a fresh interpreter."""
    test, summary_variable, runs = FUZZES[fuzz]
    summary = tmp_path / f"{fuzz}-{order}.json"
    environment = dict(os.environ, **{budget: str(n) for budget, n in BUDGETS.items()},
                       **{summary_variable: str(summary)})
    result = subprocess.run([sys.executable, "-c", RUN_FUZZ, order, str(TESTS / test)],
                            env=environment, cwd=TESTS.parents[1], capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, f"fuzz run {order} failed:\n{result.stdout}{result.stderr}"
    written = json.loads(summary.read_text())
    return {run: written[run] for run in runs}


@pytest.mark.parametrize("fuzz", list(FUZZES))
def test_fuzz_makes_the_same_calls_alone_and_after_the_rest_of_the_suite(fuzz, tmp_path):
    alone = fuzz_summaries(fuzz, "alone", tmp_path)
    other = fuzz_summaries(fuzz, "after_the_rest", tmp_path)
    assert alone.keys() == other.keys()
    for run in alone:
        assert alone[run]["calls"] > OTHER_SEQUENCES   # (sequences of real calls were made)
        assert (other[run]["sequences"], other[run]["calls"], other[run]["outcomes"]) == \
            (alone[run]["sequences"], alone[run]["calls"], alone[run]["outcomes"]), run
        assert other[run]["call_digest"] == alone[run]["call_digest"], run
