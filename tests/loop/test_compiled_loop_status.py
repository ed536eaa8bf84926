"""The compiled loop reports an FMU's statuses exactly as the Python loop does.

On the status test FMU (tests/fixtures/status_plant, see tests/fmi/test_fmi_status.py): Warnings counted
with the same times, sources and messages; a Discard with fmi2Terminated ends the run
as "terminated" (PlantTerminated) at the same time with the same rows; after Fatal
no further FMI call, in both loops.
"""

from __future__ import annotations

import pytest
from loop_comparison import assert_alike, run_loop
from status_fmus import H, mode_plant

from cosim.errors import PlantTerminated, SimulationError


def _run(fmu, mode: int, loop: str, n_steps: int = 10):
    plant = mode_plant(fmu, mode)
    return plant, run_loop(plant, loop, h=H, n_steps=n_steps)


def test_warnings_counted_alike(status_fmu):
    plant_py, py = _run(status_fmu, 1, "python")
    plant_c, c = _run(status_fmu, 1, "compiled")
    plant_py.close(), plant_c.close()
    assert_alike(py, c)
    assert c["outcome"].status == "completed" and len(c["rows"]) == 11
    # the steps from t = 0.02 .. 0.09 warn: a log line and a status each, stamped with the step's start
    # the steps from t = 0.02 .. 0.09 warn: a log line and a Warning status each, counted
    # once (the status's entry quotes the log line), stamped with the step's start
    assert c["warning_count"] == 8
    assert [w.time for w in c["warnings"]] == pytest.approx([0.01 * k for k in range(2, 10)])
    assert all(w.source == "doStep" and "step from t =" in w.message for w in c["warnings"])


def test_discard_with_terminate_is_plant_terminated_alike(status_fmu):
    plant_py, py = _run(status_fmu, 2, "python")
    plant_c, c = _run(status_fmu, 2, "compiled")
    plant_py.close(), plant_c.close()
    assert_alike(py, c)
    assert isinstance(c["error"], PlantTerminated) and c["error"].time == pytest.approx(0.03)
    assert c["outcome"].status == "terminated" and c["outcome"].failure_time == pytest.approx(0.03)
    assert len(c["rows"]) == 4


def test_after_fatal_no_further_call_alike(status_fmu, tmp_path, monkeypatch):
    traces = {}
    for loop in ("python", "compiled"):
        trace = tmp_path / f"{loop}.txt"
        monkeypatch.setenv("STATUS_PLANT_TRACE", str(trace))
        plant, traces[loop] = _run(status_fmu, 3, loop)
        with pytest.raises(SimulationError, match="not stepped again"):
            plant.do_step(0.04, H)
        plant.close()
        traces[loop]["calls"] = trace.read_text().split()
    py, c = traces["python"], traces["compiled"]
    assert_alike(py, c)
    assert "returned Fatal" in str(c["error"]) and c["outcome"].status == "failed"
    assert c["calls"] == py["calls"] and c["calls"][-1] == "fmi2DoStep->Fatal"
