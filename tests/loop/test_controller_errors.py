"""A controller passed through the API that raises or returns the wrong shape: a
ControllerError naming the controller, the call, the step k and the time, rows kept."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fmpy.util import read_csv
from mock_loop import FeedbackController, LinearMockPlant

import cosim
from cosim.errors import ControllerError, SimulationError
from cosim.run.scenario_run import RunOptions

H = 0.001
RAW = {
    "scenario": {"name": "controller-errors"},
    "simulation": {"start": 0.0, "stop": 0.02, "step": H},
    "plant": {"initial_state": {"d": 0.12, "theta": 0.34, "d_dot": 0.23, "theta_dot": 0.19}},
    "controller": {"method": "lqr"},  # only recorded: the tests pass their own controller object
    "output": {"figures": False, "report": False},
}


class Flaky(FeedbackController):
    """The feedback controller, misbehaving from call ``at`` on in the way ``how`` says."""

    name = "flaky-pd"

    def __init__(self, how: str, at: int = 3):
        super().__init__()
        self.how, self.at = how, at

    def reset(self, e0, t0=0.0):
        if self.how == "reset":
            raise RuntimeError("gains not designed")
        super().reset(e0, t0)

    def step(self, t, e, r=0.0):
        u = super().step(t, e, r)
        if len(self.calls) - 1 < self.at:
            return u
        if self.how == "raise":
            return 1 // 0
        if self.how == "vector":
            return np.array([u, -u])
        if self.how == "none":
            return None
        return u

    def signals(self):
        values = super().signals()
        if self.how == "signals" and len(self.calls) - 1 >= self.at:
            return values[:1]
        return values


#: The hardware chain (issue 13) calls the controller on its own path: the same errors there.
HARDWARE = {"actuator": {"u_max": 50.0, "computation_delay": 1}, "sensors": {"resolution": {"theta": 1e-3}}}


def _run(tmp_path, controller, hardware=None):
    plant = LinearMockPlant([0.12, 0.34, 0.23, 0.19], h=H)
    raw = RAW if hardware is None else {**RAW, "hardware": hardware}
    with pytest.raises(ControllerError) as caught:
        cosim.run_scenario(
            raw,
            tmp_path,
            progress=False,
            controller=controller,
            options=RunOptions(plant_factory=lambda scenario: plant),
        )
    return caught.value


@pytest.mark.parametrize(
    "how, expected",
    [
        ("raise", "raised ZeroDivisionError: integer division or modulo by zero"),
        ("vector", "returned array(["),
        ("none", "returned None of type NoneType; expected one number u (N): a float or a size-1 array"),
        ("signals", "returned [4.0] of type list; expected 2 values, one per signal_names ['s', 'gain_norm']"),
    ],
)
@pytest.mark.parametrize("hardware", [None, HARDWARE], ids=["ideal", "hardware"])
def test_misbehaving_controller_is_named_with_step_and_time_and_the_rows_are_kept(tmp_path, how, expected, hardware):
    error = _run(tmp_path, Flaky(how, at=3), hardware)
    message = str(error)
    call = "signals" if how == "signals" else "step"
    assert message.startswith(
        f"controller test_controller_errors.Flaky (name 'flaky-pd'): {call}() at step k = 3, t = 0.003 s "
    ), message
    assert expected in message
    if how == "vector":
        assert "(shape (2,))" in message and "expected one number u (N)" in message
    assert isinstance(error, SimulationError) and error.exit_code == 3  # failed midway
    assert (error.call, error.k, error.time) == (call, 3, 0.003)
    if how == "raise":
        assert isinstance(error.__cause__, ZeroDivisionError)
    traj = read_csv(tmp_path / "timeseries.csv")  # rows 0 .. 2 were complete
    assert len(traj) == 3 and list(traj["time"]) == [0.0, 0.001, 0.002]
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["status"] == "failed" and meta["rows"] == 3
    assert meta["failure"]["error_type"] == "ControllerError" and "flaky-pd" in meta["failure"]["reason"]


def test_a_controller_failing_in_reset_is_named_too(tmp_path):
    error = _run(tmp_path, Flaky("reset"))
    assert str(error).startswith(
        "controller test_controller_errors.Flaky (name 'flaky-pd'): reset() at step k = 0, "
        "t = 0.0 s raised RuntimeError: gains not designed"
    )
