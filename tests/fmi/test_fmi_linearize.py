"""linearize_fmu against plant.md's analytic linearisation and an exact Jacobian of eq. (1)."""

from __future__ import annotations

import numpy as np
import pytest
from vendor_plant.reference import Physics, analytic_linearisation, complex_step_jacobian

from cosim.errors import FmuError, MappingError
from cosim.fmi import PlantMapping, SignalMap, linearize_fmu

RTOL, ATOL = 1e-6, 1e-9
DEG = np.pi / 180.0


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def our_fmu(request):
    return request.getfixturevalue(f"fmu{request.param}_path")


def test_reference_reproduces_plant_md_numbers():
    """The test's own analytic A, B give plant.md's printed values (g = 9.8)."""
    A, B = analytic_linearisation(Physics(g=9.8))
    np.testing.assert_allclose(
        A[2:, :], [[0, 1.0727, -2.2510, 0.0002], [0, -29.195, 6.0445, -0.0055]], rtol=2e-5, atol=6e-5
    )  # to the printed digits
    np.testing.assert_allclose(B, [0, 0, 0.0502, -0.1348], rtol=0, atol=6e-5)


def test_our_fmu_at_the_origin(our_fmu):
    A, B = linearize_fmu(our_fmu)
    A_ref, B_ref = analytic_linearisation()
    assert A.shape == (4, 4) and B.shape == (4,)
    np.testing.assert_allclose(A, A_ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(B, B_ref, rtol=RTOL, atol=ATOL)


def test_our_fmu_with_other_parameters(fmu2_path):
    physics = Physics(Mc=10.0, Mp=2.5, lg=0.35, Ir=0.2, eta_c=12.0, eta_p=0.05, g=9.8)
    default = PlantMapping.default()
    mapping = PlantMapping(
        default.inputs,
        default.outputs,
        parameters={"Mc": 10.0, "Mp": 2.5, "lg": 0.35, "Ir": 0.2, "eta_c": 12.0, "eta_p": 0.05, "g": 9.8},
    )
    A, B = linearize_fmu(fmu2_path, mapping)
    A_ref, B_ref = analytic_linearisation(physics)
    np.testing.assert_allclose(A, A_ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(B, B_ref, rtol=RTOL, atol=ATOL)


def test_away_from_the_origin(fmu2_path):
    """At a swung, moving operating point the result is eq. (1)'s exact Jacobian."""
    z0, u0 = [0.3, 0.6, -0.2, 1.1], 12.0
    A, B = linearize_fmu(fmu2_path, operating_point=z0, input_point=u0)
    A_ref, B_ref = complex_step_jacobian(z0, u0)
    np.testing.assert_allclose(A, A_ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(B, B_ref, rtol=RTOL, atol=ATOL)
    assert np.abs(A - analytic_linearisation()[0]).max() > 0.1  # really a different point


def test_vendor_fmu_gives_the_same_si_model(vendor_fmu_path, vendor_mapping_path):
    mapping = PlantMapping.from_toml(vendor_mapping_path)
    A, B = linearize_fmu(vendor_fmu_path, mapping)
    A_ref, B_ref = analytic_linearisation()
    np.testing.assert_allclose(A, A_ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(B, B_ref, rtol=RTOL, atol=ATOL)
    z0, u0 = [0.1, -0.4, 0.3, -0.7], -5.0
    A, B = linearize_fmu(vendor_fmu_path, mapping, operating_point=z0, input_point=u0)
    A_ref, B_ref = complex_step_jacobian(z0, u0)
    np.testing.assert_allclose(A, A_ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(B, B_ref, rtol=RTOL, atol=ATOL)


def test_cs_only_fmu_is_refused(cs_only_fmu):
    with pytest.raises(FmuError, match=r"cannot linearise cs_only\.fmu: it has no Model Exchange interface"):
        linearize_fmu(cs_only_fmu)


def test_outputs_computed_from_the_states_go_through_the_output_map(vendor_fmu_path, vendor_mapping_path):
    """d_dot mapped onto der(x_mm): not a state, but equal to one (v_mm_s): the same model."""
    base = PlantMapping.from_toml(vendor_mapping_path)
    outputs = dict(base.outputs)
    outputs["d_dot"] = SignalMap("der(x_mm)", scale=0.001)
    A, B = linearize_fmu(vendor_fmu_path, PlantMapping(base.inputs, outputs, base.parameters))
    A_ref, B_ref = analytic_linearisation()
    np.testing.assert_allclose(A, A_ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(B, B_ref, rtol=RTOL, atol=ATOL)


def test_outputs_that_do_not_determine_the_states_are_refused(vendor_fmu_path, vendor_mapping_path):
    """d_dot and theta_dot both the cart's velocity (v_mm_s and der(x_mm)): dz/dx is singular."""
    base = PlantMapping.from_toml(vendor_mapping_path)
    outputs = {**base.outputs, "theta_dot": SignalMap("der(x_mm)", scale=DEG)}
    with pytest.raises(MappingError, match=r"the four mapped outputs do not determine its four continuous states"):
        linearize_fmu(vendor_fmu_path, PlantMapping(base.inputs, outputs, base.parameters))


@pytest.mark.parametrize("operating_point", [[0.0, 0.0, 0.0, 0.0], [0.1, -0.4, 0.3, -0.7]])
def test_an_fmu_whose_outputs_are_calculated_from_local_states(
    vendor_start_fmu_path, vendor_start_mapping_path, operating_point
):
    """VendorStartCart: states [v, s, phi, w] locals in SI (phi = -theta), outputs in mm and
    degrees computed from them, its own initial state phi_start = 5 deg: the mapped model
    is eq. (1)'s Jacobian at the operating point, whatever the FMU's state order and signs."""
    mapping = PlantMapping.from_toml(vendor_start_mapping_path)
    A, B = linearize_fmu(vendor_start_fmu_path, mapping, operating_point=operating_point, input_point=-5.0)
    A_ref, B_ref = complex_step_jacobian(operating_point, -5.0)
    np.testing.assert_allclose(A, A_ref, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(B, B_ref, rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"operating_point": [0.0, 0.0]}, "operating_point must be 4 finite numbers"),
        ({"operating_point": [0.0, np.nan, 0.0, 0.0]}, "operating_point must be 4 finite numbers"),
        ({"input_point": np.inf}, "input_point must be a finite number"),
        ({"rel_step": 0.0}, r"rel_step must be in \(0, 0.01\)"),
    ],
)
def test_bad_arguments(fmu2_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        linearize_fmu(fmu2_path, **kwargs)
