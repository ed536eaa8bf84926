"""The compiled closed loop against the Python loop (the reference implementation).

Every column of every row must agree to 1e-12 (in practice they are bit-identical:
same operations in the same order). Cases: our FMU in Co-Simulation and in Model
Exchange (the plant's Dormand-Prince steps compiled into the loop), FMI 2 and 3, the
identity mapping and an affine mapping with a subset of inputs, and the mapped vendor
FMU (ME-only, mm and degrees). The hand-back of ME statuses and events to the
Python integrator is tested in test_compiled_loop_me.py.
"""

import numpy as np
import pytest

from controller import make_controller
from controller.design import linear_model, nominal_mass_matrix
from cosim.errors import SimulationError
from cosim.fmi import FmuPlant, PlantMapping, SignalMap
from cosim.loop.blocks import (
    ActuatorFault,
    Disturbance,
    ReferenceModel,
    Sinusoid,
    SinusoidSum,
)
from cosim.loop.master import Master
from cosim.loop.observers import Recorder

H = 1e-3
N_STEPS = 5000  # more than one compiled block (4096 rows)
ADAPTIVE = "proposed-adaptive-bound"
# the initial state: start values of the state outputs (the FMU has no d0.. parameters)
Z0 = {"d": 0.12, "theta": 0.34, "d_dot": 0.23, "theta_dot": 0.19}


def _parts(*, random=True):
    A, B = linear_model()
    reference = ReferenceModel(
        A, B, SinusoidSum(terms=(Sinusoid(0.5, 2.0, 0.0, "sin"), Sinusoid(0.12, 1.5, 0.0, "cos")))
    )
    disturbance = Disturbance(
        kind="paper-random" if random else "paper",
        mass_matrix=nominal_mass_matrix(Mc=18.04, Mp=4.06, lg=0.2, Ir=0.14),
        seed=11,
    )
    fault = ActuatorFault(
        effectiveness=0.9, bias=0.4, error_gains=(0.2, 0.01, 0.0, 0.0), sinusoids=(Sinusoid(0.9, 0.3, 0.0, "sin"),)
    )
    return A, B, reference, disturbance, fault


def _run(
    fmu, mapping, loop, *, interface="cs", n_steps=N_STEPS, fault=None, random=True, options=None, method="proposed"
):
    A, B, reference, disturbance, default_fault = _parts(random=random)
    controller = make_controller(method, A=A, B=B, h=H, options=options or {"H": "paper"})
    recorder = Recorder()
    with FmuPlant(fmu, mapping, interface=interface) as plant:
        if "F_dist" not in plant.input_names:
            disturbance = Disturbance()
        master = Master(
            plant,
            controller,
            reference,
            t0=0.0,
            h=H,
            n_steps=n_steps,
            disturbance=disturbance,
            fault=fault or default_fault,
            loop=loop,
        )
        try:
            master.run([recorder])
            error = None
        except SimulationError as exc:
            error = exc
        end_time, end_outputs = plant.time, plant.outputs()
    return master.loop_used, recorder, error, (end_time, end_outputs), controller


def _assert_same_rows(a: Recorder, b: Recorder):
    ra, rb = a.result(), b.result()
    assert ra.dtype.names == rb.dtype.names and len(ra) == len(rb)
    for name in ra.dtype.names:
        np.testing.assert_allclose(rb[name], ra[name], rtol=0.0, atol=1e-12, err_msg=name)


def _identity_mapping():
    return PlantMapping(
        inputs=PlantMapping.default().inputs, outputs=PlantMapping.default().outputs, parameters=dict(Z0)
    )


def _affine_mapping(*, unstable=False):
    # our FMU behind a conversion: the master's u reaches the FMU as (u - 0.3) / 1.25, and
    # the outputs come back slightly rescaled and offset; no disturbance inputs (a subset
    # of the inputs). ``unstable``: a sign flip on d_dot that drives the loop unstable
    # until the FMU's own integrator gives up (doStep returns fmi2Error).
    return PlantMapping(
        inputs={"u": SignalMap("u", scale=1.25, offset=0.3)},
        outputs={
            "d": SignalMap("d", scale=1.001, offset=0.001),
            "theta": SignalMap("theta", scale=1.0),
            "d_dot": SignalMap("d_dot", scale=-1.0 if unstable else 0.999),
            "theta_dot": SignalMap("theta_dot", offset=-0.002),
        },
        parameters=dict(Z0),
    )


