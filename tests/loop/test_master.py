"""The master on mock plants: exact grid, zero-order hold, row contents, failures."""

import math

import numpy as np
import pytest
import scipy.linalg
from mock_loop import H_PAPER, FeedbackController, LinearMockPlant, make_master
from vendor_plant.reference import A_PAPER, B_PAPER

from cosim.errors import MappingError, PlantSetupError, SimulationError
from cosim.loop.blocks import (
    PAPER_REFERENCE_TERMS,
    ActuatorFault,
    Disturbance,
    ReferenceModel,
    Sinusoid,
    SinusoidSum,
    step_times,
)
from cosim.loop.columns import BASE_COLUMNS, STANDARD_CONTROLLER_COLUMNS
from cosim.loop.master import Master
from cosim.loop.observers import Recorder


def paper_fault(scenario: int) -> ActuatorFault:
    """The paper's fault (eq. 10-11): scenario 1 ``0.2 e_d + 0.4``, scenario 2 adds ``0.9 sin(0.3 t)``."""
    extra = (Sinusoid(0.9, 0.3, 0.0, "sin"),) if scenario == 2 else ()
    return ActuatorFault(bias=0.4, error_gains=(0.2, 0.0, 0.0, 0.0), sinusoids=extra)


Z0 = [0.12, 0.34, 0.23, 0.19]


def test_step_times_exact_after_a_million_steps():
    t0, h, n = 0.1, 1e-3, 10**6
    times = step_times(t0, h, n)
    expected = np.array([t0 + k * h for k in range(n + 1)])  # Python float, from integer k
    assert np.array_equal(times, expected)
    assert times[-1] == t0 + n * h
    # The test can fail: accumulating h drifts off the grid.
    accumulated = np.cumsum(np.concatenate(([t0], np.full(n, h))))
    assert not np.array_equal(accumulated, expected)


def test_master_grid_and_zero_order_hold():
    t0, h, n = 0.1, 1e-3, 3000
    plant = LinearMockPlant(Z0, h=h)
    ctrl = FeedbackController()
    rec = Recorder()
    master = make_master(
        plant,
        ctrl,
        t0=t0,
        h=h,
        n_steps=n,
        disturbance=Disturbance(kind="paper", mass_matrix=((22.1, 0.812), (0.812, 0.3024))),
        fault=paper_fault(2),
    )
    outcome = master.run([rec])
    assert outcome.status == "completed" and outcome.n_rows == n + 1
    assert plant.initialized_at == t0 and not plant.closed  # the caller closes
    # grid: do_step(t_k, h) with t_k == t0 + k*h exactly
    assert plant.step_times == [t0 + k * h for k in range(n)]
    res = rec.result()
    assert res.dtype.names[0] == "time"
    assert np.array_equal(res["time"], np.array([t0 + k * h for k in range(n + 1)]))
    assert np.array_equal(master.times(), res["time"])
    # ZOH: the inputs the plant held over [t_k, t_k + h) are the row's u_tilde, F, tau
    given = np.array(plant.step_inputs)
    assert np.array_equal(given[:, 0], res["u_tilde"][:n])
    assert np.array_equal(given[:, 1], res["F_dist"][:n])
    assert np.array_equal(given[:, 2], res["tau_dist"][:n])
    # the row's outputs are those at t_k, before the step that t_k's inputs drive
    states = np.array(plant.states_before)
    for i, name in enumerate(("d", "theta", "d_dot", "theta_dot")):
        assert np.array_equal(res[name][:n], states[:, i])
    # the controller saw t_k and e_k = z_k - z_r(t_k), and r(t_k)
    calls_t = [c[0] for c in ctrl.calls]
    assert calls_t == [t0 + k * h for k in range(n + 1)]
    e_seen = np.array([c[1] for c in ctrl.calls])
    np.testing.assert_array_equal(e_seen[:, 0], res["e_d"])
    np.testing.assert_array_equal(res["e_d"], res["d"] - res["d_ref"])
    r = np.array([c[2] for c in ctrl.calls])
    np.testing.assert_allclose(r, 0.5 * np.sin(2 * res["time"]) + 0.12 * np.cos(1.5 * res["time"]), atol=1e-14)
    # fault and disturbance columns by hand
    t = res["time"]
    xi = 0.2 * res["e_d"] + 0.4 + 0.9 * np.sin(0.3 * t)
    np.testing.assert_allclose(res["xi_a"], xi, atol=1e-13)
    np.testing.assert_array_equal(res["u_tilde"], res["u"] + res["xi_a"])
    dd1 = 0.45 * np.sin(0.6 * res["d"] * t)
    dd2 = 0.15 * np.cos(0.8 * res["theta"] * t)
    np.testing.assert_allclose(res["F_dist"], -(22.1 * dd1 + 0.812 * dd2), atol=1e-13)
    np.testing.assert_allclose(res["tau_dist"], -(0.812 * dd1 + 0.3024 * dd2), atol=1e-13)
    # reset got e(t0) = z0 - z_r(t0) = z0
    np.testing.assert_array_equal(ctrl.reset_args[0], Z0)
    assert ctrl.reset_args[1] == t0


