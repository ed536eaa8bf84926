"""Mapping plausibility (issue 14, item 8) on the vendor-style FMU (tests/fixtures/vendor_plant: mm, degrees, N.mm).

The design model is plant.md's linearisation from physical parameters
(controller.design.linear_model), independent of the FMU; the vendor FMU is linearised
through each mapping.
"""

from __future__ import annotations

import math

import pytest

from controller.design import linear_model
from cosim.errors import MappingError
from cosim.fmi import PlantMapping, SignalMap
from cosim.run.plausibility import check_plausibility, model_findings

DEG = math.pi / 180.0


def _mapping(vendor_mapping_path, **outputs) -> PlantMapping:
    base = PlantMapping.from_toml(vendor_mapping_path)
    return PlantMapping(base.inputs, {**base.outputs, **outputs}, parameters=base.parameters)


def test_correct_vendor_mapping_passes(vendor_fmu_path, vendor_mapping_path):
    A, B = linear_model()
    record = check_plausibility(
        vendor_fmu_path, _mapping(vendor_mapping_path), A, B, operating_point=[0.0, 0.05, 0.0, 0.0]
    )
    assert record["findings"] == [] and record["checked"] == ["units", "linearisation"]


def test_fully_mirrored_mapping_passes(vendor_fmu_path, vendor_mapping_path):
    """Every signal and the input reversed is the same physics seen in a mirror: plausible."""
    base = PlantMapping.from_toml(vendor_mapping_path)
    inputs = {**base.inputs, "u": SignalMap("F_motor", scale=-1.0)}
    outputs = {name: SignalMap(s.variable, scale=-s.scale) for name, s in base.outputs.items()}
    A, B = linear_model()
    record = check_plausibility(vendor_fmu_path, PlantMapping(inputs, outputs, parameters=base.parameters), A, B)
    assert record["findings"] == []


def test_wrong_theta_sign_is_refused_with_both_values(vendor_fmu_path, vendor_mapping_path):
    A, B = linear_model()
    wrong = _mapping(vendor_mapping_path, theta=SignalMap("phi_deg", scale=-DEG))
    with pytest.raises(MappingError) as caught:
        check_plausibility(vendor_fmu_path, wrong, A, B, source="s.toml")
    message = str(caught.value)
    assert message.startswith("s.toml: the mapping of VendorCart")
    assert (
        "outputs.theta: the mapped FMU's linearisation disagrees with the controller's design model in sign" in message
    )
    # theta' = theta_dot: 1 in the design model, -1 through the wrong mapping (both values named)
    assert "A[1,3] (d theta/dt per theta_dot) is 1 in the design model and -1 in the mapped FMU" in message
    assert "outputs.d:" not in message and "outputs.theta_dot:" not in message
    assert 'plausibility = "warn"' in message


def test_the_scenario_key_accepts_it_on_purpose(vendor_fmu_path, vendor_mapping_path, capsys):
    A, B = linear_model()
    wrong = _mapping(vendor_mapping_path, theta=SignalMap("phi_deg", scale=-DEG))
    record = check_plausibility(vendor_fmu_path, wrong, A, B, mode="warn")
    assert len(record["findings"]) == 1 and "outputs.theta" in record["findings"][0]
    assert "outputs.theta" in capsys.readouterr().err
    assert check_plausibility(vendor_fmu_path, wrong, A, B, mode="off")["findings"] == []


def test_scale_contradicting_the_declared_unit_is_refused(vendor_fmu_path, vendor_mapping_path):
    A, B = linear_model()
    wrong = _mapping(vendor_mapping_path, theta=SignalMap("phi_deg", scale=0.001))
    with pytest.raises(MappingError) as caught:
        check_plausibility(vendor_fmu_path, wrong, A, B)
    message = str(caught.value)
    assert (
        f"outputs.theta -> 'phi_deg': scale 0.001 contradicts the FMU's unit 'deg': deg -> rad is a scale of {DEG!r}"
    ) in message
    # the same scale error shows in the linearisation too: theta is off by a factor 0.001 / (pi/180)
    assert "in scale (factor" in message


def test_unit_of_another_quantity_is_refused(vendor_fmu_path, vendor_mapping_path):
    A, B = linear_model()
    wrong = _mapping(vendor_mapping_path, d=SignalMap("phi_deg", scale=0.001), theta=SignalMap("x_mm", scale=DEG))
    with pytest.raises(MappingError) as caught:
        check_plausibility(vendor_fmu_path, wrong, A, B, mode="refuse")
    assert "outputs.d -> 'phi_deg': the FMU declares unit 'deg' (rad), but d is in m" in str(caught.value)
    assert "outputs.theta -> 'x_mm': the FMU declares unit 'mm' (m), but theta is in rad" in str(caught.value)


def test_model_findings_name_a_scaled_input():
    """B scaled by 1000 (an input in kN read as N), the same A: the input is named."""
    A, B = linear_model()
    findings = model_findings(A, B, A, 1000.0 * B)
    assert len(findings) == 1 and findings[0].startswith("inputs.u:") and "factor 1000" in findings[0]


def _wrong_sign_scenario(vendor_fmu_path, wrong_sign_mapping, tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'''
[simulation]
stop = 0.1
step = 0.01
[plant]
fmu = "{vendor_fmu_path}"
mapping = "{wrong_sign_mapping.name}"
[controller]
method = "lqr"
[output]
figures = false
report = false
''')
    return scenario


def test_run_refuses_the_wrong_sign_before_anything_runs(vendor_fmu_path, wrong_sign_mapping, tmp_path):
    import cosim.cli.parser

    scenario = _wrong_sign_scenario(vendor_fmu_path, wrong_sign_mapping, tmp_path)
    out = tmp_path / "out"
    code = cosim.cli.parser.main(["run", str(scenario), "-o", str(out), "-q", "--no-isolation"])
    assert code == 2
    assert not out.exists()  # nothing ran, nothing was left
    code = cosim.cli.parser.main(
        ["run", str(scenario), "-o", str(out), "-q", "--no-isolation", "--set", 'plant.plausibility="warn"']
    )
    assert code == 0
    import json

    metadata = json.loads((out / "metadata.json").read_text())
    assert metadata["plausibility"]["mode"] == "warn" and "outputs.theta" in metadata["plausibility"]["findings"][0]


def test_an_isolated_run_prints_the_warning_of_a_mapping_accepted_on_purpose(
    vendor_fmu_path, wrong_sign_mapping, tmp_path, capsys
):
    """The default, isolated cosim run: the child's warning reaches the user's stderr, as in process."""
    import cosim.cli.parser

    scenario = _wrong_sign_scenario(vendor_fmu_path, wrong_sign_mapping, tmp_path)
    code = cosim.cli.parser.main(
        ["run", str(scenario), "-o", str(tmp_path / "out"), "-q", "--set", 'plant.plausibility="warn"']
    )
    assert code == 0
    err = capsys.readouterr().err
    assert 'warning: the mapping is not plausible ([plant] plausibility = "warn"):\n  - outputs.theta: ' in err