@pytest.mark.parametrize("mapping_kind", ["identity", "affine"])
def test_cs_compiled_equals_python(fmu_path, mapping_kind):
    mapping = _identity_mapping() if mapping_kind == "identity" else _affine_mapping()
    used_py, rec_py, err_py, end_py, ctrl_py = _run(fmu_path, mapping, "python")
    used_c, rec_c, err_c, end_c, ctrl_c = _run(fmu_path, mapping, "auto")
    assert (used_py, used_c) == ("python", "compiled")
    assert err_py is None and err_c is None
    assert rec_c.n_rows == rec_py.n_rows == N_STEPS + 1
    assert rec_c.outcome == rec_py.outcome
    _assert_same_rows(rec_py, rec_c)
    # the plant and the controller are left where the Python loop leaves them
    assert end_c[0] == end_py[0] == pytest.approx(N_STEPS * H)
    np.testing.assert_array_equal(end_c[1], end_py[1])
    np.testing.assert_array_equal(ctrl_c.native_step().state, ctrl_py.native_step().state)
    assert np.ptp(rec_c.result()["u_tilde"]) > 1.0  # the loop is doing something


def test_adaptive_bound_variant_compiled_equals_python(fmu2_path):
    options = {"H": "paper"}
    py = _run(fmu2_path, _identity_mapping(), "python", n_steps=1500, options=options, method=ADAPTIVE)
    c = _run(fmu2_path, _identity_mapping(), "compiled", n_steps=1500, options=options, method=ADAPTIVE)
    assert c[0] == "compiled"
    _assert_same_rows(py[1], c[1])
    assert "eps_r_hat" in c[1].columns


@pytest.mark.parametrize("mapping_kind", ["identity", "affine"])
def test_me_compiled_equals_python(fmu_path, mapping_kind):
    mapping = _identity_mapping() if mapping_kind == "identity" else _affine_mapping()
    n = 500  # 0.5 s
    used_py, rec_py, err_py, end_py, ctrl_py = _run(fmu_path, mapping, "python", interface="me", n_steps=n)
    used_c, rec_c, err_c, end_c, ctrl_c = _run(fmu_path, mapping, "compiled", interface="me", n_steps=n)
    assert (used_py, used_c) == ("python", "compiled")
    assert err_py is None and err_c is None
    assert rec_c.n_rows == rec_py.n_rows == n + 1 and rec_c.outcome == rec_py.outcome
    _assert_same_rows(rec_py, rec_c)
    assert end_c[0] == end_py[0] == pytest.approx(n * H)
    np.testing.assert_array_equal(end_c[1], end_py[1])
    np.testing.assert_array_equal(ctrl_c.native_step().state, ctrl_py.native_step().state)
    assert np.ptp(rec_c.result()["u_tilde"]) > 1.0
    # and the Model Exchange rows match Co-Simulation's (the FMU's own integrator: same physics)
    _, rec_cs, *_ = _run(fmu_path, mapping, "compiled", n_steps=n)
    for name in ("d", "theta", "d_dot", "theta_dot", "u"):
        np.testing.assert_allclose(rec_c.result()[name], rec_cs.result()[name], atol=1e-6, err_msg=name)


def test_me_auto_takes_the_compiled_loop(fmu2_path):
    used, rec, err, *_ = _run(fmu2_path, _identity_mapping(), "auto", interface="me", n_steps=20)
    assert used == "compiled" and err is None and rec.n_rows == 21


def test_vendor_fmu_compiled_equals_python(vendor_fmu_path, vendor_mapping_path):
    mapping = PlantMapping.from_toml(vendor_mapping_path)
    mapping = PlantMapping(inputs=mapping.inputs, outputs=mapping.outputs, parameters={**dict(mapping.parameters)})
    py = _run(vendor_fmu_path, mapping, "python", interface="auto", n_steps=500)
    c = _run(vendor_fmu_path, mapping, "compiled", interface="auto", n_steps=500)
    assert (py[0], c[0]) == ("python", "compiled")
    assert py[2] is None and c[2] is None
    _assert_same_rows(py[1], c[1])
    np.testing.assert_array_equal(c[3][1], py[3][1])
    assert np.ptp(c[1].result()["u_tilde"]) > 0.1  # the loop is doing something (from rest)


def test_observer_without_block_form_takes_the_python_loop(fmu2_path):
    A, B, reference, disturbance, fault = _parts()
    controller = make_controller("proposed", A=A, B=B, h=H, options={"H": "paper"})
    rows = []

    class Plain:
        def on_start(self, info):
            pass

        def on_step(self, k, row):
            rows.append(list(row))

        def on_finish(self, outcome):
            pass

    with FmuPlant(fmu2_path, _identity_mapping()) as plant:
        master = Master(plant, controller, reference, t0=0.0, h=H, n_steps=50, disturbance=disturbance, fault=fault)
        master.run([Plain()])
    assert master.loop_used == "python" and len(rows) == 51


