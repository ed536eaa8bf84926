"""The CartPendulum FMU's physics against independent references.

* Co-Simulation trajectories (FMI 2 and 3) against scipy ``solve_ivp`` (DOP853,
  rtol = atol = 1e-12) of eq. (1) written here from plant.md, not from the C code.
* Model Exchange derivatives against eq. (1) evaluated with ``numpy.linalg.solve``.
* ``linearized = true`` against the exact matrix-exponential solution of the
  linearisation of eq. (1) derived here (mass matrix at theta = 0), and the printed
  A, B of plant.md.
"""

from __future__ import annotations

import ctypes
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
from scipy.integrate import solve_ivp

DEFAULTS = dict(Mc=18.04, Mp=4.06, lg=0.2, Ir=0.14, eta_c=44.84, eta_p=0.0015, g=9.81)
STATE_NAMES = ("d", "theta", "d_dot", "theta_dot")
INITIAL_NAMES = ("d", "theta", "d_dot", "theta_dot")  # the states take start values
INPUT_NAMES = ("u", "F_dist", "tau_dist")


def reference_rhs(p: dict, x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Eq. (1) of plant.md: M(theta) q'' = forces, solved with numpy."""
    _d, theta, d_dot, theta_dot = x
    u, f_dist, tau_dist = w
    mass = np.array(
        [
            [p["Mc"] + p["Mp"], p["Mp"] * p["lg"] * math.cos(theta)],
            [p["Mp"] * p["lg"] * math.cos(theta), p["Ir"] + p["Mp"] * p["lg"] ** 2],
        ]
    )
    forces = np.array(
        [
            u + f_dist - p["eta_c"] * d_dot + p["Mp"] * p["lg"] * theta_dot**2 * math.sin(theta),
            tau_dist - p["eta_p"] * theta_dot - p["Mp"] * p["g"] * p["lg"] * math.sin(theta),
        ]
    )
    d_ddot, theta_ddot = np.linalg.solve(mass, forces)
    return np.array([d_dot, theta_dot, d_ddot, theta_ddot])


def linear_system(p: dict) -> tuple[np.ndarray, np.ndarray]:
    """Linearisation of eq. (1) about rest: z' = A z + B w with w = (u, F_dist, tau_dist)."""
    mass = np.array([[p["Mc"] + p["Mp"], p["Mp"] * p["lg"]], [p["Mp"] * p["lg"], p["Ir"] + p["Mp"] * p["lg"] ** 2]])
    stiffness = np.diag([0.0, p["Mp"] * p["g"] * p["lg"]])
    damping = np.diag([p["eta_c"], p["eta_p"]])
    inverse = np.linalg.inv(mass)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-inverse @ stiffness, -inverse @ damping]])
    b = np.vstack([np.zeros((2, 3)), inverse @ np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])])
    return a, b


@dataclass(frozen=True)
class Case:
    """One Co-Simulation scenario: parameters, initial state, piecewise-constant inputs, step."""

    label: str
    params: dict
    x0: tuple[float, float, float, float]
    # (start time, (u, F_dist, tau_dist)); breakpoints lie on every tested step grid
    schedule: tuple[tuple[float, tuple[float, float, float]], ...]
    step: float
    t_end: float = 5.0
    extra: dict = field(default_factory=dict)

    def inputs_at(self, t: float) -> tuple[float, float, float]:
        current = self.schedule[0][1]
        for start, values in self.schedule:
            if t >= start:
                current = values
        return current


CASES = [
    Case(
        "defaults, fine step",
        dict(DEFAULTS),
        (0.0, 0.3, 0.0, 0.0),
        ((0.0, (5.0, 0.5, 0.0)), (1.0, (-3.0, 0.5, 0.0)), (2.5, (0.0, 0.5, 0.1)), (4.0, (2.0, -1.0, 0.1))),
        step=1e-4,
    ),
    Case(
        "light cart, large swing, coarse step",
        dict(Mc=5.0, Mp=2.0, lg=0.5, Ir=0.05, eta_c=3.0, eta_p=0.05, g=9.8),
        (0.2, 2.5, 0.4, -1.0),
        ((0.0, (10.0, 0.0, 0.0)), (1.0, (-10.0, 2.0, 0.0)), (2.5, (10.0, 0.0, -0.5)), (4.0, (0.0, 0.0, 0.0))),
        step=0.1,
    ),
    Case(
        "undamped, millisecond step",
        dict(Mc=1.0, Mp=1.0, lg=1.0, Ir=0.1, eta_c=0.0, eta_p=0.0, g=9.81),
        (-1.0, -1.2, 0.0, 2.0),
        ((0.0, (0.0, 0.0, 0.0)), (2.5, (1.5, 0.0, 0.2))),
        step=1e-3,
    ),
    Case(
        "paper plant, step not dividing 5 s",
        dict(DEFAULTS, g=9.8),
        (0.5, -0.8, -0.3, 1.5),
        ((0.0, (20.0, -5.0, 0.3)),),
        step=0.0173,
    ),
]


