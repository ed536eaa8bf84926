"""Variable mapping: SignalMap / PlantMapping validation and name resolution against FMUs.

Every bad mapping must be rejected with a MappingError before anything runs (at
construction of FmuPlant), naming the key / variable and listing candidates.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from cosim.errors import MappingError
from cosim.fmi import FmuPlant, PlantMapping, SignalMap
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS

DEG = math.pi / 180.0


def _vendor_dict(path) -> dict:
    with open(path, "rb") as stream:
        return tomllib.load(stream)


# ------------------------------------------------------------------ SignalMap


def test_signal_map_conversions_are_inverse_affine_maps():
    deg = SignalMap("phi_deg", scale=DEG)
    assert deg.to_si(180.0) == pytest.approx(math.pi, rel=1e-15)
    flipped = SignalMap("x", scale=-0.001, offset=0.5)  # SI = -0.001 * fmu + 0.5
    assert flipped.to_si(1000.0) == pytest.approx(-0.5, abs=1e-15)
    assert flipped.from_si(-0.5) == pytest.approx(1000.0, rel=1e-15)
    assert flipped.from_si(flipped.to_si(123.25)) == pytest.approx(123.25, rel=1e-15)


@pytest.mark.parametrize("scale", [0.0, math.nan, math.inf, -math.inf])
def test_signal_map_rejects_bad_scale(scale):
    with pytest.raises(MappingError, match=r"'x_mm': scale must be a finite non-zero number"):
        SignalMap("x_mm", scale=scale)


def test_signal_map_rejects_bad_offset_and_name():
    with pytest.raises(MappingError, match="offset must be a finite number"):
        SignalMap("x_mm", offset=math.nan)
    with pytest.raises(MappingError, match="non-empty string"):
        SignalMap("  ")


# ---------------------------------------------------------------- PlantMapping


def test_default_mapping_is_identity_on_plant_md_names():
    mapping = PlantMapping.default()
    assert tuple(mapping.inputs) == MASTER_INPUTS
    assert tuple(mapping.outputs) == MASTER_OUTPUTS
    assert all(
        s.variable == k and s.scale == 1.0 and s.offset == 0.0
        for table in (mapping.inputs, mapping.outputs)
        for k, s in table.items()
    )
    assert dict(mapping.parameters) == {}


def test_from_dict_reads_the_vendor_mapping_file(vendor_mapping_path):
    mapping = PlantMapping.from_dict(_vendor_dict(vendor_mapping_path), source=str(vendor_mapping_path))
    assert mapping.inputs["u"] == SignalMap("F_motor")  # plain string form
    assert mapping.inputs["tau_dist"] == SignalMap("M_load", scale=0.001)
    assert mapping.outputs["theta"].scale == pytest.approx(DEG, rel=1e-16)
    assert mapping.outputs["d"] == SignalMap("x_mm", scale=0.001)
    assert mapping.parameters["m_cart"] == 18.04
    assert PlantMapping.from_toml(vendor_mapping_path) == mapping
    import dataclasses
    import pickle

    with pytest.raises(dataclasses.FrozenInstanceError):
        mapping.inputs = {}
    assert pickle.loads(pickle.dumps(mapping)) == mapping  # runs in other processes
    assert PlantMapping.from_dict(mapping.to_dict(), source="round trip") == mapping
    assert dataclasses.asdict(mapping)["outputs"]["d"] == {"variable": "x_mm", "scale": 0.001, "offset": 0.0}


def test_from_dict_orders_inputs_as_the_master():
    data = {"inputs": {"tau_dist": "T", "u": "F"}, "outputs": {k: k for k in reversed(MASTER_OUTPUTS)}}
    mapping = PlantMapping.from_dict(data, source="s.toml")
    assert tuple(mapping.inputs) == ("u", "tau_dist")
    assert tuple(mapping.outputs) == MASTER_OUTPUTS


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(extra=1), r"s\.toml: unknown key\(s\) 'extra'"),
        (lambda d: d["inputs"].update(force="F"), r"s\.toml: unknown key 'inputs\.force'"),
        (lambda d: d["outputs"].update(x="x"), r"s\.toml: unknown key 'outputs\.x'"),
        (lambda d: d["inputs"].update(u={"variable": "F", "gain": 2}), r"s\.toml: unknown key\(s\) inputs\.u\.gain"),
        (lambda d: d["inputs"].pop("u"), r"s\.toml: inputs is missing required key\(s\) u"),
        (lambda d: d["outputs"].pop("theta_dot"), r"s\.toml: outputs is missing required key\(s\) theta_dot"),
        (lambda d: d.pop("outputs"), r"s\.toml: missing required table 'outputs'"),
        (
            lambda d: d["outputs"].update(d={"variable": "x", "scale": 0}),
            r"s\.toml: outputs\.d\.scale must be non-zero",
        ),
        (
            lambda d: d["outputs"].update(d={"variable": "x", "scale": "1e-3"}),
            r"outputs\.d\.scale must be a finite number",
        ),
        (lambda d: d["outputs"].update(d={"scale": 1.0}), r"outputs\.d\.variable must be given"),
        (lambda d: d["inputs"].update(u=3), r"inputs\.u must be a variable name or a table"),
        (lambda d: d.update(parameters={"m": "heavy"}), r"parameters\.m: parameter 'm' must be a finite number"),
        (lambda d: d.update(parameters={"m": math.nan}), r"parameter 'm' must be a finite number"),
    ],
)
def test_from_dict_rejects_bad_data_naming_key_and_source(mutate, message):
    data = {"inputs": {"u": "F"}, "outputs": {k: k for k in MASTER_OUTPUTS}}
    mutate(data)
    with pytest.raises(MappingError, match=message):
        PlantMapping.from_dict(data, source="s.toml")


# ------------------------------------------------- resolution against an FMU


def _vendor_with(vendor_mapping_path, **changes) -> PlantMapping:
    data = _vendor_dict(vendor_mapping_path)
    for dotted, value in changes.items():
        group, key = dotted.split("__")
        if value is None:
            data[group].pop(key)
        else:
            data[group][key] = value
    return PlantMapping.from_dict(data, source="test")


def test_vendor_mapping_resolves(vendor_fmu_path, vendor_mapping_path):
    with FmuPlant(vendor_fmu_path, PlantMapping.from_toml(vendor_mapping_path)) as plant:
        assert plant.input_names == MASTER_INPUTS
        assert plant.output_names == MASTER_OUTPUTS
        assert plant.interface_used == "me"


def test_disturbances_may_stay_unmapped(vendor_fmu_path, vendor_mapping_path):
    mapping = _vendor_with(vendor_mapping_path, inputs__F_dist=None, inputs__tau_dist=None)
    with FmuPlant(vendor_fmu_path, mapping) as plant:
        assert plant.input_names == ("u",)


def test_missing_name_lists_closest_matches_and_candidates(vendor_fmu_path, vendor_mapping_path):
    mapping = _vendor_with(vendor_mapping_path, inputs__u="F_motr")
    with pytest.raises(MappingError) as caught:
        FmuPlant(vendor_fmu_path, mapping)
    message = str(caught.value)
    assert "inputs.u: FMU variable 'F_motr' does not exist" in message
    assert "closest matches: F_motor" in message
    assert "the FMU's input variables: F_motor, F_load, M_load" in message


def test_all_problems_reported_together(vendor_fmu_path, vendor_mapping_path):
    mapping = _vendor_with(
        vendor_mapping_path, outputs__theta={"variable": "phi", "scale": DEG}, parameters__m_kart=18.0
    )
    with pytest.raises(MappingError) as caught:
        FmuPlant(vendor_fmu_path, mapping)
    message = str(caught.value)
    assert "outputs.theta: FMU variable 'phi' does not exist" in message and "phi_deg" in message
    assert "parameters.m_kart: FMU variable 'm_kart' does not exist" in message
    assert "closest matches: m_cart" in message


def test_wrong_causality_input(vendor_fmu_path, vendor_mapping_path):
    mapping = _vendor_with(vendor_mapping_path, inputs__u="x_mm")
    with pytest.raises(MappingError, match=r"inputs\.u: FMU variable 'x_mm' has causality 'output'; expected 'input'"):
        FmuPlant(vendor_fmu_path, mapping)


def test_wrong_causality_output(vendor_fmu_path, vendor_mapping_path):
    mapping = _vendor_with(vendor_mapping_path, outputs__d="m_cart")
    with pytest.raises(MappingError, match=r"outputs\.d: FMU variable 'm_cart' has causality 'parameter'.*x_mm"):
        FmuPlant(vendor_fmu_path, mapping)


def test_readable_local_is_accepted_as_output(vendor_fmu_path, vendor_mapping_path):
    # a state derivative is a local: readable, so acceptable as an output signal
    mapping = _vendor_with(
        vendor_mapping_path, outputs__d_dot={"variable": "der(x_mm)", "scale": 0.001}, parameters__v_mm_s=100.0
    )
    with FmuPlant(vendor_fmu_path, mapping) as plant:
        plant.initialize(0.0)
        # d_dot read through der(x_mm) (mm/s) is the initial velocity 100 mm/s = 0.1 m/s
        assert plant.outputs()[2] == pytest.approx(0.1, rel=1e-12)


def test_wrong_causality_parameter(vendor_fmu_path, vendor_mapping_path):
    mapping = _vendor_with(vendor_mapping_path, **{"parameters__der(x_mm)": 5.0})
    with pytest.raises(
        MappingError,
        match=r"parameters\.der\(x_mm\): FMU variable 'der\(x_mm\)' \(causality 'local'"
        r".*cannot be set before initialisation",
    ):
        FmuPlant(vendor_fmu_path, mapping)


def test_duplicate_variable_rejected(vendor_fmu_path, vendor_mapping_path):
    mapping = _vendor_with(vendor_mapping_path, inputs__F_dist="F_motor")
    with pytest.raises(MappingError, match=r"inputs\.F_dist and inputs\.u both map FMU variable 'F_motor'"):
        FmuPlant(vendor_fmu_path, mapping)


def test_boolean_value_for_real_parameter(vendor_fmu_path, vendor_mapping_path):
    mapping = _vendor_with(vendor_mapping_path, parameters__m_cart=True)
    with pytest.raises(MappingError, match=r"parameters\.m_cart: FMU variable 'm_cart' is Real; expected a number"):
        FmuPlant(vendor_fmu_path, mapping)


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def our_fmu(request):
    return request.getfixturevalue(f"fmu{request.param}_path")


def test_wrong_type_signal(our_fmu):
    data = {"inputs": {"u": "u"}, "outputs": {**{k: k for k in MASTER_OUTPUTS}, "theta": "linearized"}}
    with pytest.raises(
        MappingError, match=r"outputs\.theta: FMU variable 'linearized' has type Boolean; expected a Real"
    ):
        FmuPlant(our_fmu, PlantMapping.from_dict(data, source="t"))


def test_wrong_type_parameter_value(our_fmu):
    mapping = PlantMapping(
        PlantMapping.default().inputs, PlantMapping.default().outputs, parameters={"linearized": 1.5}
    )
    with pytest.raises(MappingError, match=r"parameters\.linearized: FMU variable 'linearized' is Boolean; got 1\.5"):
        FmuPlant(our_fmu, mapping)


def test_boolean_parameter_is_set(our_fmu):
    mapping = PlantMapping(
        PlantMapping.default().inputs,
        PlantMapping.default().outputs,
        parameters={"linearized": True, "theta_dot": -0.25, "d": 0.125},
    )
    with FmuPlant(our_fmu, mapping) as plant:
        plant.initialize(0.0)
        assert plant.interface_used == "cs"
        assert plant.outputs().tolist() == [0.125, 0.0, 0.0, -0.25]


# --------------------------------------- input unit conversion, what the FMU receives

H_INPUT = 1e-3
Z0_INPUT = (0.05, 0.2, -0.1, 0.3)
#: SI = scale * fmu_value + offset on the inputs: the FMU must get (SI - offset) / scale
INPUT_MAPS = {
    "u": SignalMap("u", scale=2.0, offset=3.0),
    "F_dist": SignalMap("F_dist", scale=-4.0, offset=-1.5),
    "tau_dist": SignalMap("tau_dist", scale=0.5, offset=0.25),
}


@pytest.mark.parametrize("interface", ["cs", "me"])
def test_input_scale_and_offset_reach_the_fmu_and_its_dynamics(our_fmu, interface):
    """Inputs with non-trivial scale and offset: the FMU's own input variables, read back
    with getReal / getFloat64, hold (SI - offset) / scale, and the trajectory is
    solve_ivp of eq. (1) driven by those FMU-unit values."""
    from vendor_plant.reference import simulate_piecewise

    default = PlantMapping.default()
    start = dict(zip(MASTER_OUTPUTS, Z0_INPUT, strict=True))  # the states' start values
    mapping = PlantMapping(INPUT_MAPS, default.outputs, parameters=start)
    n = 600
    si_inputs = np.zeros((n, 3))
    si_inputs[:200] = (10.0, 2.0, 0.4)
    si_inputs[200:400] = (-6.0, -1.0, -0.1)
    si_inputs[400:] = (3.0, 0.5, 0.25)  # u is then exactly its offset: the FMU gets u = 0
    # hand-computed (SI - offset) / scale, rows of (u, F_dist, tau_dist)
    expected_fmu = {
        (10.0, 2.0, 0.4): (3.5, -0.875, 0.3),
        (-6.0, -1.0, -0.1): (-4.5, -0.125, -0.7),
        (3.0, 0.5, 0.25): (0.0, -0.5, 0.0),
    }
    fmu_inputs = np.array([expected_fmu[tuple(row)] for row in si_inputs])
    with FmuPlant(our_fmu, mapping, interface=interface) as plant:
        plant.initialize(0.0)
        y = [plant.outputs()]
        for k, row in enumerate(si_inputs):
            plant.set_inputs(row)
            if k in (0, 200, 400):
                read = plant.read_variables(["u", "F_dist", "tau_dist"])
                assert list(read.values()) == pytest.approx(expected_fmu[tuple(row)], abs=1e-15), k
            plant.do_step(k * H_INPUT, H_INPUT)
            y.append(plant.outputs())
    reference = simulate_piecewise(Z0_INPUT, H_INPUT, fmu_inputs)
    assert np.abs(np.array(y) - reference).max() < 1e-6
    # the test can fail: the offset added instead of subtracted moves the cart visibly
    wrong_sign = (si_inputs + np.array([3.0, -1.5, 0.25])) / [2.0, -4.0, 0.5]
    assert np.abs(simulate_piecewise(Z0_INPUT, H_INPUT, wrong_sign) - reference).max() > 1e-3
