"""FmuPlant on the vendor-style ME-only FMU (mm, degrees, N.mm) through its mapping file.

The reference is scipy's solve_ivp of eq. (1) in SI (tests/fixtures/vendor_plant/reference.py),
so the test checks the FMU, the unit conversions of the mapping and the adapter's
Model Exchange integrator together.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.validation import validate_fmu
from vendor_plant.reference import simulate_piecewise

from cosim.errors import FmuError, SimulationError
from cosim.fmi import FmuPlant, PlantMapping, SignalMap

H = 1e-3
DEG = math.pi / 180.0
Z0_SI = np.array([-0.05, 8.0 * DEG, 0.1, -20.0 * DEG])
#: Z0_SI as start values of the vendor's state outputs, in its units (mm, deg)
START_VENDOR_UNITS = {"x_mm": -50.0, "phi_deg": 8.0, "v_mm_s": 100.0, "omega_deg_s": -20.0}


def _mapping(vendor_mapping_path, **parameters) -> PlantMapping:
    base = PlantMapping.from_toml(vendor_mapping_path)
    return PlantMapping(base.inputs, base.outputs, parameters={**base.parameters, **START_VENDOR_UNITS, **parameters})


def _inputs(n: int) -> np.ndarray:
    """u, F_dist, tau_dist (SI), piecewise constant with switches on the grid."""
    t = np.arange(n) * H
    inputs = np.zeros((n, 3))
    inputs[(t >= 0.3) & (t < 0.9), 0] = 15.0
    inputs[(t >= 0.9) & (t < 1.5), 0] = -10.0
    inputs[(t >= 0.5) & (t < 1.0), 1] = 2.0
    inputs[(t >= 1.2) & (t < 1.7), 2] = 0.3  # N.m = 300 N.mm in the FMU
    return inputs


def _run(fmu, mapping, inputs) -> np.ndarray:
    with FmuPlant(fmu, mapping) as plant:
        plant.initialize(0.0)
        out = [plant.outputs()]
        for k, row in enumerate(inputs):
            plant.set_inputs(row)
            plant.do_step(k * H, H)
            out.append(plant.outputs())
    return np.array(out)


def test_vendor_fmu_is_valid_me_only(vendor_fmu_path, vendor_mapping_path):
    assert validate_fmu(str(vendor_fmu_path)) == []
    with FmuPlant(vendor_fmu_path, PlantMapping.from_toml(vendor_mapping_path)) as plant:
        assert (plant.info.has_cs, plant.info.has_me) == (False, True)
        assert plant.interface_used == "me"  # "auto" on an ME-only FMU


def test_open_loop_in_si_matches_solve_ivp(vendor_fmu_path, vendor_mapping_path):
    inputs = _inputs(2000)
    y = _run(vendor_fmu_path, _mapping(vendor_mapping_path), inputs)
    reference = simulate_piecewise(Z0_SI, H, inputs)
    assert np.abs(y[0] - Z0_SI).max() < 1e-15
    error = np.abs(y - reference).max(axis=0)
    # required: 1e-6; the adapter's DOPRI5 at rtol 1e-10 does far better, and must keep doing so
    assert np.all(error < 1e-9), error
    # the torque input (N.mm in the FMU) matters: without it the trajectory is visibly different
    no_torque = inputs.copy()
    no_torque[:, 2] = 0.0
    assert np.abs(y - simulate_piecewise(Z0_SI, H, no_torque)).max() > 1e-4


def test_sign_flipped_mapping(vendor_fmu_path, vendor_mapping_path):
    """A mapping that reverses the cart axis: SI d = -x_mm/1000, u = -F_motor."""
    base = PlantMapping.from_toml(vendor_mapping_path)
    inputs_map = dict(base.inputs)
    outputs_map = dict(base.outputs)
    inputs_map["u"] = SignalMap("F_motor", scale=-1.0)
    inputs_map["F_dist"] = SignalMap("F_load", scale=-1.0)
    outputs_map["d"] = SignalMap("x_mm", scale=-0.001)
    outputs_map["d_dot"] = SignalMap("v_mm_s", scale=-0.001)
    outputs_map["theta"] = SignalMap("phi_deg", scale=-DEG)
    outputs_map["theta_dot"] = SignalMap("omega_deg_s", scale=-DEG)
    inputs_map["tau_dist"] = SignalMap("M_load", scale=-0.001)
    flipped = PlantMapping(inputs_map, outputs_map, parameters={**base.parameters, **START_VENDOR_UNITS})
    inputs = _inputs(1200)
    y = _run(vendor_fmu_path, flipped, inputs)
    # mirrored plant: the same physics in mirrored coordinates
    reference = simulate_piecewise(-Z0_SI, H, inputs)
    assert np.abs(y - reference).max() < 1e-6


def test_offset_mapping(vendor_fmu_path, vendor_mapping_path):
    """A position offset: SI d = x_mm/1000 + 0.25; dynamics do not depend on d."""
    base = PlantMapping.from_toml(vendor_mapping_path)
    outputs_map = dict(base.outputs)
    outputs_map["d"] = SignalMap("x_mm", scale=0.001, offset=0.25)
    mapping = PlantMapping(base.inputs, outputs_map, parameters={**base.parameters, **START_VENDOR_UNITS})
    inputs = _inputs(600)
    y = _run(vendor_fmu_path, mapping, inputs)
    reference = simulate_piecewise(Z0_SI, H, inputs)
    reference[:, 0] += 0.25
    assert np.abs(y - reference).max() < 1e-6


def test_bad_vendor_parameter(vendor_fmu_path, vendor_mapping_path):
    plant = FmuPlant(vendor_fmu_path, _mapping(vendor_mapping_path, m_cart=-1.0))
    with pytest.raises(SimulationError) as caught:
        plant.initialize(0.0)
    message = str(caught.value)
    assert "VendorCart" in message and "initialisation at t = 0 s failed" in message
    assert "m_cart = -1 must be > 0" in message
    folder = plant.extraction_dir
    assert folder.is_dir()
    plant.close()
    plant.close()
    assert not folder.exists()  # the extraction folder is removed, also after an error


def test_wrong_number_of_inputs(vendor_fmu_path, vendor_mapping_path):
    with FmuPlant(vendor_fmu_path, _mapping(vendor_mapping_path)) as plant:
        plant.initialize(0.0)
        with pytest.raises(ValueError, match=r"set_inputs expects 3 numbers ordered as u, F_dist, tau_dist"):
            plant.set_inputs([1.0])


def test_cs_requested_on_me_only_fmu(vendor_fmu_path):
    with pytest.raises(FmuError, match=r"has no Co-Simulation interface \(it has Model Exchange\); use interface='me'"):
        FmuPlant(vendor_fmu_path, interface="cs")


def test_time_steps_of_varying_size(vendor_fmu_path, vendor_mapping_path):
    """Any positive step: 0.25 ms, then 7 ms steps, reach the same state as solve_ivp."""
    mapping = _mapping(vendor_mapping_path)
    with FmuPlant(vendor_fmu_path, mapping) as plant:
        plant.initialize(0.0)
        t = 0.0
        for k in range(400):
            plant.set_inputs([5.0, 0.0, 0.0])
            plant.do_step(t, 0.25e-3)
            t = (k + 1) * 0.25e-3
        for k in range(100):
            plant.set_inputs([5.0, 0.0, 0.0])
            plant.do_step(t, 7e-3)
            t = 0.1 + (k + 1) * 7e-3
        y = plant.outputs()
    total = 0.1 + 0.7
    reference = simulate_piecewise(Z0_SI, total, np.array([[5.0, 0.0, 0.0]]))[-1]
    assert np.abs(y - reference).max() < 1e-6
