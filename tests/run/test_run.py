"""run_scenario and `cosim run` with mock plants: files, failure handling, exit codes."""

import json

import numpy as np
import pandas as pd
import pytest
from fmpy.util import read_csv
from mock_loop import FeedbackController, LinearMockPlant

from cosim.cli.parser import main
from cosim.errors import ScenarioError, SimulationError
from cosim.results.folder import FIGURE_FILES
from cosim.run.scenario_run import RunOptions, run_scenario
from cosim.scenario import validate_scenario

RAW = {
    "scenario": {"name": "mock"},
    "simulation": {"start": 0.0, "stop": 0.3, "step": 0.001},
    "plant": {"initial_state": {"d": 0.12, "theta": 0.34, "d_dot": 0.23, "theta_dot": 0.19}},
    "design": {"parameters": {"g": 9.8}},
    "disturbance": {"type": "paper-random", "seed": 42},
    "actuator_fault": {"bias": 0.4, "error_gains": [0.2, 0.0, 0.0, 0.0]},
    "controller": {"method": "lqr"},  # the tests pass a mock controller factory
    "output": {"figures": False},
}


def _factories(fail_at_step=None, plants=None):
    def plant_factory(scenario):
        plant = LinearMockPlant([0.12, 0.34, 0.23, 0.19], h=scenario.simulation.step, fail_at_step=fail_at_step)
        if plants is not None:
            plants.append(plant)
        return plant

    return {
        "options": RunOptions(
            plant_factory=plant_factory, controller_factory=lambda scenario, A, B: FeedbackController()
        )
    }


def test_a_run_whose_span_divides_only_to_rounding_ends_at_stop(tmp_path):
    """stop = 0.7 s, step = 0.1 s: (stop - start) / step = 6.999999999999999 in float64, so
    7 steps, rows t_k = k * 0.1 for k = 0 .. 7, the last at 7 * 0.1 = 0.7000000000000001 s."""
    scenario = validate_scenario({**RAW, "simulation": {"start": 0.0, "stop": 0.7, "step": 0.1}})
    result = run_scenario(scenario, tmp_path, progress=False, **_factories())
    times = pd.read_csv(tmp_path / "timeseries.csv")["time"].to_numpy()
    assert times.tolist() == [k * 0.1 for k in range(8)] and times[-1] == pytest.approx(0.7, abs=1e-15)
    assert result.result["time"].tolist() == times.tolist()
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert (meta["status"], meta["rows"]) == ("completed", 8)


def test_completed_run_files_and_metrics_recomputed_from_csv(tmp_path):
    scenario = validate_scenario({**RAW, "output": {"figures": True}})
    plants = []
    result = run_scenario(scenario, tmp_path, progress=False, **_factories(plants=plants))
    assert plants[0].closed
    names = {p.name for p in result.files}
    # the mock controller has s but no weight estimates: fig. 4 is left out, not drawn empty
    drawn = {f for f in FIGURE_FILES if not f.startswith("fig4")}
    assert {"timeseries.csv", "metadata.json", "summary.json", "report.html", *drawn} <= names
    assert not (tmp_path / "fig4_weight_estimates.png").exists()
    df = pd.read_csv(tmp_path / "timeseries.csv")
    assert len(df) == 301 and df.columns[0] == "time"
    assert np.array_equal(df["time"].to_numpy(), np.array([k * 0.001 for k in range(301)]))
    summary = json.loads((tmp_path / "summary.json").read_text())
    # independent: straight from the CSV with numpy
    e_d, u = df["e_d"].to_numpy(), df["u"].to_numpy()
    assert summary["rmse_e_d"] == pytest.approx(np.sqrt(np.mean(e_d**2)), rel=1e-12)
    assert summary["u_effort"] == pytest.approx(np.sum(u[:-1] ** 2) * 0.001, rel=1e-9)
    assert summary["u_max"] == pytest.approx(np.max(np.abs(u[:-1])), rel=1e-15)
    assert summary["T_max"] == 50.0 and summary["status"] == "completed"
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["status"] == "completed" and meta["failure"] is None
    assert meta["seeds"] == {"disturbance": 42}
    assert validate_scenario(meta["scenario"]) == scenario  # metadata.json holds the resolved scenario
    assert set(meta["columns"]) == set(df.columns)
    assert meta["packages"]["numpy"] == np.__version__
    assert meta["wall_time_s"] > 0


def test_failing_run_keeps_rows_and_metadata_says_failed(tmp_path):
    scenario = validate_scenario(RAW)
    plants = []
    with pytest.raises(SimulationError, match="doStep failed"):
        run_scenario(scenario, tmp_path, progress=False, **_factories(fail_at_step=120, plants=plants))
    assert plants[0].closed
    traj = read_csv(tmp_path / "timeseries.csv")
    assert len(traj) == 121 and traj["time"][-1] == 0.12
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["status"] == "failed" and meta["rows"] == 121
    assert meta["failure"]["time"] == 0.12 and "doStep failed" in meta["failure"]["reason"]
    assert meta["failure"]["error_type"] == "SimulationError"
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"
    assert not list(tmp_path.glob(".*.tmp"))


def test_runs_share_nothing(tmp_path):
    scenario = validate_scenario(RAW)
    a = run_scenario(scenario, tmp_path / "a", progress=False, **_factories())
    b = run_scenario(scenario, tmp_path / "b", progress=False, **_factories())
    assert (tmp_path / "a" / "timeseries.csv").read_bytes() == (tmp_path / "b" / "timeseries.csv").read_bytes()
    assert np.array_equal(a.result["F_dist"], b.result["F_dist"]) and np.any(a.result["F_dist"] != 0)


