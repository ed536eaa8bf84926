"""The mapping's sign check on FMUs whose outputs are not their states, and on Co-Simulation-only FMUs.

The FMUs are the vendor start-parameter FMUs of tests/fixtures/vendor_start (mm and
degrees, phi = -theta, outputs calculated from local states; Model Exchange only and
Co-Simulation only). The design model is plant.md's linearisation from physical
parameters (controller.design.linear_model), independent of the FMUs; the references are
eq. (1)'s exact Jacobian by the complex step (tests/fixtures/vendor_plant/reference.py)
and scipy's zero-order-hold discretisation.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.signal import cont2discrete
from vendor_plant.reference import complex_step_jacobian

from controller.design import linear_model
from cosim.errors import MappingError
from cosim.fmi import PlantMapping, SignalMap
from cosim.run.plausibility import check_plausibility, probe_plan

DEG = math.pi / 180.0


def _flipped(mapping: PlantMapping, *signals: str, u: bool = False) -> PlantMapping:
    """``mapping`` with the sign of each named output (and of the input u) reversed."""
    outputs = {k: SignalMap(s.variable, -s.scale, s.offset) if k in signals else s for k, s in mapping.outputs.items()}
    inputs = {**mapping.inputs, "u": SignalMap(mapping.inputs["u"].variable, -mapping.inputs["u"].scale)} if u else None
    return dataclasses.replace(mapping, outputs=outputs, inputs=inputs or mapping.inputs)


@pytest.fixture
def mapping(vendor_start_mapping_path) -> PlantMapping:
    return PlantMapping.from_toml(vendor_start_mapping_path)


def test_probe_plan_is_the_zero_order_hold_response():
    """Half a radian of the fastest mode: |lambda|max of plant.md's A is 5.4 rad/s, so 0.093 s,
    10 steps of 0.01 s; the response is scipy's ZOH discretisation driven by 1 N from t = 0."""
    A, B = linear_model()
    n_steps, force, response = probe_plan(A, B, 0.01)
    fastest = np.abs(np.linalg.eigvals(A)).max()
    assert 5.3 < fastest < 5.5 and n_steps == math.ceil(0.5 / fastest / 0.01) == 10
    phi, gamma, *_ = cont2discrete((A, B.reshape(4, 1), np.eye(4), np.zeros((4, 1))), 0.01, method="zoh")
    z, expected = np.zeros(4), []
    for _ in range(n_steps):
        z = phi @ z + gamma[:, 0]
        expected.append(z)
    np.testing.assert_allclose(response, expected, rtol=1e-12, atol=1e-15)
    assert np.abs(response * force).max() == pytest.approx(0.05, rel=1e-12)
    assert probe_plan(A, B, 1e-6)[0] == 2000  # a tiny step shortens the probe instead
    with pytest.raises(ValueError, match="does not respond to the actuator force"):
        probe_plan(A, np.zeros(4), 0.01)


# --------------------------------------------------------------------------- Model Exchange


