"""Vendor FMUs as they come, through the command line: the vendor start-parameter FMUs of
tests/fixtures/vendor_start (initial state from s_start, phi_start, ...; outputs calculated
from local states; Model Exchange only and Co-Simulation only).

The wrong-sign case is the one a user filed: theta's sign flipped in the mapping of a
Co-Simulation-only FMU ran to "completed" with the pendulum fallen over; it is refused
before anything runs, and with ``plausibility = "warn"`` it runs with the finding on stderr,
in metadata.json and in the report.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import pytest
from vendor_plant.reference import complex_step_jacobian

from cosim.cli.parser import main

pytestmark = pytest.mark.slow


def _scenario(tmp_path: Path, fmu: Path, mapping: Path, *, stop: float = 0.5) -> Path:
    path = tmp_path / "vendor.toml"
    path.write_text(f'''
[simulation]
stop = {stop}
step = 0.01
[plant]
fmu = "{fmu}"
mapping = "{mapping}"
[plant.initial_state]
theta = 0.1
[controller]
method = "lqr"
[output]
figures = false
''')
    return path


def _flipped_theta(vendor_start_mapping_path: Path, tmp_path: Path) -> Path:
    text = vendor_start_mapping_path.read_text()
    flipped = text.replace(
        'theta = { variable = "phi", scale = -0.017453292519943295 }',
        'theta = { variable = "phi", scale = 0.017453292519943295 }',
    )
    assert flipped != text
    path = tmp_path / "flipped.toml"
    path.write_text(flipped)
    return path


def test_a_flipped_theta_on_a_co_simulation_only_fmu(
    vendor_start_cs_fmu_path, vendor_start_mapping_path, tmp_path, capsys
):
    scenario = _scenario(tmp_path, vendor_start_cs_fmu_path, _flipped_theta(vendor_start_mapping_path, tmp_path))
    out = tmp_path / "out"
    assert main(["run", str(scenario), "-o", str(out), "-q", "--no-isolation"]) == 2
    err = capsys.readouterr().err
    assert "the mapping of VendorStartCartCS" in err and "is not plausible" in err
    assert "outputs.theta: the mapped FMU's response to a force pulse disagrees" in err and "in sign" in err
    assert not out.exists()  # refused before anything ran

    # accepted on purpose, in the default isolated run: the child's warning reaches stderr
    assert main(["run", str(scenario), "-o", str(out), "-q", "--set", 'plant.plausibility="warn"']) == 0
    err = capsys.readouterr().err
    assert 'warning: the mapping is not plausible ([plant] plausibility = "warn"):\n  - outputs.theta: ' in err
    metadata = json.loads((out / "metadata.json").read_text())
    record = metadata["plausibility"]
    assert record["mode"] == "warn" and record["checked"] == ["units", "probe"]
    (finding,) = record["findings"]
    assert finding.startswith("outputs.theta:")
    report = (out / "report.html").read_text()
    assert "Plant mapping check" in report and html.escape(finding) in report


def test_the_right_mapping_runs_on_both_fmus_with_the_check_recorded(
    vendor_start_fmu_path, vendor_start_cs_fmu_path, vendor_start_mapping_path, tmp_path
):
    for fmu, checked in ((vendor_start_fmu_path, "linearisation"), (vendor_start_cs_fmu_path, "probe")):
        out = tmp_path / fmu.stem
        scenario = _scenario(tmp_path, fmu, vendor_start_mapping_path)
        assert main(["run", str(scenario), "-o", str(out), "-q", "--no-isolation"]) == 0
        metadata = json.loads((out / "metadata.json").read_text())
        assert metadata["status"] == "completed"
        assert metadata["plausibility"]["checked"] == ["units", checked]
        assert metadata["plausibility"]["findings"] == []
        assert "No disagreement with the design model." in (out / "report.html").read_text()


def test_a_sweep_over_the_initial_angle(vendor_start_fmu_path, vendor_start_mapping_path, tmp_path, capsys):
    """plant.initial_state.theta swept on an FMU that takes it from phi_start: each sample
    starts there and checks its mapping there (the linearisation at that angle is eq. (1)'s
    Jacobian at it), although the scenario itself sets no initial theta."""
    scenario = _scenario(tmp_path, vendor_start_fmu_path, vendor_start_mapping_path, stop=0.2)
    scenario.write_text(scenario.read_text().replace("[plant.initial_state]\ntheta = 0.1\n", ""))
    out = tmp_path / "sweep"
    thetas = (0.1, 0.4)
    # --timeseries all: each sample keeps its folder, whose metadata.json holds its plausibility record
    args = ["sweep", str(scenario), "-o", str(out), "--design", "grid", "--jobs", "1", "-q", "--timeseries", "all"]
    assert main([*args, "--param", f"plant.initial_state.theta=[{thetas[0]}, {thetas[1]}]"]) == 0, (
        capsys.readouterr().err
    )
    journal = [json.loads(line) for line in (out / "journal.jsonl").read_text().splitlines()]
    assert sorted(line["status"] for line in journal) == ["completed", "completed"]
    seen = []
    for line in journal:
        metadata = json.loads((out / "runs" / line["key"] / "metadata.json").read_text())
        theta = metadata["scenario"]["plant"]["initial_state"]["theta"]
        seen.append(theta)
        record = metadata["plausibility"]
        assert record["checked"] == ["units", "linearisation"] and record["findings"] == []
        A_ref, B_ref = complex_step_jacobian([0.0, theta, 0.0, 0.0], 0.0)
        np.testing.assert_allclose(record["fmu_linearisation"]["A"], A_ref, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(record["fmu_linearisation"]["B"], B_ref, rtol=1e-6, atol=1e-9)
    assert sorted(seen) == list(thetas)
