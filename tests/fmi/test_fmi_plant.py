"""FmuPlant on our CartPendulum FMU: CS vs ME, FMI 2 vs FMI 3, against scipy's eq. (1).

References are independent: scipy solve_ivp (DOP853, rtol 1e-12) of eq. (1) written
from plant.md in tests/fixtures/vendor_plant/reference.py, with the input switching exactly at
the communication points.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest
from vendor_plant.reference import eq1_rhs, simulate_piecewise

from cosim.errors import FmuError, MappingError, SimulationError
from cosim.fmi import FmuPlant, PlantMapping
from cosim.plant import MASTER_INPUTS, MASTER_OUTPUTS, Plant

H = 1e-3
N_STEPS = 5000  # 5 s
Z0 = np.array([0.05, 0.2, -0.1, 0.3])  # d, theta, d_dot, theta_dot (SI)
START_PARAMETERS = {"d": Z0[0], "theta": Z0[1], "d_dot": Z0[2], "theta_dot": Z0[3]}  # start values
COMBINATIONS = [(2, "cs"), (2, "me"), (3, "cs"), (3, "me")]


def _mapping(**parameters) -> PlantMapping:
    default = PlantMapping.default()
    return PlantMapping(default.inputs, default.outputs, parameters={**START_PARAMETERS, **parameters})


def _recorded_input(n: int, *, segment: int = 250, seed: int = 4) -> np.ndarray:
    """Piecewise-constant (u, F_dist, tau_dist), new values every ``segment`` steps."""
    rng = np.random.default_rng(seed)
    levels = rng.uniform([-30.0, -5.0, -0.5], [30.0, 5.0, 0.5], size=(n // segment + 1, 3))
    return np.repeat(levels, segment, axis=0)[:n]


def _run(fmu, interface, inputs, mapping=None, t0=0.0) -> np.ndarray:
    """Drive the plant as the master does; outputs at t_k = t0 + k h, k = 0..n."""
    with FmuPlant(fmu, mapping or _mapping(), interface=interface) as plant:
        assert isinstance(plant, Plant)
        plant.initialize(t0)
        out = np.empty((len(inputs) + 1, 4))
        out[0] = plant.outputs()
        for k, row in enumerate(inputs):
            plant.set_inputs(row)
            plant.do_step(t0 + k * H, H)
            out[k + 1] = plant.outputs()
    return out


@pytest.fixture(scope="module")
def fmus(fmu2_path, fmu3_path):
    return {2: fmu2_path, 3: fmu3_path}


@pytest.fixture(scope="module")
def open_loop(fmus):
    inputs = _recorded_input(N_STEPS)
    runs = {(v, i): _run(fmus[v], i, inputs) for v, i in COMBINATIONS}
    reference = simulate_piecewise(Z0, H, inputs)
    return runs, reference


def test_interface_auto_is_cs_and_names(fmus):
    for fmu in fmus.values():
        with FmuPlant(fmu) as plant:
            assert plant.interface_used == "cs"
            assert plant.input_names == MASTER_INPUTS and plant.output_names == MASTER_OUTPUTS
            assert plant.info.model_name == "CartPendulum" and plant.info.has_cs and plant.info.has_me


@pytest.mark.parametrize("version, interface", COMBINATIONS)
def test_open_loop_matches_solve_ivp(open_loop, version, interface):
    runs, reference = open_loop
    error = np.abs(runs[(version, interface)] - reference).max(axis=0)
    assert np.all(error < 1e-6), error
    assert np.abs(reference).max() > 0.1  # the test input really moves the plant


def test_cs_and_me_agree(open_loop):
    runs, _ = open_loop
    for version in (2, 3):
        assert np.abs(runs[(version, "cs")] - runs[(version, "me")]).max() < 1e-6


def test_fmi2_and_fmi3_agree(open_loop):
    runs, _ = open_loop
    for interface in ("cs", "me"):
        assert np.abs(runs[(2, interface)] - runs[(3, interface)]).max() < 1e-6


@pytest.mark.parametrize("version, interface", [(2, "cs"), (2, "me"), (3, "cs")])
def test_zero_order_hold_timing(fmus, version, interface):
    """An input set before do_step(t_k) acts from t_k on, not before and not later."""
    n, k_switch = 400, 150
    quiet = np.zeros((n, 3))
    pushed = quiet.copy()
    pushed[k_switch:, 0] = 20.0
    y_quiet = _run(fmus[version], interface, quiet)
    y_pushed = _run(fmus[version], interface, pushed)
    # outputs up to t_k do not depend on the input set at t_k (no feed-through)
    assert np.array_equal(y_quiet[: k_switch + 1], y_pushed[: k_switch + 1])
    assert not np.allclose(y_quiet[k_switch + 1], y_pushed[k_switch + 1], rtol=0, atol=1e-12)
    exact = simulate_piecewise(Z0, H, pushed)
    assert np.abs(y_pushed - exact).max() < 1e-8
    # a switch one step early or late is visibly different, so the check above has teeth
    for shifted in (k_switch - 1, k_switch + 1):
        other = quiet.copy()
        other[shifted:, 0] = 20.0
        assert np.abs(y_pushed - simulate_piecewise(Z0, H, other)).max() > 1e-6


def test_nonzero_start_time(fmus):
    inputs = _recorded_input(300, segment=100)
    for interface in ("cs", "me"):
        y = _run(fmus[2], interface, inputs, t0=12.5)
        assert np.abs(y - simulate_piecewise(Z0, H, inputs)).max() < 1e-8  # autonomous plant


@pytest.mark.parametrize("version, interface", COMBINATIONS)
def test_bad_parameter_is_reported(fmus, version, interface):
    # below the declared min: refused before the FMU is loaded
    with pytest.raises(MappingError, match=r"parameters\.Mc: -1\.0 kg is outside the range FMU variable 'Mc' declares"):
        FmuPlant(fmus[version], _mapping(Mc=-1.0), interface=interface)
    # within every declared bound, but the FMU's own check refuses it: theta_dot^2 overflows
    plant = FmuPlant(fmus[version], _mapping(theta_dot=1e160), interface=interface)
    with pytest.raises(SimulationError) as caught:
        plant.initialize(0.0)
        plant.set_inputs([0.0, 0.0, 0.0])
        plant.do_step(0.0, H)
    message = str(caught.value)
    assert "theta_dot = 1e+160" in message and "Error" in message and "FMU log" in message
    assert any("der(d_dot)" in line for line in plant.log_lines)
    plant.close()
    plant.close()  # idempotent, also after an error


@pytest.mark.parametrize("interface", ["cs", "me"])
def test_error_during_step_names_time_and_log(fmus, interface):
    """A force so large that the state overflows: the FMU reports an error in the step."""
    with FmuPlant(fmus[2], interface=interface) as plant:
        plant.initialize(0.0)
        with pytest.raises(SimulationError) as caught:
            for k in range(100):
                plant.set_inputs([1e300 if k >= 3 else 0.0, 0.0, 0.0])
                plant.do_step(k * H, H)
        message = str(caught.value)
        assert "returned Error" in message and "t = 0.00" in message and "FMU log: [Error]" in message
    plant.close()


def test_non_finite_input_is_reported(fmus):
    with FmuPlant(fmus[3]) as plant:
        plant.initialize(0.0)
        with pytest.raises(SimulationError, match=r"setting inputs .*'u': nan.* at t = 0 s returned Error"):
            plant.set_inputs([float("nan"), 0.0, 0.0])


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_non_finite_output_names_variable_and_time(fmus):
    # 1e308 m per FMU metre: d = 5 becomes +inf in SI, a real non-finite output
    default = PlantMapping.default()
    outputs = dict(default.outputs)
    outputs["d"] = type(outputs["d"])("d", scale=1e308)
    mapping = PlantMapping(default.inputs, outputs, parameters={**START_PARAMETERS, "d": 5.0})
    with FmuPlant(fmus[2], mapping) as plant:
        with pytest.raises(SimulationError, match=r"non-finite output at t = 0 s: d \(FMU variable 'd'\) = 5\.0"):
            plant.initialize(0.0)


def test_noncontiguous_me_step_is_refused(fmus):
    with FmuPlant(fmus[2], interface="me") as plant:
        plant.initialize(0.0)
        plant.set_inputs([0.0, 0.0, 0.0])
        plant.do_step(0.0, H)
        with pytest.raises(SimulationError, match=r"do_step\(t = 0\.5 s\) called while the plant is at t = 0\.001 s"):
            plant.do_step(0.5, H)


def test_misuse_is_reported(fmus):
    plant = FmuPlant(fmus[2])
    with pytest.raises(SimulationError, match="do_step before initialize"):
        plant.do_step(0.0, H)
    name = fmus[2].name
    with pytest.raises(SimulationError, match=rf"{name}: initialize\(t0 = nan\): the start time must be a finite"):
        plant.initialize(float("nan"))
    plant.initialize(0.0)
    with pytest.raises(
        SimulationError, match=rf"{name}: do_step\(t = 0.0, h = 0.0\): the step size h must be a finite number > 0"
    ):
        plant.do_step(0.0, 0.0)
    outputs = plant.outputs()
    outputs[:] = 99.0  # a new array each call
    assert not np.any(plant.outputs() == 99.0)
    plant.close()
    with pytest.raises(SimulationError, match="closed"):
        plant.do_step(0.0, H)


def test_interface_not_available(cs_only_fmu):
    cs_only = cs_only_fmu
    with pytest.raises(FmuError, match=r"cs_only\.fmu has no Model Exchange interface .*use interface='cs'"):
        FmuPlant(cs_only, interface="me")
    with FmuPlant(cs_only) as plant:
        assert plant.interface_used == "cs"


def test_fmu_log_reaches_the_given_logger(fmus, caplog):
    logger = logging.getLogger("test.fmu.plant")
    plant = FmuPlant(fmus[2], _mapping(theta_dot=1e160), logger=logger)  # the FMU refuses it at initialisation
    with caplog.at_level(logging.DEBUG, logger="test.fmu.plant"), pytest.raises(SimulationError):
        plant.initialize(0.0)
    plant.close()
    assert any("der(d_dot)" in record.getMessage() and record.levelno == logging.ERROR for record in caplog.records)


@pytest.mark.parametrize("version", [2, 3])
def test_state_derivatives_are_eq1_and_leave_the_integration_alone(fmus, version):
    x = np.array([0.3, -1.1, 0.7, 2.5])
    inputs = np.array([12.0, -3.0, 0.4])
    with (
        FmuPlant(fmus[version], _mapping(), interface="me") as plant,
        FmuPlant(fmus[version], _mapping(), interface="me") as untouched,
    ):
        for p in (plant, untouched):
            p.initialize(0.0)
            p.set_inputs(inputs)
        np.testing.assert_allclose(plant.state_derivatives(x), eq1_rhs(x, *inputs), rtol=1e-12, atol=1e-12)
        for p in (plant, untouched):
            p.do_step(0.0, 0.01)
        np.testing.assert_array_equal(plant.outputs(), untouched.outputs())
    with FmuPlant(fmus[version], _mapping(), interface="cs") as plant:
        plant.initialize(0.0)
        with pytest.raises(SimulationError, match="need an initialised, open Model Exchange plant"):
            plant.state_derivatives(x)


def _run_with_step(fmu, interface, inputs, h, **plant_options) -> np.ndarray:
    """Like :func:`_run` at the communication step ``h`` (s); ``plant_options`` go to FmuPlant."""
    with FmuPlant(fmu, _mapping(), interface=interface, **plant_options) as plant:
        plant.initialize(0.0)
        out = np.empty((len(inputs) + 1, 4))
        out[0] = plant.outputs()
        for k, row in enumerate(inputs):
            plant.set_inputs(row)
            plant.do_step(k * h, h)
            out[k + 1] = plant.outputs()
    return out


@pytest.mark.parametrize("h", [0.1, 0.05])
def test_me_integrator_is_accurate_over_large_communication_steps(fmus, version, h):
    """Over a 0.1 s (0.05 s) step the ME integrator's tolerance matters (at 1 ms a step
    is nearly exact whatever it is): 4 s of piecewise-constant inputs switching every
    0.5 s must still match DOP853 at rtol 1e-12 to 1e-6."""
    steps_per_segment = round(0.5 / h)
    inputs = _recorded_input(round(4.0 / h), segment=steps_per_segment, seed=11)
    reference = simulate_piecewise(Z0, h, inputs)
    assert np.ptp(reference[:, 1]) > 0.5  # the pendulum really swings: a nonlinear test
    error = np.abs(_run_with_step(fmus[version], "me", inputs, h) - reference).max(axis=0)
    assert np.all(error < 1e-6), error


@pytest.mark.parametrize("interface", ["cs", "me"])
def test_provenance_names_the_file_version_and_hash(fmu_path, version, interface):
    import hashlib
    import json

    with FmuPlant(fmu_path, interface=interface) as plant:
        provenance = plant.provenance
        provenance["sha256"] = "changed"  # a new dict each time: the plant's own is untouched
        assert plant.provenance["sha256"] != "changed"
        provenance = plant.provenance
    assert provenance["file_name"] == fmu_path.name == "CartPendulum.fmu"
    assert provenance["path"] == str(fmu_path.resolve())
    assert provenance["sha256"] == hashlib.sha256(fmu_path.read_bytes()).hexdigest()
    assert provenance["fmi_version"] == f"{version}.0"
    assert provenance["model_name"] == "CartPendulum"
    assert provenance["interface_used"] == interface
    json.dumps(provenance)  # plain values, ready for metadata.json