def test_cli_bad_scenario_exit_code(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[simulation]\nstop = 1.0\nstep = -0.001\n[controller]\nmethod = 'lqr'\n")
    assert main(["run", str(path), "-o", str(tmp_path / "out")]) == ScenarioError.exit_code
    err = capsys.readouterr().err
    assert f"{path}: [simulation].step = -0.001: expected a number > 0" in err
    good = tmp_path / "good.toml"
    good.write_text("[simulation]\nstop = 1.0\nstep = 0.001\n[controller]\nmethod = 'lqr'\n")
    assert main(["run", str(good), "--set", "simulation.stop=nan", "-o", str(tmp_path / "o")]) == 2
    assert "[simulation].stop = nan (from --set): expected a finite number" in capsys.readouterr().err


def _snapshot(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_setup_failure_leaves_the_folder_exactly_as_it_was(tmp_path):
    scenario = validate_scenario({**RAW, "output": {"figures": True}})
    run_scenario(scenario, tmp_path, progress=False, **_factories())
    assert (tmp_path / "timeseries.csv").exists() and (tmp_path / FIGURE_FILES[0]).exists()
    before = _snapshot(tmp_path)

    def broken_plant(scenario):
        raise SimulationError("mock: the FMU cannot be instantiated")

    with pytest.raises(SimulationError, match="cannot be instantiated"):
        run_scenario(
            scenario,
            tmp_path,
            progress=False,
            options=RunOptions(plant_factory=broken_plant, controller_factory=lambda s, A, B: FeedbackController()),
        )
    assert _snapshot(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == sorted(before)


def test_a_failure_midway_keeps_the_earlier_complete_result_in_previous(tmp_path):
    scenario = validate_scenario(RAW)
    run_scenario(scenario, tmp_path, progress=False, **_factories())
    complete = _snapshot(tmp_path)
    with pytest.raises(SimulationError, match="doStep failed"):
        run_scenario(scenario, tmp_path, progress=False, **_factories(fail_at_step=120))
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["status"] == "failed" and meta["rows"] == 121
    assert len(pd.read_csv(tmp_path / "timeseries.csv")) == 121
    assert _snapshot(tmp_path / "previous") == complete
    assert not any(p.name.startswith(".partial-") for p in tmp_path.iterdir())
    run_scenario(scenario, tmp_path, progress=False, **_factories())
    assert (
        not (tmp_path / "previous").exists()
        and json.loads((tmp_path / "metadata.json").read_text())["status"] == "completed"
    )


def _run_in_child(args):
    scenario, out_dir = args
    result = run_scenario(scenario, out_dir, progress=False, **_factories())
    return result.summary["rmse_e_d"], result.result["F_dist"].tolist()


def test_runs_in_separate_processes_match_in_process(tmp_path):
    """The resolved scenario is plain data: sweeps can run it in worker processes."""
    import multiprocessing

    scenarios = [validate_scenario({**RAW, "disturbance": {"type": "paper-random", "seed": s}}) for s in (1, 2)]
    jobs = [(sc, tmp_path / f"p{i}") for i, sc in enumerate(scenarios)]
    # spawned, not forked: the workers start from the pickled scenario alone (nothing of this
    # process's state, such as signal handlers an earlier in-process CLI test installed), and
    # they are closed and joined, never terminated: a worker that holds the task queue's lock
    # when it is killed would leave its sibling waiting for that lock for ever
    pool = multiprocessing.get_context("spawn").Pool(2)
    try:
        child = pool.map(_run_in_child, jobs)
    finally:
        pool.close()
        pool.join()
    for (sc, _), (rmse, forces) in zip(jobs, child, strict=True):
        here = run_scenario(sc, tmp_path / "here", progress=False, **_factories())
        assert here.summary["rmse_e_d"] == rmse and here.result["F_dist"].tolist() == forces
    assert child[0][1] != child[1][1]  # different seeds, different disturbances


def test_the_part_without_a_compiled_form_is_named_in_metadata_and_on_stderr(tmp_path, capsys):
    # the mock plant has no FMU functions to call by address: the Python loop runs, and says why
    result = run_scenario(validate_scenario(RAW), tmp_path, progress=False, **_factories())
    fallback = result.metadata["master_loop_fallback"]
    assert result.metadata["master_loop"] == "python"
    assert fallback["part"] == "plant LinearMockPlant" and "native_step_interface" in fallback["reason"]
    err = capsys.readouterr().err
    assert "cosim run: warning: the Python loop ran this scenario" in err and "plant LinearMockPlant" in err


def test_the_in_memory_run_names_the_part_without_a_compiled_form_too(capsys):
    from cosim.run.scenario_run import run

    record = run(validate_scenario(RAW), **_factories())
    assert record.metadata["master_loop"] == "python"
    assert record.metadata["master_loop_fallback"]["part"] == "plant LinearMockPlant"
    err = capsys.readouterr().err
    assert "cosim run: warning: the Python loop ran this scenario" in err and "plant LinearMockPlant" in err


def test_a_compiled_run_names_no_fallback(tmp_path, fmu2_path, capsys):
    result = run_scenario(validate_scenario(RAW), tmp_path, progress=False)
    assert (result.metadata["master_loop"], result.metadata["master_loop_fallback"]) == ("compiled", None)
    assert "Python loop" not in capsys.readouterr().err