def test_master_closed_loop_matches_independent_recurrence():
    """Linear plant + u = H e + fault: the exact discrete closed loop, computed here."""
    h, n = 1e-3, 4000
    plant = LinearMockPlant(Z0, h=h)
    rec = Recorder()
    make_master(plant, FeedbackController(), h=h, n_steps=n, fault=paper_fault(1)).run([rec])
    res = rec.result()
    # independent: z_r from solve_ivp of the continuous ODE, plant by expm
    from scipy.integrate import solve_ivp

    t_eval = np.arange(n + 1) * h
    sol = solve_ivp(
        lambda t, x: A_PAPER @ x + B_PAPER * (0.5 * np.sin(2 * t) + 0.12 * np.cos(1.5 * t)),
        (0, t_eval[-1]),
        np.zeros(4),
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        t_eval=t_eval,
    )
    zr = sol.y.T
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = A_PAPER, B_PAPER
    Md = scipy.linalg.expm(M * h)
    z = np.array(Z0)
    zs = [z]
    for k in range(n):
        e = z - zr[k]
        u = H_PAPER @ e + 0.2 * e[0] + 0.4
        z = Md[:4, :4] @ z + Md[:4, 4] * u
        zs.append(z)
    zs = np.array(zs)
    got = np.column_stack([res[c] for c in ("d", "theta", "d_dot", "theta_dot")])
    assert np.max(np.abs(got - zs)) < 1e-8


def test_row_columns_nan_for_missing_signals_and_extras_appended():
    plant = LinearMockPlant(Z0, h=1e-3)
    rec = Recorder()
    make_master(plant, FeedbackController(signal_names=("gain_norm", "s")), n_steps=10).run([rec])
    res = rec.result()
    assert res.dtype.names == BASE_COLUMNS + STANDARD_CONTROLLER_COLUMNS + ("gain_norm",)
    # signals() returns [k, 2k] for names (gain_norm, s) after k calls
    np.testing.assert_array_equal(res["gain_norm"], np.arange(1, 12, dtype=float))
    np.testing.assert_array_equal(res["s"], 2.0 * np.arange(1, 12))
    for name in ("xi_hat", "w_hat_1", "w_hat_4"):
        assert np.all(np.isnan(res[name]))


class NumberedSignalsController(FeedbackController):
    """signals() is a numpy array: signal i after k calls is 10 i + k."""

    def signals(self):
        return 10.0 * np.arange(len(self.signal_names)) + len(self.calls)


@pytest.mark.parametrize(
    "signal_names",
    [
        (*STANDARD_CONTROLLER_COLUMNS, "u_n", "u_s"),  # already in column order (the proposed one)
        ("u_n", "w_hat_2", "s"),  # partly standard, out of order
    ],
)
def test_each_controller_column_holds_the_signal_of_its_name(signal_names):
    rec = Recorder()
    make_master(LinearMockPlant(Z0, h=1e-3), NumberedSignalsController(signal_names=signal_names), n_steps=5).run([rec])
    res = rec.result()
    calls = np.arange(1, 7, dtype=float)
    for i, name in enumerate(signal_names):
        np.testing.assert_array_equal(res[name], 10.0 * i + calls, err_msg=name)
    for name in STANDARD_CONTROLLER_COLUMNS:
        if name not in signal_names:
            assert np.all(np.isnan(res[name])), name


def test_final_row_holds_outputs_at_t_end_and_is_not_applied():
    h, n = 1e-3, 50
    plant = LinearMockPlant(Z0, h=h)
    rec = Recorder()
    make_master(plant, FeedbackController(), h=h, n_steps=n).run([rec])
    res = rec.result()
    assert len(res) == n + 1 and len(plant.step_times) == n
    np.testing.assert_array_equal([res[c][-1] for c in ("d", "theta", "d_dot", "theta_dot")], plant.z)
    assert np.all(np.isfinite(res[-1].tolist()[:19]))