def _slave_class(version: int):
    return FMU2Slave if version == 2 else FMU3Slave


def _open(fmu_path: Path, version: int, cls, tmp_path: Path):
    description = read_model_description(str(fmu_path))
    unzipdir = tmp_path / f"unzipped{version}"
    if not unzipdir.exists():
        shutil.unpack_archive(str(fmu_path), unzipdir, format="zip")
    vrs = {v.name: v.valueReference for v in description.modelVariables}
    identifier = (
        description.coSimulation if cls in (FMU2Slave, FMU3Slave) else description.modelExchange
    ).modelIdentifier
    fmu = cls(guid=description.guid, unzipDirectory=str(unzipdir), modelIdentifier=identifier, instanceName="test")
    return fmu, vrs


def _set_real(fmu, version: int, vrs: dict, values: dict) -> None:
    refs = [vrs[name] for name in values]
    if version == 2:
        fmu.setReal(refs, list(values.values()))
    else:
        fmu.setFloat64(refs, list(values.values()))


def _get_real(fmu, version: int, vrs: dict, names) -> list[float]:
    refs = [vrs[name] for name in names]
    return fmu.getReal(refs) if version == 2 else fmu.getFloat64(refs)


def _initialise(fmu, version: int, vrs: dict, start: dict, booleans: dict | None = None) -> None:
    fmu.instantiate()
    if version == 2:
        fmu.setupExperiment(startTime=0.0)
    _set_real(fmu, version, vrs, start)
    if booleans:
        fmu.setBoolean([vrs[n] for n in booleans], list(booleans.values()))
    if version == 2:
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()


