"""The compiled loop reports an FMU's statuses exactly as the Python loop does.

On the status test FMU (tests/status_plant, see test_fmi_status.py): Warnings counted
with the same times, sources and messages; a Discard with fmi2Terminated ends the run
as "terminated" (PlantTerminated) at the same time with the same rows; after Fatal
no further FMI call, in both loops.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_fmi_status import H, status_fmu  # noqa: F401 - the session fixture
from vendor_plant.reference import A_PAPER, B_PAPER

from controller import make_controller
from cosim.errors import PlantTerminated, SimulationError
from cosim.fmi import FmuPlant, PlantMapping
from cosim.loop.blocks import PAPER_REFERENCE_TERMS, ReferenceModel, SinusoidSum
from cosim.loop.master import Master
from cosim.loop.observers import Recorder


def _run(fmu, mode: int, loop: str, n_steps: int = 10):
    default = PlantMapping.default()
    controller = make_controller("proposed", A=A_PAPER, B=B_PAPER, h=H, options={"H": "paper"})
    recorder = Recorder()
    plant = FmuPlant(fmu, PlantMapping(default.inputs, default.outputs, {"mode": mode}))
    master = Master(
        plant,
        controller,
        ReferenceModel(A_PAPER, B_PAPER, SinusoidSum(terms=PAPER_REFERENCE_TERMS)),
        t0=0.0,
        h=H,
        n_steps=n_steps,
        loop=loop,
    )
    error = None
    try:
        master.run([recorder])
    except SimulationError as exc:
        error = exc
    seen = dict(
        used=master.loop_used,
        rows=recorder.result(),
        outcome=recorder.outcome,
        error=error,
        time=plant.time,
        outputs=plant.outputs(),
        warnings=plant.warnings,
        warning_count=plant.warning_count,
    )
    return plant, seen


def _assert_alike(py, c):
    assert (py["used"], c["used"]) == ("python", "compiled")
    assert c["outcome"] == py["outcome"]
    assert type(c["error"]) is type(py["error"]) and str(c["error"]) == str(py["error"])
    assert c["time"] == py["time"]
    np.testing.assert_array_equal(c["outputs"], py["outputs"])
    assert c["warnings"] == py["warnings"] and c["warning_count"] == py["warning_count"]
    assert c["rows"].dtype == py["rows"].dtype and len(c["rows"]) == len(py["rows"])
    for name in py["rows"].dtype.names:
        np.testing.assert_allclose(c["rows"][name], py["rows"][name], rtol=0.0, atol=1e-12, err_msg=name)


def test_warnings_counted_alike(status_fmu):  # noqa: F811
    plant_py, py = _run(status_fmu, 1, "python")
    plant_c, c = _run(status_fmu, 1, "compiled")
    plant_py.close(), plant_c.close()
    _assert_alike(py, c)
    assert c["outcome"].status == "completed" and len(c["rows"]) == 11
    # the steps from t = 0.02 .. 0.09 warn: a log line and a status each, stamped with the step's start
    # the steps from t = 0.02 .. 0.09 warn: a log line and a Warning status each, counted
    # once (the status's entry quotes the log line), stamped with the step's start
    assert c["warning_count"] == 8
    assert [w.time for w in c["warnings"]] == pytest.approx([0.01 * k for k in range(2, 10)])
    assert all(w.source == "doStep" and "step from t =" in w.message for w in c["warnings"])


def test_discard_with_terminate_is_plant_terminated_alike(status_fmu):  # noqa: F811
    plant_py, py = _run(status_fmu, 2, "python")
    plant_c, c = _run(status_fmu, 2, "compiled")
    plant_py.close(), plant_c.close()
    _assert_alike(py, c)
    assert isinstance(c["error"], PlantTerminated) and c["error"].time == pytest.approx(0.03)
    assert c["outcome"].status == "terminated" and c["outcome"].failure_time == pytest.approx(0.03)
    assert len(c["rows"]) == 4


def test_after_fatal_no_further_call_alike(status_fmu, tmp_path, monkeypatch):  # noqa: F811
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
    _assert_alike(py, c)
    assert "returned Fatal" in str(c["error"]) and c["outcome"].status == "failed"
    assert c["calls"] == py["calls"] and c["calls"][-1] == "fmi2DoStep->Fatal"
