"""Every shipped scenario and every method of the study take the compiled loop, and give the
Python loop's rows (the reference implementation) to 1e-12 in every column.

Each scenario of scenarios/*.toml runs with its own controller and with each method of
cosim.study.methods in its place (the hardware scenarios put every method on the 30 N
actuator, the encoders, the velocity noise and the computation delay; step-response is
the open-loop input), shortened to 1.2 s (1201 rows: the sensor noise, the delays and
the rate limit are all at work by then) with a 1 s stream block, so that the kernel
runs more than one block. NaN must stand where the Python loop has NaN.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from loop_comparison import scenario_rows

from cosim.scenario import load_scenario
from cosim.study.methods import COMPARISON_METHODS, method_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
STOP = 1.2


def _rows(scenario, loop: str):
    return scenario_rows(scenario, loop, block_rows=1000)  # blocks of 1000 rows, as the streamed CSV


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_every_method_on_every_scenario_takes_the_compiled_loop_and_gives_the_python_rows(path):
    base = load_scenario(path, [f"simulation.stop={STOP}"])
    cases = [("own controller", base)] + [(m.id, method_scenario(base, m)) for m in COMPARISON_METHODS]
    for name, scenario in cases:
        python, expected = _rows(scenario, "python")
        compiled, got = _rows(scenario, "auto")
        if scenario.disturbance.friction:  # the one part without a compiled form: named, and why
            assert compiled.loop_used == "python", name
            assert compiled.loop_fallback.part == "disturbance (friction)", compiled.loop_fallback
            continue
        assert compiled.loop_used == "compiled", (name, compiled.loop_fallback)
        assert python.loop_used == "python"
        assert got.dtype.names == expected.dtype.names and len(got) == len(expected) == round(STOP * 1000) + 1
        for column in expected.dtype.names:
            np.testing.assert_allclose(got[column], expected[column], rtol=0, atol=1e-12, err_msg=f"{name}: {column}")
        assert np.ptp(got["u_tilde"]) > 1e-3, name  # the loop is doing something (step-response: from rest)
    if not base.hardware.is_identity:  # the hardware's columns are there, and at work
        assert {"u_delayed", "u_demand", "theta_meas"} <= set(got.dtype.names)
        assert np.any(got["u_delayed"] != got["u"]) and np.any(got["theta_meas"] != got["theta"])


@pytest.mark.parametrize(
    ("stem", "method"),
    [("hardware-s1", None), ("hardware-s1", "lqr"), ("step-response", None)],
    ids=["hardware-s1", "hardware-s1-lqr", "step-response"],
)
def test_jacobi_with_the_hardware_chain_and_the_open_loop_input_compiled_gives_the_python_rows(stem, method):
    """jacobi holds the controller's (or the open-loop input's) u one exchange, then the
    hardware chain acts on the held value: both loops in that order, to 1e-12."""
    overrides = [f"simulation.stop={STOP}", 'simulation.coupling="jacobi"']
    if method is not None:
        overrides.append(f'controller={{method = "{method}"}}')
    scenario = load_scenario(ROOT / "scenarios" / f"{stem}.toml", overrides)
    python, expected = _rows(scenario, "python")
    compiled, got = _rows(scenario, "auto")
    assert (python.loop_used, compiled.loop_used) == ("python", "compiled"), compiled.loop_fallback
    assert compiled.coupling == "jacobi"
    for column in expected.dtype.names:
        np.testing.assert_allclose(got[column], expected[column], rtol=0, atol=1e-12, err_msg=column)
    # the held u: row k carries what the controller gave at t_(k-1)
    assert np.ptp(got["u_tilde"]) > 1e-3