class _Events:
    def __init__(self):
        self.events = []

    def on_start(self, info):
        self.events.append(("start", info.n_rows, info.columns[0]))

    def on_step(self, k, row):
        self.events.append(("step", k))

    def on_finish(self, outcome):
        self.events.append(("finish", outcome.status, outcome.failure_time, outcome.n_rows))


def test_non_finite_controller_output_raises_naming_signal_and_time():
    h = 1e-3
    plant = LinearMockPlant(Z0, h=h)
    rec, ev = Recorder(), _Events()
    master = make_master(plant, FeedbackController(nan_at=7), h=h, n_steps=100)
    with pytest.raises(SimulationError, match=r"controller output u is not finite at t = 0\.007 s"):
        master.run([rec, ev])
    assert rec.n_rows == 7  # rows 0..6 kept
    assert len(rec.result()) == 7
    assert ev.events[0] == ("start", 101, "time")
    assert ev.events[-1][:3] == ("finish", "failed", 7 * h)
    assert len(plant.step_times) == 7


def test_non_finite_fault_names_the_fault():
    plant = LinearMockPlant(Z0, h=1e-3)
    fault = ActuatorFault(bias=1e308, sinusoids=(Sinusoid(1e308, 0.0, math.pi / 2),))  # inf at t = 0
    with pytest.raises(SimulationError, match=r"actuator fault xi_a is not finite at t = 0\.0 s"):
        make_master(plant, FeedbackController(), n_steps=5, fault=fault).run([Recorder()])


def test_plant_failure_midway_keeps_rows_and_reports_failed():
    h = 1e-3
    plant = LinearMockPlant(Z0, h=h, fail_at_step=25)
    rec, ev = Recorder(), _Events()
    with pytest.raises(SimulationError, match="doStep failed"):
        make_master(plant, FeedbackController(), h=h, n_steps=100).run([rec, ev])
    # the row of t_25 (outputs and the inputs that made doStep fail) is recorded
    assert rec.n_rows == 26
    assert rec.outcome.status == "failed" and rec.outcome.failure_time == 25 * h
    assert "doStep failed" in rec.outcome.reason
    assert ev.events[-1] == ("finish", "failed", 25 * h, 26)


def test_plant_without_disturbance_inputs():
    class ForceOnlyPlant(LinearMockPlant):
        input_names = ("u",)

        def set_inputs(self, values):
            assert len(values) == 1
            super().set_inputs([values[0], 0.0, 0.0])

    rec, full = Recorder(), Recorder()
    make_master(ForceOnlyPlant(Z0, h=1e-3), FeedbackController(), n_steps=20).run([rec])
    make_master(LinearMockPlant(Z0, h=1e-3), FeedbackController(), n_steps=20).run([full])
    assert len(rec.result()) == 21
    # without a disturbance the unmapped inputs would have been zero: the same run
    np.testing.assert_array_equal(rec.result()["d"], full.result()["d"])
    with pytest.raises(MappingError, match="F_dist"):
        make_master(
            ForceOnlyPlant(Z0, h=1e-3),
            FeedbackController(),
            n_steps=20,
            disturbance=Disturbance(kind="paper", mass_matrix=((1, 0), (0, 1))),
        )


def test_cart_friction_acts_on_the_velocity_of_each_row():
    """Row k's F_dist is -F_c tanh(d_dot_k / v_s), with d_dot_k the plant's output read at t_k."""
    rec = Recorder()
    friction = Disturbance(friction=6.0, friction_velocity=0.5)  # wide: F_dist follows d_dot
    make_master(LinearMockPlant(Z0, h=1e-3), FeedbackController(), n_steps=200, disturbance=friction).run([rec])
    rows = rec.result()
    np.testing.assert_allclose(rows["F_dist"], -6.0 * np.tanh(rows["d_dot"] / 0.5), rtol=1e-14, atol=0)
    assert np.all(rows["tau_dist"] == 0.0) and np.ptp(rows["F_dist"]) > 0.1
    with pytest.raises(MappingError, match="friction"):

        class ForceOnlyPlant(LinearMockPlant):
            input_names = ("u",)

        make_master(ForceOnlyPlant(Z0, h=1e-3), FeedbackController(), n_steps=20, disturbance=friction)