def run_cosimulation(fmu_path, version, tmp_path, *, params, x0, inputs_at, step, t_end, booleans=None, sample_every=1):
    """Step the FMU from 0 with inputs_at(t_k) held over [t_k, t_k + step); return (t, X)."""
    fmu, vrs = _open(fmu_path, version, _slave_class(version), tmp_path)
    start = dict(params)
    start.update(dict(zip(INITIAL_NAMES, x0, strict=True)))
    n_steps = math.floor(t_end / step + 1e-9)
    times, states = [0.0], []
    try:
        _initialise(fmu, version, vrs, start, booleans)
        states.append(_get_real(fmu, version, vrs, STATE_NAMES))
        input_refs = [vrs[n] for n in INPUT_NAMES]
        state_refs = [vrs[n] for n in STATE_NAMES]
        set_inputs = fmu.setReal if version == 2 else fmu.setFloat64
        get_states = fmu.getReal if version == 2 else fmu.getFloat64
        last_inputs = None
        for k in range(n_steps):
            t_k = k * step
            inputs = inputs_at(t_k + 0.5 * step)  # the segment holding [t_k, t_k + step)
            if inputs != last_inputs:
                set_inputs(input_refs, list(inputs))
                last_inputs = inputs
            fmu.doStep(currentCommunicationPoint=t_k, communicationStepSize=step)
            if (k + 1) % sample_every == 0 or k + 1 == n_steps:
                times.append((k + 1) * step)
                states.append(get_states(state_refs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return np.array(times), np.array(states)


def reference_trajectory(case: Case, times: np.ndarray) -> np.ndarray:
    """solve_ivp of eq. (1), segment by segment so that no step straddles an input jump."""
    breakpoints = [start for start, _ in case.schedule] + [times[-1]]
    x = np.array(case.x0, dtype=float)
    result = np.empty((len(times), 4))
    result[0] = x
    for (start, values), stop in zip(case.schedule, breakpoints[1:], strict=True):
        if stop <= start:
            continue
        w = np.array(values)
        inside = (times > start + 1e-12) & (times <= stop + 1e-12)
        solution = solve_ivp(
            lambda t, y, w=w: reference_rhs(case.params, y, w),
            (start, stop),
            x,
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
            dense_output=True,
        )
        assert solution.success, solution.message
        result[inside] = solution.sol(times[inside]).T
        x = solution.y[:, -1]
    return result


@pytest.mark.parametrize("case", CASES, ids=[c.label for c in CASES])
def test_cosimulation_matches_solve_ivp(case, version, fmu_path, tmp_path):
    sample_every = max(1, round(0.01 / case.step))
    times, states = run_cosimulation(
        fmu_path,
        version,
        tmp_path,
        params=case.params,
        x0=case.x0,
        inputs_at=case.inputs_at,
        step=case.step,
        t_end=case.t_end,
        sample_every=sample_every,
    )
    reference = reference_trajectory(case, times)
    error = np.max(np.abs(states - reference))
    assert times[-1] == pytest.approx(case.t_end, abs=case.step)
    # the trajectory must actually move, or the comparison would prove little
    assert np.max(np.abs(reference - reference[0])) > 0.1
    print(f"{case.label}, FMI {version}: max abs state error {error:.3g}")
    assert error <= 1e-6, f"max abs state error {error:.3g} over {times[-1]} s"


def _model_class(version: int):
    return FMU2Model if version == 2 else FMU3Model


def _set_states(fmu, x) -> None:
    fmu.setContinuousStates((ctypes.c_double * 4)(*[float(v) for v in x]), 4)


def _derivatives(fmu, version: int) -> np.ndarray:
    buffer = (ctypes.c_double * 4)()
    if version == 2:
        fmu.getDerivatives(buffer, 4)
    else:
        fmu.getContinuousStateDerivatives(buffer, 4)
    return np.array(buffer[:])


def test_model_exchange_derivatives_match_eq1(version, fmu_path, tmp_path):
    rng = np.random.default_rng(20250245 + version)
    for trial in range(5):
        params = dict(
            Mc=rng.uniform(0.5, 30),
            Mp=rng.uniform(0.1, 10),
            lg=rng.uniform(0.05, 2),
            Ir=rng.uniform(0.01, 1),
            eta_c=rng.uniform(0, 50),
            eta_p=rng.uniform(0, 1),
            g=rng.uniform(1, 20),
        )
        fmu, vrs = _open(fmu_path, version, _model_class(version), tmp_path / f"t{trial}")
        try:
            _initialise(fmu, version, vrs, params)
            fmu.enterContinuousTimeMode()
            for _ in range(20):
                x = np.concatenate([rng.uniform(-3, 3, 1), rng.uniform(-math.pi, math.pi, 1), rng.uniform(-5, 5, 2)])
                w = rng.uniform(-50, 50, 3)
                _set_states(fmu, x)
                _set_real(fmu, version, vrs, dict(zip(INPUT_NAMES, w.tolist(), strict=True)))
                derivatives = _derivatives(fmu, version)
                expected = reference_rhs(params, x, w)
                np.testing.assert_allclose(derivatives, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))
        finally:
            fmu.freeInstance()


def test_linearized_matches_matrix_exponential(version, fmu_path, tmp_path):
    params = dict(DEFAULTS, g=9.8)
    x0 = (0.1, 0.4, -0.2, 0.5)
    w = np.array([3.0, -1.0, 0.05])
    step = 0.01
    times, states = run_cosimulation(
        fmu_path,
        version,
        tmp_path,
        params=params,
        x0=x0,
        inputs_at=lambda t: tuple(w),
        step=step,
        t_end=5.0,
        booleans={"linearized": True},
        sample_every=10,
    )
    a, b = linear_system(params)
    # Augmented system [z; w]' = [[A, B], [0, 0]] [z; w]: exact for constant inputs.
    augmented = np.zeros((7, 7))
    augmented[:4, :4] = a
    augmented[:4, 4:] = b
    start = np.concatenate([x0, w])
    exact = np.array([(scipy.linalg.expm(augmented * t) @ start)[:4] for t in times])
    error = np.max(np.abs(states - exact))
    print(f"linearized, FMI {version}: max abs error against expm {error:.3g}")
    assert np.max(np.abs(exact - exact[0])) > 0.1
    assert error <= 1e-8, f"max abs error {error:.3g} against expm"


def test_linearized_derivatives_reproduce_printed_a_b(version, fmu_path, tmp_path):
    """Columns of A and B from ME derivatives at unit states/inputs vs the numbers in plant.md."""
    printed_a = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 1.0727, -2.2510, 0.0002], [0, -29.195, 6.0445, -0.0055]])
    printed_b = np.array([0, 0, 0.0502, -0.1348])
    fmu, vrs = _open(fmu_path, version, _model_class(version), tmp_path)
    try:
        _initialise(fmu, version, vrs, {"g": 9.8}, {"linearized": True})
        fmu.enterContinuousTimeMode()
        columns = []
        for i in range(4):
            _set_states(fmu, np.eye(4)[i])
            columns.append(_derivatives(fmu, version))
        _set_states(fmu, np.zeros(4))
        _set_real(fmu, version, vrs, {"u": 1.0})
        b_column = _derivatives(fmu, version)
    finally:
        fmu.freeInstance()
    a_matrix = np.array(columns).T
    np.testing.assert_allclose(a_matrix, printed_a, atol=6e-4, rtol=5e-4)
    np.testing.assert_allclose(b_column, printed_b, atol=6e-5)


