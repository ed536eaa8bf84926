"""The Python API after pip install: shipped names and Python values in load_scenario, and
cosim.run, which runs in memory (a DataFrame, the summary and the metadata) and writes a
folder only when one is given."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from faults.fixtures import analytic_states

import cosim
from cosim.errors import ScenarioError, SimulationError
from cosim.package_data import shipped_scenario
from cosim.scenario import load_scenario

X0 = [0.1, 0.05, 0.0, 0.0]  # faulty-plant.toml's [plant.initial_state]: d, theta, d_dot, theta_dot
U = 0.25  # N, the constant open-loop input below


def test_a_shipped_name_and_python_values_load_as_the_file_and_the_texts_do():
    by_name = load_scenario("paper-s1", overrides={"simulation.stop": 10.0, "output.formats": ("png", "svg")})
    by_text = load_scenario(shipped_scenario("paper-s1"), ["simulation.stop=10.0", 'output.formats=["png", "svg"]'])
    assert by_name.to_dict() == by_text.to_dict()
    assert by_name.simulation.stop == 10.0 and by_name.output.formats == ("png", "svg")
    # what metadata.json records is the --set form, which reproduces the scenario on the command line
    assert by_name.info.overrides == ("simulation.stop=10.0", 'output.formats=["png", "svg"]')
    # numpy's scalars and arrays are plain values too
    assert load_scenario("paper-s1", {"simulation.stop": np.float64(4)}).simulation.stop == 4.0


def test_switching_the_method_with_a_mapping_drops_the_old_methods_options_and_records_it():
    # the issue's call, as written: paper-s1's [controller] has H = "lmi", which lqr does not take
    scenario = load_scenario("paper-s1", overrides={"simulation.stop": 10.0, "controller.method": "lqr"})
    assert scenario.controller.to_dict() == {"method": "lqr"}
    assert scenario.info.unset == ("controller.H",)
    assert scenario.info.overrides == ("simulation.stop=10.0", 'controller.method="lqr"')
    # the recorded --unset/--set give the same scenario from the texts
    again = load_scenario("paper-s1", scenario.info.overrides, unset=scenario.info.unset)
    assert again.to_dict() == scenario.to_dict()
    # an option the mapping sets is kept; the texts' form still refuses the switch (the CLI's rule)
    kept = load_scenario("paper-s1", {"controller.method": "lqr", "controller.R": 0.5})
    assert kept.controller.to_dict() == {"method": "lqr", "R": 0.5}
    with pytest.raises(ScenarioError, match=r"--unset controller\.H"):
        load_scenario("paper-s1", ["controller.method=lqr"])


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            {"simulation.stop": None},
            "overrides['simulation.stop'] = None: TOML has no null; to remove a key, pass unset=",
        ),
        ({"simulation.stop": object()}, "a value of type object has no TOML form"),
        ({"simulation..stop": 1.0}, "the key path has an empty part"),
        ("simulation.stop=1", "expected a mapping {key.path: value} or a list of key.path=value texts"),
    ],
)
def test_bad_overrides_name_the_key_and_what_was_expected(overrides, message):
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-s1", overrides)
    assert message in str(info.value)


def test_a_misspelt_shipped_name_is_refused_with_the_closest_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-s9")
    assert str(info.value) == "paper-s9: no such scenario file; did you mean paper-s2 or paper-s1?"
    with pytest.raises(ScenarioError) as info:
        load_scenario("nothing-like-it")
    assert str(info.value) == "nothing-like-it: no such scenario file"
    # a path is never a shipped name: no suggestion for a folder's file
    with pytest.raises(ScenarioError) as info:
        load_scenario("sub/paper-s9")
    assert str(info.value) == "sub/paper-s9: no such scenario file"


def _open_loop(faulty_scenario, faulty_fmu_path, **extra):
    path = faulty_scenario(faulty_fmu_path, stop=2.0, step=0.01)
    return load_scenario(path, {"controller": {"method": "open-loop", "u": U}, **extra})


def test_run_in_memory_gives_the_rows_summary_and_metadata_and_writes_nothing(
    faulty_scenario, faulty_fmu_path, tmp_path, monkeypatch
):
    """FaultyPlant under a constant u = 0.25 N from x0 (no disturbance): in closed form
    (tests/fixtures/faults: analytic_states) d = d0 + u t^2 / 2, theta = -u + (theta0 + u) cos t."""
    scenario = _open_loop(faulty_scenario, faulty_fmu_path)
    work = tmp_path / "cwd"
    work.mkdir()
    private_tmp = tmp_path / "tmp"
    private_tmp.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("TMPDIR", str(private_tmp))
    monkeypatch.setattr(tempfile, "tempdir", None)  # TMPDIR is read again
    made: list[str] = []
    real_mkdtemp = tempfile.mkdtemp

    def mkdtemp(*args, **kwargs):
        path = real_mkdtemp(*args, **kwargs)
        made.append(os.path.basename(path))
        return path

    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    record = cosim.run(scenario)

    assert record.status == "completed" and record.out_dir is None and record.files == ()
    rows = record.rows
    assert list(rows.columns[:1]) == ["time"] and len(rows) == 201
    np.testing.assert_allclose(rows["time"], np.arange(201) * 0.01, rtol=0, atol=1e-12)
    expected = analytic_states(rows["time"].to_numpy(), x0=X0, u=U)
    states = rows[["d", "theta", "d_dot", "theta_dot"]].to_numpy()
    np.testing.assert_allclose(states, expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(rows["u"], U)
    assert record.summary["status"] == "completed" and record.summary["rows"] == 201
    assert record.metadata["scenario"]["controller"] == {"method": "open-loop", "u": U}
    assert record.metadata["files"] == [] and "in memory" in record.metadata["notes"]["timeseries"]
    assert record.metadata["fmu"]["file_name"] == faulty_fmu_path.name
    # nothing on disk: no folder, no file; the one temporary folder left is the FMU's extraction
    # (kept for the process's next instance of that FMU: cosim.fmi.extraction, shared=True); the
    # mapping check's probe of this Co-Simulation-only FMU makes scratch folders and removes them
    assert list(work.iterdir()) == []
    left = [p.name for p in private_tmp.iterdir()]
    assert len(left) == 1 and left[0].startswith("cosim-fmu-") and left[0] in made


def test_run_with_a_folder_writes_it_and_gives_the_same_record(faulty_scenario, faulty_fmu_path, tmp_path):
    scenario = _open_loop(faulty_scenario, faulty_fmu_path)
    record = cosim.run(scenario, tmp_path / "out")
    assert record.out_dir == tmp_path / "out" and (tmp_path / "out" / "timeseries.csv").is_file()
    assert {p.name for p in record.files} >= {"timeseries.csv", "summary.json", "metadata.json", "scenario.toml"}
    expected = analytic_states(record.rows["time"].to_numpy(), x0=X0, u=U)
    np.testing.assert_allclose(record.rows[["d", "theta", "d_dot", "theta_dot"]], expected, rtol=0, atol=1e-9)


def test_cosim_run_is_the_same_call_after_the_package_cosim_run_is_imported(faulty_scenario, faulty_fmu_path):
    """Importing a module of the package cosim.run binds the name cosim.run to the package
    (in place of the function, when the package is imported first): it runs a scenario too."""
    import sys

    import cosim.run.isolated  # noqa: F401  (the package cosim.run, imported)

    package = sys.modules["cosim.run"]
    record = package(_open_loop(faulty_scenario, faulty_fmu_path, **{"simulation.stop": 0.1}))
    assert record.status == "completed" and len(record.rows) == 11


def test_a_failure_midway_raises_or_with_check_false_returns_what_was_recorded(faulty_fmu, faulty_scenario, tmp_path):
    """The faulty FMU in mode "error" returns fmi2Error from the doStep that reaches t = 1 s:
    rows t = 0 .. 0.99 s are recorded, healthy (the closed form)."""
    fmu = faulty_fmu("error", fault_time=1.0)
    scenario = load_scenario(faulty_scenario(fmu, stop=2.0, step=0.01), {"controller": {"method": "open-loop", "u": U}})
    with pytest.raises(SimulationError, match="doStep"):
        cosim.run(scenario)
    record = cosim.run(scenario, check=False)
    assert record.status == "failed" and record.metadata["failure"]["stage"] == "simulation"
    assert len(record.rows) == 100 and record.rows["time"].iloc[-1] == pytest.approx(0.99, abs=1e-12)
    expected = analytic_states(record.rows["time"].to_numpy(), x0=X0, u=U)
    np.testing.assert_allclose(record.rows[["d", "theta", "d_dot", "theta_dot"]], expected, rtol=0, atol=1e-9)
    assert not any(Path(tmp_path).glob("**/metadata.json"))


def test_bad_input_raises_whatever_check_says(faulty_scenario, faulty_fmu_path):
    scenario = _open_loop(faulty_scenario, faulty_fmu_path, **{"plant.parameters": {"no_such_variable": 1.0}})
    with pytest.raises(cosim.CosimError, match="no_such_variable"):
        cosim.run(scenario, check=False)