def test_a_non_finite_signal_midway_fails_alike(fmu2_path):
    # effectiveness 1e308: xi_a = (1e308 - 1) u overflows as soon as |u| > ~1.8 N
    fault = ActuatorFault(effectiveness=1e308)
    py = _run(fmu2_path, _identity_mapping(), "python", fault=fault, n_steps=500)
    c = _run(fmu2_path, _identity_mapping(), "compiled", fault=fault, n_steps=500)
    assert py[2] is not None and c[2] is not None
    assert str(c[2]) == str(py[2]) and "xi_a" in str(c[2])
    assert c[1].outcome == py[1].outcome and c[1].outcome.status == "failed"
    _assert_same_rows(py[1], c[1])


def test_an_fmu_error_midway_fails_alike(fmu_path):
    py = _run(fmu_path, _affine_mapping(unstable=True), "python", n_steps=400)
    c = _run(fmu_path, _affine_mapping(unstable=True), "compiled", n_steps=400)
    assert py[2] is not None and c[2] is not None
    assert str(c[2]) == str(py[2]) and "doStep from t = " in str(c[2])
    assert c[1].outcome == py[1].outcome and c[1].outcome.stage == "simulation"
    _assert_same_rows(py[1], c[1])


def test_the_cart_friction_takes_the_python_loop(fmu2_path):
    # the kernel computes the paper's delta_D only: with the friction on, the master runs the
    # Python loop, whose F_dist has the friction in it
    A, B, reference, _, fault = _parts()
    controller = make_controller("proposed", A=A, B=B, h=H, options={"H": "paper"})
    recorder = Recorder()
    with FmuPlant(fmu2_path, _identity_mapping()) as plant:
        master = Master(
            plant, controller, reference, t0=0.0, h=H, n_steps=50, disturbance=Disturbance(friction=3.0), fault=fault
        )
        master.run([recorder])
    rows = recorder.result()
    assert master.loop_used == "python"
    np.testing.assert_allclose(rows["F_dist"], -3.0 * np.tanh(rows["d_dot"] / 1e-3), rtol=1e-14, atol=0)


def test_python_switch_and_bad_loop_value(fmu2_path):
    used, *_ = _run(fmu2_path, _identity_mapping(), "python", n_steps=10)
    assert used == "python"
    A, B, reference, *_ = _parts()
    controller = make_controller("proposed", A=A, B=B, h=H, options={"H": "paper"})
    with FmuPlant(fmu2_path) as plant, pytest.raises(ValueError, match="loop"):
        Master(plant, controller, reference, t0=0.0, h=H, n_steps=10, loop="numba")


def test_the_kernels_progress_slots_are_the_runners_cell_layout():
    # the kernel writes each row into the runner's shared cell through these views
    from cosim.loop.compiled import PROGRESS_BEAT, PROGRESS_STAGE, PROGRESS_STEP, PROGRESS_TIME
    from cosim.runner._wire import STAGES, ProgressCell

    cell = ProgressCell.create()
    try:
        ints, floats = cell.views()
        ints[PROGRESS_BEAT] = 7
        ints[PROGRESS_STEP] = 1234
        floats[PROGRESS_TIME] = 1.234
        ints[PROGRESS_STAGE] = STAGES.index("simulation")
        del ints, floats
        assert cell.read() == (7, 1234, 1.234, "simulation")
    finally:
        cell.close()


def test_the_kernel_records_mirror_the_c_structs_field_for_field(monkeypatch):
    import ctypes

    from cosim.fmi.compiled_step import FmuControllerRecord, MeStepRecord, dopri5_library
    from cosim.loop import kernel

    assert kernel.layout_differences() == []
    layout = dopri5_library().cosim_me_step_layout
    assert layout(-1) == ctypes.sizeof(MeStepRecord)
    assert [layout(i) for i in range(len(MeStepRecord._fields_))] == [
        getattr(MeStepRecord, name).offset for name, *_ in MeStepRecord._fields_
    ]
    assert layout(len(MeStepRecord._fields_)) == -1
    # the controller FMU's step record (cosim/fmi/csrc/controller_step.h)
    layout = dopri5_library().cosim_fmu_controller_layout
    assert layout(-1) == ctypes.sizeof(FmuControllerRecord)
    assert [layout(i) for i in range(len(FmuControllerRecord._fields_))] == [
        getattr(FmuControllerRecord, name).offset for name, *_ in FmuControllerRecord._fields_
    ]
    assert layout(len(FmuControllerRecord._fields_)) == -1

    # and the comparison can fail: a mirror of the block record without its last field
    class Short(ctypes.Structure):
        _fields_ = kernel.BlockRecord._fields_[:-1]

    records = (*kernel.RECORDS[:3], Short)
    monkeypatch.setattr(kernel, "RECORDS", records)
    assert kernel.layout_differences() != []