def test_master_rejects_bad_step():
    with pytest.raises(ValueError, match=r"h = -0\.001"):
        make_master(LinearMockPlant(Z0, h=1e-3), FeedbackController(), h=-1e-3)
    with pytest.raises(ValueError, match="n_steps"):
        make_master(LinearMockPlant(Z0, h=1e-3), FeedbackController(), n_steps=0)


class ShuffledOutputsPlant(LinearMockPlant):
    """The same plant reporting its outputs as a list, in another order, with an extra one."""

    output_names = ("theta_dot", "energy", "d", "d_dot", "theta")

    def outputs(self):
        d, theta, d_dot, theta_dot = self.z.tolist()
        return [theta_dot, 123.0, d, d_dot, theta]


def test_outputs_in_another_order_or_as_a_list_are_read_by_name():
    n = 200
    plain, shuffled = Recorder(), Recorder()
    make_master(LinearMockPlant(Z0, h=1e-3), FeedbackController(), n_steps=n).run([plain])
    make_master(ShuffledOutputsPlant(Z0, h=1e-3), FeedbackController(), n_steps=n).run([shuffled])
    a, b = plain.result(), shuffled.result()
    for name in BASE_COLUMNS:
        np.testing.assert_array_equal(b[name], a[name], err_msg=name)
    assert b["d"][0] == Z0[0] and b["theta_dot"][0] == Z0[3]


def test_a_plant_with_a_subset_of_the_inputs_gets_those_values_in_its_order():
    class ForceAndTorquePlant(LinearMockPlant):
        input_names = ("u", "tau_dist")

        def set_inputs(self, values):
            self.received = [*getattr(self, "received", []), list(values)]
            super().set_inputs([values[0], 0.0, values[1]])

    plant = ForceAndTorquePlant(Z0, h=1e-3)
    rec = Recorder()
    disturbance = Disturbance(kind="paper", mass_matrix=((22.1, 0.812), (0.812, 0.3024)))
    with pytest.raises(MappingError, match=r"no input\(s\) \['F_dist'\]"):
        make_master(plant, FeedbackController(), n_steps=30, disturbance=disturbance)
    make_master(plant, FeedbackController(), n_steps=30, fault=paper_fault(2)).run([rec])
    res = rec.result()
    np.testing.assert_array_equal(np.array(plant.received), np.column_stack([res["u_tilde"], res["tau_dist"]])[:-1])
    assert np.all(res["u_tilde"] != res["u"])  # the fault acts


class StepTimeRecordingPlant:
    """A plant that only records the (t, h) of every do_step; constant outputs, force input only."""

    input_names = ("u",)
    output_names = ("d", "theta", "d_dot", "theta_dot")

    def __init__(self, n_steps):
        self.t = np.empty(n_steps)
        self.h = np.empty(n_steps)
        self.n = 0
        self.inputs_seen = 0
        self._y = np.zeros(4)

    def initialize(self, t0):
        pass

    def set_inputs(self, values):
        self.inputs_seen += 1

    def do_step(self, t, h):
        self.t[self.n] = t
        self.h[self.n] = h
        self.n += 1

    def outputs(self):
        return self._y

    def close(self):
        pass


class ZeroController:
    name = "zero"
    signal_names = ()

    def reset(self, e0, t0=0.0):
        pass

    def step(self, t, e, r=0.0):
        return 0.0

    def signals(self):
        return ()


class _RowTimes:
    """Observer keeping each row's time and the last row (a full Recorder of 10^6 rows is ~200 MB)."""

    def on_start(self, info):
        self.times = np.full(info.n_rows, np.nan)
        self.last_row = None

    def on_step(self, k, row):
        self.times[k] = row[0]
        self.last_row = row

    def on_finish(self, outcome):
        self.outcome = outcome


