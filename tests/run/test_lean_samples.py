"""A lean run (a sweep sample): what it keeps, writes and skips, and that its numbers do not change.

References: a lean run's metrics equal those of the same scenario run in full (every
column recorded, every file written); JSON text parses back to what ``json.dumps``
gives; the recorder's kept columns equal the full recorder's.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from cosim.loop.events import RunInfo
from cosim.loop.observers import Recorder
from cosim.metrics import METRIC_COLUMNS, METRIC_NAMES
from cosim.results.writes import _json_safe, json_text
from cosim.run.scenario_run import RunOptions, run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def _info(columns, n_rows):
    return RunInfo(columns=tuple(columns), t0=0.0, h=0.1, n_steps=n_rows - 1)


def test_recorder_keeps_the_columns_asked_for_from_rows_and_blocks():
    columns = ("time", "a", "e_d", "b", "e_theta", "u")
    rows = np.arange(60.0).reshape(10, 6)
    full, kept = Recorder(), Recorder(columns=("time", "e_theta", "u"))
    for recorder in (full, kept):
        recorder.on_start(_info(columns, 10))
        for k in range(4):
            recorder.on_step(k, tuple(rows[k]))  # the Python loop's rows
        recorder.on_rows(4, rows[4:])  # the compiled loop's blocks
    assert kept.columns == ("time", "e_theta", "u") and kept.run_columns == columns
    result = kept.result()
    for name in kept.columns:
        assert np.array_equal(result[name], full.result()[name])
    one = Recorder(columns=("u",))
    one.on_start(_info(columns, 10))
    one.on_step(0, tuple(rows[0]))
    one.on_rows(1, rows[1:])
    assert np.array_equal(one.result()["u"], rows[:, 5])
    with pytest.raises(ValueError, match="no column nope"):
        Recorder(columns=("time", "nope")).on_start(_info(columns, 10))


def test_recorder_result_is_a_read_only_view_that_a_new_run_leaves_alone():
    recorder = Recorder()
    recorder.on_start(_info(("time", "x"), 3))
    recorder.on_rows(0, np.array([[0.0, 1.0], [0.1, 2.0]]))
    first = recorder.result()
    assert len(first) == 2 and first["x"].tolist() == [1.0, 2.0]
    with pytest.raises(ValueError, match="read-only"):
        first["x"][0] = 5.0
    recorder.on_start(_info(("time", "x"), 3))
    recorder.on_rows(0, np.array([[0.0, 9.0]]))
    assert first["x"].tolist() == [1.0, 2.0] and recorder.result()["x"].tolist() == [9.0]


def test_json_text_is_json_dumps_with_plain_lists_on_one_line():
    data = {
        "status": "completed",
        "nan": math.nan,
        "inf": -math.inf,
        "matrix": np.eye(2),
        "vector": np.array([1.5, 2.0]),
        "scalars": [np.float64(0.25), np.int64(3), True, None, "é"],
        "path": Path("/a/b"),
        "nested": [{"k": 1e-05}, [], {}],
        "tuple": (1, 2),
        "gaps": [1.0, math.nan],
        "limits": {"low": -math.inf, "high": 2.0},
        7: "key made a string",
    }
    text = json_text(data)
    assert json.loads(text) == json.loads(json.dumps(_json_safe(data), indent=2))
    assert '"vector": [1.5, 2.0]' in text and '"matrix": [\n    [1.0, 0.0],\n    [0.0, 1.0]\n  ]' in text
    assert '"gaps": [1.0, null]' in text and '"limits": {"low": null, "high": 2.0}' in text
    assert "NaN" not in text and "Infinity" not in text and text.endswith("}\n")
    with pytest.raises(TypeError):
        json_text({"not JSON": object()})


def test_scenario_tables_are_made_once_and_handed_out_as_copies():
    scenario = load_scenario(ROOT / "scenarios" / "paper-s1.toml")
    first = scenario.to_dict()
    first["plant"]["parameters"]["Mc"] = -1.0
    first["reference"]["terms"].clear()
    second = scenario.to_dict()
    # equal to a fresh load's: the first copy's changes did not reach the scenario's own tables
    assert second == load_scenario(ROOT / "scenarios" / "paper-s1.toml").to_dict()
    assert second["plant"]["parameters"]["Mc"] > 0
    assert second["reference"]["terms"]


def test_a_lean_run_has_the_full_runs_metrics_and_writes_only_what_a_sample_ships(tmp_path):
    overrides = ["simulation.stop=3.0", "output.figures=false", "output.report=false"]
    scenario = load_scenario(ROOT / "scenarios" / "robustness-s1.toml", overrides)
    full = run_scenario(scenario, tmp_path / "full", progress=False)
    lean = run_scenario(
        scenario, tmp_path / "lean", progress=False, options=RunOptions(timeseries=False, scenario_file=False)
    )
    assert lean.result.dtype.names == METRIC_COLUMNS and len(full.result.dtype.names) > 20
    for name in METRIC_COLUMNS:
        assert np.array_equal(lean.result[name], full.result[name])
    for name in METRIC_NAMES:
        assert lean.summary[name] == full.summary[name], name
    assert sorted(os.listdir(tmp_path / "lean")) == ["metadata.json", "summary.json"]
    assert (tmp_path / "full" / "scenario.toml").is_file()
    metadata = json.loads((tmp_path / "lean" / "metadata.json").read_text())
    assert metadata["column_order"] == list(full.result.dtype.names)  # the run's columns, recorded or not


def test_metrics_without_temporaries_equal_the_direct_formulas():
    from cosim.metrics import compute_metrics

    rng = np.random.default_rng(7)
    n = 2001
    rows = {
        "time": np.arange(n) * 1e-2,
        "e_d": rng.normal(size=n) * 0.01,
        "e_theta": rng.normal(size=n) * 0.01,
        "u": rng.normal(size=n) * 5,
    }
    metrics = compute_metrics(rows)
    u, h = rows["u"][:-1], np.diff(rows["time"])  # the final row's input is never applied
    assert metrics["u_effort"] == pytest.approx(np.sum(u * u * h), rel=1e-12)
    assert metrics["chattering"] == pytest.approx(np.mean(np.abs(np.diff(u)) / h[:-1]), rel=1e-12)
    assert metrics["u_max"] == np.max(np.abs(u)) and metrics["max_overshoot_e_theta"] == np.max(np.abs(rows["e_theta"]))
    assert metrics["rmse_e_d"] == pytest.approx(np.sqrt(np.mean(rows["e_d"] ** 2)), rel=1e-12)
    rows["e_theta"][5] = math.nan
    assert math.isnan(compute_metrics(rows)["max_overshoot_e_theta"])  # as np.max(np.abs(...))


_FIRST_SAMPLE_AFTER_WARM_UP = """
import json, sys
from cosim.scenario import load_scenario
from cosim.sweep.engine import sample_job, warm_up_job


