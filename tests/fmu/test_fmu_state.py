"""canGetAndSetFMUstate and canSerializeFMUstate: restoring gives bit-identical results, also in
another process; foreign, truncated and corrupted buffers are rejected with fmi2Error, and so is a
crafted one (its checksum recomputed) with a parameter initialization refuses."""
from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from support import ERROR, Plant, unzipped

STIFF = {"E_oil": 1.8e9, "sigma_0": 1e6, "sigma_1": 100.0}


def _inputs(k: int) -> dict[str, float]:
    return {"U": 0.6 * math.sin(0.013 * k) - 0.1, "F_d": 500.0 + 200.0 * math.sin(0.007 * k)}


def _continue(plant: Plant, first: int, count: int) -> list[list[float]]:
    rows = []
    for k in range(first, first + count):
        plant.set(**_inputs(k))
        plant.step(1e-3)
        rows.append(plant.get())
    return rows


@pytest.mark.parametrize("parameters", [{}, STIFF])
def test_restoring_a_state_and_stepping_again_is_bit_identical(parameters):
    plant = Plant().start(parameters)
    _continue(plant, 0, 150)
    saved = plant.fmu.getFMUstate()
    time = plant.time
    first = _continue(plant, 150, 150)
    plant.fmu.setFMUstate(saved)
    plant.time = time
    again = _continue(plant, 150, 150)
    assert again == first
    # the same through a serialized copy
    blob = plant.fmu.serializeFMUstate(saved)
    plant.fmu.setFMUstate(plant.fmu.deSerializeFMUstate(blob))
    plant.time = time
    assert _continue(plant, 150, 150) == first
    plant.fmu.freeFMUstate(saved)
    plant.free()


_OTHER_PROCESS = """
import json, sys
sys.path[:0] = [{tests!r}, {support!r}]
from support import Plant
from test_fmu_state import _continue
plant = Plant(unzip_directory={unzipped!r})
blob = open({blob!r}, "rb").read()
state = plant.fmu.deSerializeFMUstate(blob)
plant.fmu.setFMUstate(state)
plant.time = {time!r}
rows = _continue(plant, 150, 100)
print(json.dumps([[x.hex() for x in row] for row in rows]))
"""


def test_a_serialized_state_restores_in_another_process(tmp_path):
    plant = Plant().start(STIFF)
    _continue(plant, 0, 150)
    state = plant.fmu.getFMUstate()
    saved_time = plant.time
    blob_file = tmp_path / "state.bin"
    blob_file.write_bytes(plant.fmu.serializeFMUstate(state))
    expected = [[x.hex() for x in row] for row in _continue(plant, 150, 100)]
    script = _OTHER_PROCESS.format(tests=str(Path(__file__).parent), support=str(Path(__file__).parents[1]),
                                   unzipped=str(unzipped()),
                                   blob=str(blob_file), time=saved_time)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == expected
    plant.fmu.freeFMUstate(state)
    plant.free()


def _rejected(blob: bytes) -> str:
    plant = Plant().start()
    with pytest.raises(FMICallException) as info:
        plant.fmu.deSerializeFMUstate(blob)
    assert info.value.status == ERROR
    message = plant.texts("logStatusError")[-1]
    plant.free()
    return message


def test_foreign_truncated_and_corrupted_buffers_are_rejected():
    plant = Plant().start()
    _continue(plant, 0, 10)
    state = plant.fmu.getFMUstate()
    blob = bytes(plant.fmu.serializeFMUstate(state))
    plant.fmu.freeFMUstate(state)
    plant.free()
    assert "truncated" in _rejected(blob[:-1])
    assert "truncated" in _rejected(blob + b"\0")
    assert "not a serialized state of this FMU" in _rejected(b"\x42" * len(blob))
    corrupted = bytearray(blob)
    corrupted[len(blob) // 2] ^= 0x01
    assert "checksum" in _rejected(bytes(corrupted))


def _fnv1a(data: bytes) -> int:
    """The checksum fmu_state.c ends a serialized state with (FNV-1a, 64 bits)."""
    value = 14695981039346656037
    for byte in data:
        value = ((value ^ byte) * 1099511628211) % 2 ** 64
    return value


def _crafted(blob: bytes, before: float, after: float) -> bytes:
    """The state with the double ``before`` (once in it) replaced and its checksum recomputed."""
    old, new = struct.pack("=d", before), struct.pack("=d", after)
    assert blob[:-8].count(old) == 1
    body = blob[:-8].replace(old, new)
    return body + struct.pack("=Q", _fnv1a(body))


@pytest.mark.parametrize("mass, refused", [(-1.0, "parameter m = -1 must be positive"),
                                           (52.0, None)])
def test_a_crafted_state_gets_the_checks_of_initialization(mass, refused):
    """A serialized state whose checksum is recomputed after m was changed passes the checksum,
    and then the parameter checks of initialization: m = -1 is refused, m = 52 restored."""
    marked = 51.234567891
    plant = Plant().start({"m": marked})
    _continue(plant, 0, 5)
    state = plant.fmu.getFMUstate()
    blob = _crafted(bytes(plant.fmu.serializeFMUstate(state)), marked, mass)
    plant.fmu.freeFMUstate(state)
    plant.free()
    if refused:
        assert _rejected(blob) == f"fmi2DeSerializeFMUstate: the serialized state's {refused}"
    else:
        plant = Plant().start()
        plant.fmu.setFMUstate(plant.fmu.deSerializeFMUstate(blob))
        assert plant.get("m") == [mass]
        plant.free()


def test_a_state_taken_before_initialization_restores_that_mode():
    plant = Plant()
    plant.fmu.setupExperiment()
    fresh = plant.fmu.getFMUstate()
    plant.start({"m": 80.0})
    _continue(plant, 0, 5)
    plant.fmu.setFMUstate(fresh)  # back to instantiated: parameters are settable again
    plant.set(m=60.0)
    plant.fmu.enterInitializationMode()
    plant.fmu.exitInitializationMode()
    assert plant.get("m") == [60.0]
    plant.fmu.freeFMUstate(fresh)
    plant.free()
