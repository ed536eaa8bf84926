"""The mapping's ``[initial_state]`` table: an FMU that takes its initial state from parameters.

The FMUs are the vendor start-parameter FMUs of tests/fixtures/vendor_start (``s_start``
in mm, ``phi_start`` in degrees with phi = -theta, outputs calculated from local
states); the values they must receive are worked out by hand in each test.
"""

from __future__ import annotations

import math

import pytest
from fmpy import read_model_description

from cosim.errors import MappingError
from cosim.fmi import PlantMapping, SignalMap, resolve_mapping

DEG = math.pi / 180.0


def test_the_table_reads_as_the_outputs_do(vendor_start_mapping_path):
    mapping = PlantMapping.from_toml(vendor_start_mapping_path)
    assert mapping.initial_state == {
        "d": SignalMap("s_start", scale=0.001),
        "theta": SignalMap("phi_start", scale=-0.017453292519943295),
        "d_dot": SignalMap("v_start", scale=0.001),
        "theta_dot": SignalMap("w_start", scale=-0.017453292519943295),
    }
    # theta = 0.3 rad is phi_start = -0.3 / (pi/180) = -17.188733853924695 deg
    assert mapping.initial_state["theta"].from_si(0.3) == pytest.approx(-0.3 * 180.0 / math.pi, rel=1e-15)
    # metadata round trip; a mapping without the table records as before it existed
    assert PlantMapping.from_dict(mapping.to_dict(), source="metadata") == mapping
    assert "initial_state" not in PlantMapping.default().to_dict()


@pytest.mark.parametrize(
    "table, message",
    [
        ({"phi": {"variable": "phi_start"}}, "unknown key 'initial_state.phi'; expected one of d, theta, d_dot"),
        ({"theta": {"variable": "phi_start", "scale": 0}}, "initial_state.theta.scale must be non-zero"),
        ({"theta": {"variable": "phi_start", "gain": 2}}, "unknown key(s) initial_state.theta.gain"),
        ({"theta": 3}, "initial_state.theta must be a variable name or a table"),
        ({"theta": ""}, "initial_state.theta must name an FMU variable"),
        ("phi_start", "initial_state must be a table"),
    ],
)
def test_bad_tables_name_the_key(vendor_start_mapping_path, table, message):
    import tomllib

    data = tomllib.loads(vendor_start_mapping_path.read_text())
    data["initial_state"] = table
    with pytest.raises(MappingError) as caught:
        PlantMapping.from_dict(data, source="m.toml")
    assert str(caught.value).startswith("m.toml: ") and message in str(caught.value)


def test_a_misspelt_table_is_named_with_the_closest(vendor_start_mapping_path):
    import tomllib

    data = tomllib.loads(vendor_start_mapping_path.read_text())
    data["initial_states"] = data.pop("initial_state")
    with pytest.raises(MappingError, match=r"unknown key\(s\) 'initial_states' \(did you mean 'initial_state'\?\)"):
        PlantMapping.from_dict(data, source="m.toml")


def test_names_causality_and_types_are_checked_before_the_run(vendor_start_fmu_path, vendor_start_mapping_path):
    """Every problem at once, each with the FMU's candidates (its settable Real parameters and inputs)."""
    md = read_model_description(str(vendor_start_fmu_path))
    good = PlantMapping.from_toml(vendor_start_mapping_path)
    resolve_mapping(md, good, fmu_name="VendorStartCart.fmu")  # the shipped mapping fits
    wrong = PlantMapping(
        good.inputs,
        good.outputs,
        initial_state={
            "d": SignalMap("s_strat", scale=0.001),  # misspelt
            "theta": SignalMap("phi", scale=-DEG),  # the calculated output: it sets nothing
            "d_dot": SignalMap("v_start", scale=0.001),
            "theta_dot": SignalMap("v_start", scale=-DEG),  # d_dot's parameter twice
        },
    )
    with pytest.raises(MappingError) as caught:
        resolve_mapping(md, wrong, fmu_name="VendorStartCart.fmu")
    message = str(caught.value)
    assert message.startswith("variable mapping does not fit VendorStartCart.fmu:")
    missing = "initial_state.d: FMU variable 's_strat' does not exist in VendorStartCart.fmu; closest matches: s_start"
    assert missing in message
    assert (
        "the FMU's initial_state variables: F_motor, F_load, M_load, s_start, phi_start, v_start, w_start, m_cart"
        in message
    )
    assert (
        "initial_state.theta: FMU variable 'phi' (causality 'output', variability 'continuous') cannot set the "
        "initial state: expected a parameter or an input settable before initialisation"
    ) in message
    assert "initial_state.theta_dot and initial_state.d_dot both map FMU variable 'v_start'" in message
    local = PlantMapping(good.inputs, good.outputs, initial_state={"d_dot": SignalMap("body.v")})
    with pytest.raises(MappingError, match=r"'body\.v' \(causality 'local', variability 'continuous'\) cannot set"):
        resolve_mapping(md, local, fmu_name="VendorStartCart.fmu")


def test_an_integer_parameter_is_not_an_initial_state(fmu2_path):
    """Our FMU's Boolean `linearized`: a state is a Real (FMI 2) / Float64 (FMI 3) value."""
    md = read_model_description(str(fmu2_path))
    default = PlantMapping.default()
    mapping = PlantMapping(default.inputs, default.outputs, initial_state={"theta": SignalMap("linearized")})
    with pytest.raises(MappingError, match=r"initial_state\.theta: FMU variable 'linearized' has type Boolean"):
        resolve_mapping(md, mapping, fmu_name="CartPendulum.fmu")
