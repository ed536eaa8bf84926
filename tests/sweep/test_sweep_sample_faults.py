"""A sweep sample on a worker (:func:`cosim.sweep.engine.run_sample_task`, its isolated child
included, no Dask) meets the faults ``cosim run`` meets, and records them as ``cosim run`` does.

Before: a crash in fmi2FreeInstance after a complete run was "completed" in ``cosim run`` but
"failed" in a sweep, and an FMU that wrote into the runner's descriptors raised out of the
task (JSONDecodeError): the sample became a lost worker.
"""

from __future__ import annotations

import hashlib
import json

import pytest

from cosim.scenario import load_scenario
from cosim.sweep import engine


@pytest.fixture
def sample(faulty_fmu, faulty_scenario):
    """``sample(mode, **fault)``: the record of one 2 s sample of the faulty FMU in ``mode``."""

    def run(mode: str, **fault) -> dict:
        fmu = faulty_fmu(mode, fault_time=1.0, **fault)
        data = fmu.read_bytes()
        scenario = load_scenario(faulty_scenario(fmu, stop=2.0, step=0.01)).to_dict()
        task = {
            "index": 0,
            "key": mode,
            "scenario": scenario,
            "fmu_sha256": hashlib.sha256(data).hexdigest(),
            "timeseries": "failed",
            "stall_timeout": 60.0,
        }
        return engine.run_sample_task(task, data)

    yield run
    engine.close_runners()


def test_a_crash_while_freeing_after_a_complete_sample_is_completed_as_in_cosim_run(sample):
    record = sample("crash_in_free")
    assert record["status"] == "completed" and record["failure"] is None
    metadata = json.loads(record["files"]["metadata.json"])
    assert metadata["status"] == "completed"
    closing = metadata["closing_failure"]
    assert closing["signal"] == "SIGSEGV" and closing["stage"] == "freeing"


def test_an_fmu_writing_into_the_runners_channel_is_a_failed_sample_saying_so(sample):
    record = sample("write_fds", slow_ms=20.0)
    assert record["status"] == "failed"
    failure = record["failure"]
    assert failure["kind"] == "corrupt" and failure["stage"] == "simulation"
    assert "the FMU's process corrupted the runner's channel" in failure["message"]
    assert json.loads(record["files"]["metadata.json"])["status"] == "failed"
    rows = record["files"]["timeseries.csv"].decode().splitlines()
    assert len(rows) - 2 >= 99  # the header, and the rows to t = 0.99 s at least


def test_a_process_the_fmu_left_is_ended_and_on_the_samples_record(sample):
    record = sample("fork_setsid")
    assert record["status"] == "completed"
    strays = json.loads(record["files"]["metadata.json"])["stray_processes"]
    assert strays["count"] == 1
