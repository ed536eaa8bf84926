"""FmuPlant and FMU statuses: Warning counted and kept, Discard with terminate raised as
PlantTerminated, and after Fatal no further FMI call (tests/fixtures/status_plant, built from C:
the session fixture ``status_fmu`` of tests/fixtures/status_fmus.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from status_fmus import H, mode_plant

from cosim.errors import PlantTerminated, SimulationError
from cosim.fmi import FmuPlant


def _run(plant: FmuPlant, n: int, u: float = 1.0) -> list[np.ndarray]:
    plant.initialize(0.0)
    rows = [plant.outputs()]
    for k in range(n):
        plant.set_inputs([u, 0.0, 0.0])
        plant.do_step(k * H, H)
        rows.append(plant.outputs())
    return rows


def test_normal_mode_is_the_explicit_euler_double_integrator(status_fmu):
    with mode_plant(status_fmu, 0) as plant:
        rows = _run(plant, 10)
        assert plant.warning_count == 0 and plant.warnings == ()
    # x_{k+1} = x_k + h v_k, v_{k+1} = v_k + h u: x_10 = h^2 * (0 + 1 + ... + 9)
    assert rows[-1][0] == pytest.approx(H * H * 45, rel=1e-12)
    assert rows[-1][2] == pytest.approx(10 * H, rel=1e-12)


def test_warnings_are_counted_and_kept_with_time_and_log_line(status_fmu):
    with mode_plant(status_fmu, 1) as plant:
        rows = _run(plant, 5)  # steps from t = 0.02, 0.03, 0.04 warn
        warnings = plant.warnings
        # one warning per step: the call's Warning status, explained by the line it logged
        assert plant.warning_count == len(warnings) == 3
    assert len(rows) == 6 and np.isfinite(rows).all()  # a warning does not stop the run
    assert [w.source for w in warnings] == ["doStep"] * 3
    assert [w.time for w in warnings] == pytest.approx([0.02, 0.03, 0.04])
    assert "returned Warning" in warnings[0].message
    assert "[Warning] logStatusWarning: step from t = 0.02 is inaccurate" in warnings[0].message
    assert warnings[0].to_dict()["time"] == pytest.approx(0.02)


def test_discard_with_terminate_is_plant_terminated_at_the_last_successful_time(status_fmu):
    with mode_plant(status_fmu, 2) as plant:
        with pytest.raises(PlantTerminated) as caught:
            _run(plant, 10)
        assert plant.time == pytest.approx(0.03)  # the last communication point with outputs
    exc = caught.value
    assert isinstance(exc, SimulationError)  # code that does not know it still sees an incomplete run
    assert exc.time == pytest.approx(0.03) and exc.last_output_time == pytest.approx(0.03)
    message = str(exc)
    assert "terminated the simulation at t = 0.03 s" in message
    assert "end stop reached" in message  # the FMU's log line


def test_after_fatal_no_further_fmi_call(status_fmu, tmp_path, monkeypatch):
    trace = tmp_path / "trace.txt"
    monkeypatch.setenv("STATUS_PLANT_TRACE", str(trace))
    plant = mode_plant(status_fmu, 3)
    with pytest.raises(SimulationError, match="returned Fatal") as caught:
        _run(plant, 10)
    assert not isinstance(caught.value, PlantTerminated)
    assert "memory corrupted" in str(caught.value)
    with pytest.raises(SimulationError, match="not stepped again"):
        plant.do_step(0.04, H)
    plant.close()
    calls = trace.read_text().split()
    assert "fmi2DoStep->Fatal" in calls
    assert calls[-1] == "fmi2DoStep->Fatal", calls[calls.index("fmi2DoStep->Fatal") :]  # not even terminate/free


def test_normal_run_ends_with_terminate_and_free(status_fmu, tmp_path, monkeypatch):
    """The healthy path, for comparison with the Fatal one: terminate, then free."""
    trace = tmp_path / "trace.txt"
    monkeypatch.setenv("STATUS_PLANT_TRACE", str(trace))
    with mode_plant(status_fmu, 0) as plant:
        _run(plant, 2)
    assert trace.read_text().split()[-2:] == ["fmi2Terminate", "fmi2FreeInstance"]


def test_master_ends_a_terminated_run_as_terminated_with_the_rows_kept(status_fmu):
    from mock_loop import FeedbackController
    from vendor_plant.reference import A_PAPER, B_PAPER

    from cosim.loop.blocks import PAPER_REFERENCE_TERMS, ReferenceModel, SinusoidSum
    from cosim.loop.master import Master
    from cosim.loop.observers import Recorder

    recorder = Recorder()
    with mode_plant(status_fmu, 2) as plant:
        master = Master(
            plant,
            FeedbackController(),
            ReferenceModel(A_PAPER, B_PAPER, SinusoidSum(terms=PAPER_REFERENCE_TERMS)),
            t0=0.0,
            h=H,
            n_steps=10,
        )
        with pytest.raises(PlantTerminated):
            master.run([recorder])
    outcome = recorder.outcome
    assert outcome.status == "terminated" and outcome.error_type == "PlantTerminated"
    assert outcome.failure_time == pytest.approx(0.03)
    assert recorder.n_rows == 4  # t = 0, 0.01, 0.02, 0.03: the rows up to the last successful time