class Observer:  # the runner's progress observer, as far as a sample uses it
    def on_start(self, info): pass
    def on_step(self, k, row): pass
    def on_rows(self, k0, block): pass
    def on_finish(self, outcome): pass


class Context:  # the runner's job context, as far as a sample uses it
    def stage(self, name): pass
    def observer(self): return Observer()


scenario = load_scenario(sys.argv[1], ["simulation.stop=0.5"]).to_dict()
warm_up_job(None, Context())
before = set(sys.modules)
result = sample_job({"scenario": scenario, "out_dir": sys.argv[2], "timeseries": False}, Context())
print(json.dumps({"status": result["status"], "imported": sorted(set(sys.modules) - before)}))
"""


def test_a_new_childs_warm_up_leaves_its_first_sample_nothing_to_import(tmp_path):
    """The warm-up job is untimed and the sample is timed by ``--timeout``: a first sample that
    still imports (the FMU's checks, the compiled loop, lxml: 0.1 s) is timed for them."""
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    scenario = str(ROOT / "scenarios" / "robustness-s1.toml")
    done = subprocess.run(
        [sys.executable, "-c", _FIRST_SAMPLE_AFTER_WARM_UP, scenario, str(tmp_path / "run")],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    assert answer == {"status": "completed", "imported": []}
