"""A scenario's ``[plant.initial_state]`` (SI) reaches the FMU as start values of the state
outputs the mapping names, or as the parameters its ``[initial_state]`` names, converted
with each SignalMap.

Checked on our FMU (FMI 2 and 3, identity mapping), on the vendor-style FMU (mm and
degrees, scale 0.001 and pi/180) and on the vendor FMUs that take their initial state from
start parameters through the mapping's [initial_state] (tests/fixtures/vendor_start),
against scipy's solve_ivp of eq. (1) from that state
(tests/fixtures/vendor_plant/reference.py), driven by the inputs the run recorded.
"""

from __future__ import annotations

import re
import zipfile

import numpy as np
import pytest
from vendor_plant.reference import Physics, simulate_piecewise

from cosim import load_scenario, run_scenario
from cosim.errors import MappingError

STATES = ["d", "theta", "d_dot", "theta_dot"]
Z0 = [0.12, 0.34, 0.23, -0.19]
H = 0.01

SCENARIO = f"""
[simulation]
stop = 0.5
step = {H}
[plant.initial_state]
d = {Z0[0]}
theta = {Z0[1]}
d_dot = {Z0[2]}
theta_dot = {Z0[3]}
[controller]
method = "open-loop"
u = {{ step_time = 0.2, before = 0.0, after = 5.0 }}
[output]
figures = false
report = false
"""


def _run(tmp_path, overrides=()):
    path = tmp_path / "initial.toml"
    path.write_text(SCENARIO)
    result = run_scenario(load_scenario(path, overrides), tmp_path / "out", progress=False)
    return result.dataframe()


def _check_against_eq_1(df):
    states = df[STATES].to_numpy()
    np.testing.assert_allclose(states[0], Z0, rtol=1e-15, atol=0)  # the initial state, read back in SI
    applied = df[["u_tilde", "F_dist", "tau_dist"]].to_numpy()[:-1]
    assert np.ptp(applied[:, 0]) == 5.0  # the step reached the plant
    reference = simulate_piecewise(Z0, H, applied, Physics())
    assert np.max(np.abs(states - reference)) <= 1e-6


@pytest.mark.parametrize("fmi", [2, 3])
def test_initial_state_reaches_our_fmu(tmp_path, fmi, fmu2_path, fmu3_path):
    _check_against_eq_1(_run(tmp_path, [f"plant.fmi={fmi}"]))


def test_initial_state_reaches_the_vendor_fmu_through_its_scale(tmp_path, vendor_fmu_path, vendor_mapping_path):
    df = _run(tmp_path, [f"plant.fmu='{vendor_fmu_path}'", f"plant.mapping='{vendor_mapping_path}'"])
    _check_against_eq_1(df)


@pytest.mark.parametrize("kind", ["me", "cs"])
def test_initial_state_reaches_an_fmu_that_takes_it_from_parameters(
    tmp_path, kind, vendor_start_fmu_path, vendor_start_cs_fmu_path, vendor_start_mapping_path
):
    """VendorStartCart(CS): outputs calculated from local states, the initial state from
    s_start (mm), phi_start (deg, phi = -theta), ...; the mapping's [initial_state] converts
    the scenario's SI values (its own default phi_start = 5 deg would show at t = 0)."""
    fmu = vendor_start_fmu_path if kind == "me" else vendor_start_cs_fmu_path
    df = _run(tmp_path, [f"plant.fmu='{fmu}'", f"plant.mapping='{vendor_start_mapping_path}'"])
    _check_against_eq_1(df)


def test_a_state_output_without_a_settable_start_names_the_initial_state_key(
    tmp_path, vendor_fmu_path, vendor_mapping_path
):
    """A vendor whose position output is calculated: the error names [plant.initial_state].d."""
    fixed = tmp_path / "CalculatedStart.fmu"
    with zipfile.ZipFile(vendor_fmu_path) as zin, zipfile.ZipFile(fixed, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb'(name="x_mm"[^>]*?)initial="exact"', rb'\1initial="calculated"', data)
                data = data.replace(b'<Real unit="mm" start="0"/>', b'<Real unit="mm"/>')
            zout.writestr(item, data)
    with pytest.raises(MappingError) as caught:
        _run(tmp_path, [f"plant.fmu='{fixed}'", f"plant.mapping='{vendor_mapping_path}'"])
    message = str(caught.value)
    assert (
        "initial.toml: [plant.initial_state].d = 0.12 (SI; the start value of 'x_mm', which outputs.d maps" in message
    )
    assert (
        "FMU variable 'x_mm' (causality 'output', variability 'continuous', initial 'calculated') cannot be set"
        in message
    )
    assert 'an output takes a start value only with initial="exact"' in message
