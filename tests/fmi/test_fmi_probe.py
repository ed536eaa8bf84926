"""cosim.fmi.probe_fmu: two short runs with a force pulse, each in a process of its own.

The FMUs: the vendor Co-Simulation-only FMU of tests/fixtures/vendor_start, whose probe
is checked against scipy's solve_ivp of eq. (1), and the faulty test FMU of
tests/fixtures/faults, whose crashes and hangs must end only the probe's process.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
from faults.fixtures import A_FAULTY, B_FAULTY
from vendor_plant.reference import simulate_piecewise

from cosim.errors import FmuError, MappingError
from cosim.fmi import PlantMapping, probe_fmu
from cosim.run.plausibility import check_plausibility

DEG = math.pi / 180.0


def test_the_probe_is_two_runs_from_the_initial_state(vendor_start_cs_fmu_path, vendor_start_mapping_path):
    """From the FMU's own initial state (phi_start = 5 deg: theta = -5 deg) with u = +-3 N held."""
    mapping = PlantMapping.from_toml(vendor_start_mapping_path)
    runs = probe_fmu(vendor_start_cs_fmu_path, mapping, force=3.0, step=0.01, n_steps=20)
    assert runs.shape == (2, 21, 4)
    z0 = [0.0, -5.0 * DEG, 0.0, 0.0]
    for run, u in enumerate((3.0, -3.0)):
        reference = simulate_piecewise(z0, 0.01, np.tile([u, 0.0, 0.0], (20, 1)))
        np.testing.assert_allclose(runs[run], reference, rtol=0, atol=1e-9)


def test_bad_arguments_are_refused(vendor_start_cs_fmu_path, vendor_start_mapping_path):
    mapping = PlantMapping.from_toml(vendor_start_mapping_path)
    for kwargs, message in (
        ({"force": 0.0}, "force must be a finite number > 0"),
        ({"step": -1.0}, "step must be a finite number > 0"),
        ({"n_steps": 0}, "n_steps must be an integer >= 1"),
    ):
        arguments = {"force": 1.0, "step": 0.01, "n_steps": 2, **kwargs}
        with pytest.raises(ValueError, match=message):
            probe_fmu(vendor_start_cs_fmu_path, mapping, **arguments)


def test_an_fmu_error_in_the_probe_is_raised_here(vendor_start_cs_fmu_path, vendor_start_mapping_path):
    """A parameter the FMU refuses at initialisation: its message, from the child, as a SimulationError."""
    base = PlantMapping.from_toml(vendor_start_mapping_path)
    mapping = PlantMapping(base.inputs, base.outputs, parameters={"m_cart": -1.0}, initial_state=base.initial_state)
    with pytest.raises(Exception) as caught:
        probe_fmu(vendor_start_cs_fmu_path, mapping, force=1.0, step=0.01, n_steps=2)
    assert type(caught.value).__name__ == "PlantSetupError"
    assert "parameter m_cart must be > 0, got -1" in str(caught.value)


def test_a_crash_in_the_probe_ends_only_its_process(faulty_fmu, faulty_mapping_path):
    """FaultyPlant crashes (SIGSEGV) in its first doStep: the probe fails, this process lives on,
    and the check that needed the probe refuses, saying why."""
    crashing = faulty_fmu("crash", fault_time=0.0)
    mapping = PlantMapping.from_toml(faulty_mapping_path)
    with pytest.raises(FmuError, match=r"ended without an answer: its process was killed by signal SIGSEGV"):
        probe_fmu(crashing, mapping, force=1.0, step=0.01, n_steps=5)
    with pytest.raises(MappingError) as caught:
        check_plausibility(crashing, mapping, A_FAULTY, B_FAULTY, step=0.01, source="s.toml")
    message = str(caught.value)
    assert "could not be checked" in message and "killed by signal SIGSEGV" in message
    assert os.getpid() > 0  # still here


def test_a_hang_in_the_probe_is_cut_by_its_timeout(faulty_fmu, faulty_mapping_path):
    hanging = faulty_fmu("hang", fault_time=0.0)
    mapping = PlantMapping.from_toml(faulty_mapping_path)
    start = time.monotonic()
    with pytest.raises(FmuError, match=r"did not finish within 2 s; its process was killed"):
        probe_fmu(hanging, mapping, force=1.0, step=0.01, n_steps=5, timeout=2.0)
    assert time.monotonic() - start < 10.0


def test_a_crash_in_free_instance_does_not_reach_the_probe(faulty_fmu, faulty_mapping_path):
    """The probe's processes end without freeing their instances: the FMU's crash in
    FreeInstance happens at the end of the run, where it keeps the complete result."""
    fmu = faulty_fmu("crash_in_free")
    mapping = PlantMapping.from_toml(faulty_mapping_path)
    record = check_plausibility(fmu, mapping, A_FAULTY, B_FAULTY, step=0.01)
    assert record["checked"] == ["units", "probe"] and record["findings"] == []
    # FaultyPlant is its own design model: each output's gain is 1 up to the integrator's error
    assert all(abs(gain - 1.0) < 1e-6 for gain in record["probe"]["gains"]), record["probe"]["gains"]