@pytest.mark.slow  # about 5 s each: 10^6 passes through the master's loop
@pytest.mark.parametrize("t0, h", [(12.5, 1e-3), (-0.7, 0.1 / 3)])
def test_master_step_grid_exact_after_a_million_steps(t0, h):
    """The master itself (not only step_times): every do_step t is t0 + k*h, exactly."""
    n = 10**6
    plant = StepTimeRecordingPlant(n)
    rows = _RowTimes()
    reference = ReferenceModel(A_PAPER, B_PAPER, SinusoidSum())
    outcome = Master(plant, ZeroController(), reference, t0=t0, h=h, n_steps=n).run([rows])
    assert outcome.status == "completed" and outcome.n_rows == n + 1
    assert plant.n == n and plant.inputs_seen == n
    expected = np.array([t0 + k * h for k in range(n)])  # Python floats from the integer k
    assert np.array_equal(plant.t, expected)
    assert np.all(plant.h == h)
    assert rows.times[-1] == t0 + n * h and rows.last_row[0] == t0 + n * h
    assert np.array_equal(rows.times[:-1], expected)
    # The check has teeth: a loop accumulating t += h leaves this grid.
    accumulated = t0 + np.cumsum(np.concatenate(([0.0], np.full(n - 1, h))))
    assert not np.array_equal(accumulated, expected)


class _FailingInitPlant(LinearMockPlant):
    def initialize(self, t0):
        raise SimulationError("mock plant: the parameter k = -1 is refused")


class _NonFiniteStartPlant(LinearMockPlant):
    def outputs(self):
        z = self.z.copy()
        if not self.step_times:
            z[1] = math.nan
        return z


@pytest.mark.parametrize(
    "plant_class, message",
    [
        (_FailingInitPlant, r"plant initialisation at t = 0\.5 s failed: mock plant: the parameter k = -1 is refused"),
        (_NonFiniteStartPlant, r"plant outputs at t = 0\.5 s, before any step, are not finite: .*'theta': nan"),
    ],
)
def test_failure_before_the_first_step_is_a_setup_error(plant_class, message):
    plant = plant_class(Z0, h=1e-3)
    rec = Recorder()
    with pytest.raises(PlantSetupError, match=message) as caught:
        make_master(plant, FeedbackController(), t0=0.5, n_steps=10).run([rec])
    assert caught.value.exit_code == 2
    assert plant.step_times == [] and rec.n_rows == 0
    assert rec.outcome.status == "failed" and rec.outcome.stage == "initialisation"
    assert rec.outcome.error_type == "PlantSetupError" and rec.outcome.failure_time == 0.5


def test_failure_at_the_first_do_step_is_a_simulation_failure():
    rec = Recorder()
    with pytest.raises(SimulationError) as caught:
        make_master(LinearMockPlant(Z0, h=1e-3, fail_at_step=0), FeedbackController(), n_steps=10).run([rec])
    assert not isinstance(caught.value, PlantSetupError)
    assert rec.outcome.stage == "simulation" and rec.n_rows == 1


def test_controller_is_reset_with_the_error_to_a_non_zero_reference_start():
    """With z_r(t0) = z0 != 0 the controller is reset with e0 = y(t0) - z0, its first
    step sees the same error, and the recorded reference is the ODE's solution from z0."""
    from scipy.integrate import solve_ivp

    t0, h, n = 0.25, 1e-3, 500
    z_ref0 = np.array([-0.07, 0.11, 0.05, -0.4])
    plant = LinearMockPlant(Z0, h=h)
    ctrl = FeedbackController()
    reference = ReferenceModel(A_PAPER, B_PAPER, SinusoidSum(terms=PAPER_REFERENCE_TERMS), z0=z_ref0)
    rec = Recorder()
    Master(plant, ctrl, reference, t0=t0, h=h, n_steps=n).run([rec])
    expected_e0 = np.array([0.12 + 0.07, 0.34 - 0.11, 0.23 - 0.05, 0.19 + 0.4])
    np.testing.assert_allclose(ctrl.reset_args[0], expected_e0, rtol=0, atol=1e-15)
    assert ctrl.reset_args[1] == t0
    np.testing.assert_allclose(ctrl.calls[0][1], expected_e0, rtol=0, atol=1e-15)
    res = rec.result()
    z_rec = np.column_stack([res[c] for c in ("d_ref", "theta_ref", "d_dot_ref", "theta_dot_ref")])
    np.testing.assert_array_equal(z_rec[0], z_ref0)
    t_eval = t0 + np.arange(n + 1) * h
    sol = solve_ivp(
        lambda t, x: A_PAPER @ x + B_PAPER * (0.5 * np.sin(2 * t) + 0.12 * np.cos(1.5 * t)),
        (t0, t_eval[-1]),
        z_ref0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
        t_eval=t_eval,
    )
    assert np.max(np.abs(z_rec - sol.y.T)) < 1e-10
