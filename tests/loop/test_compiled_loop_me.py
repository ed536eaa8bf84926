"""The compiled ME loop hands back to the Python integrator exactly where it would act.

On the ME status test FMU, FMI 2 and FMI 3 (tests/fixtures/me_status_plant: a double
integrator that returns chosen statuses from its derivative and completed-step
functions, and has time events and a step event), the compiled loop and the Python loop (the reference) must make
the very same FMU calls with the very same arguments (the FMU traces each call with
its values to 17 digits), record the same rows, count the same warnings with the same
times, sources and messages, and end with the same error or termination at the same
time. After Fatal nothing more is called, in both loops.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from loop_comparison import assert_alike, run_loop
from status_fmus import mode_plant

from cosim.errors import PlantTerminated

H = 0.01
N_STEPS = 10
MASS = 20.0  # kg, the test FMU's cart


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def me_status_fmu(request, me_status_fmus) -> Path:
    return me_status_fmus[request.param]


def _run(fmu: Path, mode: int, loop: str, trace: Path, monkeypatch) -> dict:
    monkeypatch.setenv("STATUS_PLANT_TRACE", str(trace))
    with mode_plant(fmu, mode) as plant:
        assert plant.interface_used == "me"
        seen = run_loop(plant, loop, h=H, n_steps=N_STEPS)
    seen["calls"] = trace.read_text().splitlines()
    return seen


def _both(fmu, mode, tmp_path, monkeypatch):
    py = _run(fmu, mode, "python", tmp_path / f"python-{mode}.txt", monkeypatch)
    c = _run(fmu, mode, "compiled", tmp_path / f"compiled-{mode}.txt", monkeypatch)
    assert c["calls"] == py["calls"]  # the same FMU calls, the same arguments, in the same order
    assert_alike(py, c)
    return c


def _count(calls, prefix):
    return sum(line.startswith(prefix) for line in calls)


def test_normal_mode_is_the_double_integrator(me_status_fmu, tmp_path, monkeypatch):
    c = _both(me_status_fmu, 0, tmp_path, monkeypatch)
    assert c["outcome"].status == "completed" and len(c["rows"]) == N_STEPS + 1
    # d'' = u / m with u held over each step: d and d_dot are exact (DOPRI5 integrates
    # a quadratic exactly), so each row follows from the last one and the u applied
    rows = c["rows"]
    d, v, a = rows["d"], rows["d_dot"], rows["u_tilde"] / MASS
    np.testing.assert_allclose(v[1:], v[:-1] + H * a[:-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d[1:], d[:-1] + H * v[:-1] + 0.5 * H * H * a[:-1], rtol=0, atol=1e-12)
    assert np.ptp(rows["u_tilde"]) > 0.1  # the controller acts


def _integrator_warnings(seen):
    # the FMU's log lines of status Warning are counted too (stamped with the plant
    # time, the step's start), next to the integrator's (stamped with the call's time)
    assert {w.source for w in seen["warnings"]} == {"integrator", "log"}
    return [w for w in seen["warnings"] if w.source == "integrator"]


def test_derivative_warnings_counted_alike(me_status_fmu, tmp_path, monkeypatch):
    c = _both(me_status_fmu, 1, tmp_path, monkeypatch)
    assert c["outcome"].status == "completed"
    warned = _integrator_warnings(c)
    assert len(warned) > 2 and all("evaluating the derivatives at t = " in w.message for w in warned)
    assert all(0.02 - 1e-12 <= w.time <= 0.03 + 1e-12 for w in warned)
    assert sum(line.startswith("GetDerivatives") and line.endswith("->1") for line in c["calls"]) == len(warned)


def test_completed_step_warnings_counted_alike(me_status_fmu, tmp_path, monkeypatch):
    c = _both(me_status_fmu, 5, tmp_path, monkeypatch)
    assert c["outcome"].status == "completed"
    warned = _integrator_warnings(c)
    assert [w.time for w in warned] == pytest.approx([0.02, 0.03])
    assert all("completedIntegratorStep at t = " in w.message for w in warned)


def test_terminate_from_completed_step_alike(me_status_fmu, tmp_path, monkeypatch):
    c = _both(me_status_fmu, 2, tmp_path, monkeypatch)
    assert isinstance(c["error"], PlantTerminated) and c["error"].time == pytest.approx(0.04)
    assert c["outcome"].status == "terminated" and len(c["rows"]) == 4


@pytest.mark.parametrize(("mode", "label"), [(3, "Error"), (6, "Fatal")])
def test_derivative_error_fails_alike(me_status_fmu, tmp_path, monkeypatch, mode, label):
    c = _both(me_status_fmu, mode, tmp_path, monkeypatch)
    assert f"returned {label}" in str(c["error"]) and c["outcome"].status == "failed"
    assert c["outcome"].stage == "simulation" and len(c["rows"]) == 4
    if mode == 6:  # after Fatal no FMI call at all, not even terminate or free
        assert c["calls"][-1].startswith("GetDerivatives") and c["calls"][-1].endswith("->4")


def test_time_and_step_events_alike(me_status_fmu, tmp_path, monkeypatch):
    c = _both(me_status_fmu, 4, tmp_path, monkeypatch)
    assert c["outcome"].status == "completed" and len(c["rows"]) == N_STEPS + 1
    events = [line.split() for line in c["calls"] if line.startswith("UpdateDiscreteStates")]
    times = [float(e[1]) for e in events]
    # at initialisation, the two time events (exactly at their times), the step event
    assert times[0] == 0.0 and 0.0255 in times and 0.0655 in times
    assert any(0.045 <= t <= 0.05 for t in times) and len(times) == 4
    assert _count(c["calls"], "EnterEventMode") == 3
    # the time event at 0.0255 reversed d_dot: the row at 0.03 is not d_dot(0.02) + h u
    rows = c["rows"]
    assert abs(rows["d_dot"][3] - (rows["d_dot"][2] + H * rows["u_tilde"][2] / MASS)) > 1e-6