def test_restored_fmu_state_continues_on_the_reference_trajectory(version, fmu_path, tmp_path):
    """Save at t = 1 s, run on to 3 s, restore, run to 2 s: the state is eq. (1)'s at 2 s."""
    case = Case("state restore", dict(DEFAULTS), (0.0, 0.6, 0.0, 0.0), ((0.0, (1.0, 0.0, 0.0)),), step=0.05)
    fmu, vrs = _open(fmu_path, version, _slave_class(version), tmp_path)
    get = (
        (lambda names: fmu.getReal([vrs[n] for n in names]))
        if version == 2
        else (lambda names: fmu.getFloat64([vrs[n] for n in names]))
    )
    try:
        _initialise(fmu, version, vrs, dict(zip(INITIAL_NAMES, case.x0, strict=True)))
        _set_real(fmu, version, vrs, {"u": 1.0})
        for k in range(20):
            fmu.doStep(currentCommunicationPoint=k * 0.05, communicationStepSize=0.05)
        saved = fmu.getFMUstate() if version == 2 else fmu.getFMUState()
        for k in range(20, 60):
            fmu.doStep(currentCommunicationPoint=k * 0.05, communicationStepSize=0.05)
        if version == 3:  # FMI 2.0 declares no time variable
            assert get(["time"])[0] == pytest.approx(3.0, abs=1e-12)
        if version == 2:
            fmu.setFMUstate(saved)
            fmu.freeFMUstate(saved)
        else:
            fmu.setFMUState(saved)
            fmu.freeFMUState(saved)
        if version == 3:
            assert get(["time"])[0] == pytest.approx(1.0, abs=1e-12)
        for k in range(20, 40):
            fmu.doStep(currentCommunicationPoint=k * 0.05, communicationStepSize=0.05)
        state_at_2 = np.array(get(STATE_NAMES))
    finally:
        fmu.freeInstance()
    reference = reference_trajectory(case, np.array([0.0, 2.0]))[1]
    assert np.max(np.abs(state_at_2 - reference)) <= 1e-6


def test_do_step_reports_the_step_end_as_last_successful_time(version, fmu_path, tmp_path):
    """After a successful step from t over h the FMU reports lastSuccessfulTime = t + h
    (FMI 3: fmi3DoStep's output, with eventHandlingNeeded, terminateSimulation and
    earlyReturn false; FMI 2: fmi2GetRealStatus(fmi2LastSuccessfulTime))."""
    from fmpy.fmi2 import fmi2LastSuccessfulTime

    fmu, vrs = _open(fmu_path, version, _slave_class(version), tmp_path)
    try:
        _initialise(fmu, version, vrs, dict(zip(INITIAL_NAMES, (0.1, 0.4, 0.0, -0.2), strict=True)))
        _set_real(fmu, version, vrs, {"u": 2.0})
        t = 0.0
        for step in (0.1, 1e-3, 0.0173, 2.5, 1e-6):
            if version == 3:
                event, terminate, early, last_time = fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
                assert (event, terminate, early) == (False, False, False), (t, step)
            else:
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
                last_time = fmu.getRealStatus(fmi2LastSuccessfulTime)
            assert last_time == t + step, (t, step, last_time)
            if version == 3:  # FMI 2.0 declares no time variable
                assert _get_real(fmu, version, vrs, ["time"])[0] == t + step
            t += step
    finally:
        fmu.freeInstance()
