"""A parameter value the FMI type of its variable cannot hold is refused before the FMU gets it.

FMI 2 ``Integer`` and FMI 3 ``Int32`` are C ``int`` (32 bits), ``Int64`` 64 bits: ctypes
wraps a larger Python int silently, so 4294967300 = 2**32 + 4 used to reach the FMU as 4
while metadata.json recorded 4294967300. The bounds are the C types' own:
int32 -2147483648 .. 2147483647, int64 -9223372036854775808 .. 9223372036854775807.
The status test FMU's Integer ``mode`` declares no min/max, so only the type's range applies,
and ``fmi2GetInteger`` reads back what the FMU got.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from faults.fixtures import write_faulty_scenario

from cosim.errors import MappingError
from cosim.fmi import FmuPlant, PlantMapping
from cosim.fmi.mapping import type_range_problem

REPO = Path(__file__).resolve().parents[2]


def _plant(fmu: Path, mode: int) -> FmuPlant:
    default = PlantMapping.default()
    return FmuPlant(fmu, PlantMapping(default.inputs, default.outputs, {"mode": mode}))


@pytest.mark.parametrize(
    ("kind", "inside", "outside"),
    [
        ("Integer", (-2147483648, 2147483647), (-2147483649, 2147483648, 4294967300)),
        ("Int32", (-2147483648, 2147483647), (-2147483649, 2147483648)),
        ("Int64", (-9223372036854775808, 9223372036854775807), (-9223372036854775809, 9223372036854775808)),
        # FMI 3's other integer types (C int8_t .. uint64_t): 2**7 = 128, 2**15 = 32768, 2**16 = 65536, ...
        ("Int8", (-128, 127), (-129, 128)),
        ("UInt8", (0, 255), (-1, 256)),
        ("Int16", (-32768, 32767), (-32769, 32768)),
        ("UInt16", (0, 65535), (-1, 65536)),
        ("UInt32", (0, 4294967295), (-1, 4294967296)),
        ("UInt64", (0, 18446744073709551615), (-1, 18446744073709551616)),
    ],
)
def test_integer_types_hold_exactly_their_c_range(kind, inside, outside):
    for value in inside:
        assert type_range_problem("n", kind, value) is None
    for value in outside:
        problem = type_range_problem("n", kind, value)
        assert problem is not None and str(value) in problem and kind in problem


def test_a_real_parameter_refuses_an_integer_no_float64_holds():
    assert type_range_problem("x", "Real", 10**308) is None  # 1e308 < DBL_MAX = 1.797...e308
    problem = type_range_problem("x", "Float64", 10**309)
    assert problem is not None and "64-bit float" in problem


def test_an_int32_value_past_its_range_never_reaches_the_fmu(status_fmu):
    plant = _plant(status_fmu, 2147483647)  # the largest C int is set as it is
    try:
        plant.initialize(0.0)
        assert plant.fmi_calls.fmu.getInteger([10]) == [2147483647]
    finally:
        plant.close()
    with pytest.raises(MappingError) as caught:
        _plant(status_fmu, 4294967300)  # 2**32 + 4: wrapped to 4 before
    message = str(caught.value)
    assert "parameters.mode" in message and "4294967300" in message
    assert "-2147483648 to 2147483647" in message and "Integer" in message


def test_cosim_run_refuses_the_value_with_exit_2_naming_key_value_and_range(status_fmu, tmp_path):
    scenario = write_faulty_scenario(status_fmu, tmp_path / "s.toml", stop=0.1, step=0.01)
    done = subprocess.run(
        [
            *(sys.executable, "-m", "cosim", "run", str(scenario), "-o", str(tmp_path / "out"), "-q"),
            *("--set", "plant.parameters.mode=4294967300", "--set", "plant.plausibility='off'"),
            *("--unset", "plant.initial_state"),  # the status FMU takes no start values
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert done.returncode == 2, done.stderr
    assert "[plant.parameters].mode" in done.stderr and "4294967300" in done.stderr
    assert "-2147483648 to 2147483647" in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()  # refused before anything ran