def test_outputs_computed_from_local_states_are_linearised_through_the_output_map(vendor_start_fmu_path, mapping):
    A, B = linear_model()
    z0 = [0.0, 0.2, 0.0, 0.0]
    record = check_plausibility(vendor_start_fmu_path, mapping, A, B, operating_point=z0)
    assert record["checked"] == ["units", "linearisation"] and record["findings"] == []
    assert record["signs_checked"] is True and record["note"] is None
    A_ref, B_ref = complex_step_jacobian(z0, 0.0)
    np.testing.assert_allclose(record["fmu_linearisation"]["A"], A_ref, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(record["fmu_linearisation"]["B"], B_ref, rtol=1e-6, atol=1e-9)


def test_a_flipped_theta_is_refused_on_the_model_exchange_fmu(vendor_start_fmu_path, mapping):
    A, B = linear_model()
    with pytest.raises(MappingError) as caught:
        check_plausibility(vendor_start_fmu_path, _flipped(mapping, "theta"), A, B, source="s.toml")
    message = str(caught.value)
    assert message.startswith("s.toml: the mapping of VendorStartCart")
    assert "outputs.theta: the mapped FMU's linearisation disagrees with the controller's design model in sign" in (
        message
    )
    assert "A[1,3] (d theta/dt per theta_dot) is 1 in the design model and -1 in the mapped FMU" in message
    assert "outputs.d:" not in message and 'plausibility = "warn"' in message


# --------------------------------------------------------------------------- Co-Simulation only


def test_the_probe_of_the_right_mapping_agrees_with_the_design_model(vendor_start_cs_fmu_path, mapping):
    """The FMU is the design model's plant, started at its own phi_start = 5 deg (theta = -5 deg):
    each output's gain is 1 to within the cos(5 deg) = 0.996 of the pendulum's coupling."""
    A, B = linear_model()
    record = check_plausibility(vendor_start_cs_fmu_path, mapping, A, B, step=0.01)
    assert record["checked"] == ["units", "probe"] and record["findings"] == []
    assert record["signs_checked"] is True
    assert record["note"] == (
        "Not linearised (the FMU has no Model Exchange interface): the mapped FMU's response to a force pulse was "
        "compared with the design model's instead."
    )
    probe = record["probe"]
    assert probe["steps"] == 10 and probe["step"] == 0.01
    assert all(0.99 < gain < 1.01 for gain in probe["gains"]), probe["gains"]


@pytest.mark.parametrize(
    "flips, named",
    [
        ((("theta",), False), ["outputs.theta"]),
        ((("d", "d_dot"), False), ["outputs.d", "outputs.d_dot"]),
        ((("d", "theta", "d_dot", "theta_dot"), False), ["inputs.u"]),  # all four alike: the input
        (((), True), ["inputs.u"]),
    ],
    ids=["theta", "cart", "all-outputs", "input"],
)
def test_a_wrong_sign_is_refused_on_the_co_simulation_fmu(vendor_start_cs_fmu_path, mapping, flips, named):
    A, B = linear_model()
    signals, u = flips
    with pytest.raises(MappingError) as caught:
        check_plausibility(vendor_start_cs_fmu_path, _flipped(mapping, *signals, u=u), A, B, step=0.01)
    findings = str(caught.value).split("\n  - ")[1:]
    assert sorted(f.split(":")[0] for f in findings) == named
    assert all("response to a force pulse disagrees with the controller's design model in sign" in f for f in findings)


def test_the_probe_names_the_value_it_saw(vendor_start_cs_fmu_path, mapping):
    """theta flipped: after the pulse the design model's theta and the mapped FMU's have opposite signs."""
    A, B = linear_model()
    record = check_plausibility(vendor_start_cs_fmu_path, _flipped(mapping, "theta"), A, B, mode="warn", step=0.01)
    (finding,) = record["findings"]
    design, fmu = record["probe"]["design_response"][1], record["probe"]["fmu_response"][1]
    assert design < 0 < fmu and fmu == pytest.approx(-design, rel=0.01)  # a force to +d swings theta back
    assert f"theta moved by {design:.6g} rad in the design model and by {fmu:.6g} rad in the mapped FMU" in finding
    assert "after 0.1 s of u = " in finding and "(10 steps of 0.01 s)" in finding


def test_a_mirrored_mapping_still_passes(vendor_start_cs_fmu_path, vendor_start_fmu_path, mapping):
    """Every signal and the input reversed: the same physics seen in a mirror."""
    A, B = linear_model()
    mirrored = _flipped(mapping, "d", "theta", "d_dot", "theta_dot", u=True)
    for fmu in (vendor_start_cs_fmu_path, vendor_start_fmu_path):
        assert check_plausibility(fmu, mirrored, A, B, step=0.01)["findings"] == []


def test_a_scale_error_on_the_input_is_named(vendor_start_cs_fmu_path, mapping):
    """u mapped as if the FMU took kN: the FMU gets a thousandth of the force, every output alike."""
    A, B = linear_model()
    kilo = dataclasses.replace(mapping, inputs={**mapping.inputs, "u": SignalMap("F_motor", scale=1000.0)})
    record = check_plausibility(vendor_start_cs_fmu_path, kilo, A, B, mode="warn", step=0.01)
    probe_finding = [f for f in record["findings"] if "force pulse" in f]
    assert len(probe_finding) == 1 and probe_finding[0].startswith("inputs.u:")
    assert "in scale (factor 0.000999" in probe_finding[0]


# --------------------------------------------------------------------------- not checked


def test_a_check_that_cannot_be_made_is_a_refusal_or_a_warning(vendor_start_cs_fmu_path, mapping, capsys):
    """A design model the force does not move (B = 0) leaves nothing to probe with, and the
    FMU has no Model Exchange to linearise: refused in "refuse", printed in "warn"."""
    A, _ = linear_model()
    with pytest.raises(MappingError) as caught:
        check_plausibility(vendor_start_cs_fmu_path, mapping, A, np.zeros(4), source="s.toml", step=0.01)
    message = str(caught.value)
    assert message.startswith("s.toml: the mapping of VendorStartCartCS")
    assert "could not be checked: the signs and scales of the mapping were not checked against the design model" in (
        message
    )
    assert "the FMU has no Model Exchange interface" in message and "does not respond to the actuator force" in message
    assert 'plausibility = "warn" (or "off")' in message
    record = check_plausibility(vendor_start_cs_fmu_path, mapping, A, np.zeros(4), mode="warn", step=0.01)
    assert record["signs_checked"] is False and record["checked"] == ["units"] and record["findings"] == []
    err = capsys.readouterr().err
    assert (
        "warning: the mapping of VendorStartCartCS" in err and 'was not checked ([plant] plausibility = "warn")' in err
    )
    assert check_plausibility(vendor_start_cs_fmu_path, mapping, A, np.zeros(4), mode="off")["checked"] == []
