"""``[controller] method = "fmu"``: the exported controller FMU back in our loop.

Reference: the same scenario with the in-process controller; the round trip
(export, then run through the FMU) must give the same timeseries to 1e-12.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from loop_comparison import scenario_rows

from cosim.cli.parser import main
from cosim.errors import MappingError
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
S1 = ROOT / "scenarios" / "paper-s1.toml"
SHORT = ["simulation.stop=1.0", "output.figures=false"]


@pytest.fixture(scope="module")
def controller_fmu(tmp_path_factory):
    out = tmp_path_factory.mktemp("ctrl") / "Controller.fmu"
    assert main(["export-controller", str(S1), "-o", str(out), *[arg for o in SHORT for arg in ("--set", o)]]) == 0
    return out


def _fmu_scenario(fmu: Path, mapping: str = "") -> dict:
    table = f'controller = {{ method = "fmu", fmu = "{fmu}"{", mapping = " + mapping if mapping else ""} }}'
    return load_scenario(S1, [*SHORT, table])


@pytest.mark.slow
def test_round_trip_gives_the_in_process_timeseries(controller_fmu, tmp_path):
    ours = run_scenario(load_scenario(S1, SHORT), tmp_path / "in_process", progress=False).result
    via_fmu = run_scenario(_fmu_scenario(controller_fmu), tmp_path / "fmu", progress=False).result
    assert ours.dtype.names == via_fmu.dtype.names
    for name in ours.dtype.names:
        a, b = ours[name], via_fmu[name]
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        assert np.nanmax(np.abs(a - b), initial=0.0) <= 1e-12, name
    assert np.max(np.abs(ours["u"])) > 1.0 and not np.all(np.isnan(ours["w_hat_1"]))


def test_explicit_mapping_with_a_scale(controller_fmu, tmp_path):
    # the plant's d in mm on the FMU side would be scale 0.001; here an identity written out,
    # plus a signal renamed: recorded under the mapping's key
    mapping = (
        '{ inputs = { d = "d", theta = "theta", d_dot = "d_dot", theta_dot = "theta_dot" }, '
        'outputs = { u = { variable = "u", scale = 1.0 }, s = "s" } }'
    )
    result = run_scenario(_fmu_scenario(controller_fmu, mapping), tmp_path, progress=False).result
    ours = run_scenario(load_scenario(S1, SHORT), tmp_path / "ref", progress=False).result
    assert np.max(np.abs(result["u"] - ours["u"])) <= 1e-12
    assert np.max(np.abs(result["s"] - ours["s"])) <= 1e-12
    assert np.all(np.isnan(result["xi_hat"]))  # not mapped: NaN, as for a controller without it


def test_bad_name_gets_closest_matches(controller_fmu, tmp_path):
    mapping = (
        '{ inputs = { d = "dd", theta = "theta", d_dot = "d_dot", theta_dot = "theta_dot" }, outputs = { u = "u" } }'
    )
    with pytest.raises(
        MappingError,
        match=r"inputs.d: FMU variable 'dd' does not exist in Controller.fmu; "
        r"closest matches: d\b",
    ):
        run_scenario(_fmu_scenario(controller_fmu, mapping), tmp_path, progress=False)


def test_wrong_causality_is_refused(controller_fmu, tmp_path):
    mapping = (
        '{ inputs = { d = "d", theta = "theta", d_dot = "d_dot", theta_dot = "theta_dot" }, outputs = { u = "d" } }'
    )
    with pytest.raises(MappingError, match=r"outputs.u: FMU variable 'd' has causality 'input'; expected 'output'"):
        run_scenario(_fmu_scenario(controller_fmu, mapping), tmp_path, progress=False)


def test_cli_exit_2_on_a_missing_controller_fmu(tmp_path, capsys):
    code = main(
        [
            "run",
            str(S1),
            "-o",
            str(tmp_path / "x"),
            *[arg for o in SHORT for arg in ("--set", o)],
            "--set",
            f'controller = {{ method = "fmu", fmu = "{tmp_path / "nope.fmu"}" }}',
        ]
    )
    assert code == 2
    assert "nope.fmu" in capsys.readouterr().err


def test_a_mapped_parameter_the_fmu_lacks_is_named_where_it_was_written(controller_fmu, tmp_path):
    # the controller mapping's own [parameters] table, not the plant's, is quoted
    mapping = (
        '{ inputs = { d = "d", theta = "theta", d_dot = "d_dot", theta_dot = "theta_dot" }, '
        'outputs = { u = "u" }, parameters = { no_such_gain = 2.0 } }'
    )
    with pytest.raises(
        MappingError,
        match=r"paper-s1\.toml: \[controller\]\.mapping: \[parameters\]\.no_such_gain: "
        r"FMU variable 'no_such_gain' does not exist in Controller\.fmu; .*parameter variables: h",
    ):
        run_scenario(_fmu_scenario(controller_fmu, mapping), tmp_path, progress=False)


def _loop_rows(scenario, loop: str):
    return scenario_rows(scenario, loop, block_rows=300)  # more than one kernel call in 1001 rows


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_the_compiled_loop_calls_the_controller_fmu_by_address_and_gives_the_python_rows(controller_fmu, coupling):
    """The controller FMU's fmi2SetReal / fmi2GetReal / fmi2DoStep called from C give
    fmpy's rows in the Python loop (the reference) to 1e-12 in every column."""
    table = f'controller = {{ method = "fmu", fmu = "{controller_fmu}" }}'
    scenario = load_scenario(S1, [*SHORT, table, f'simulation.coupling="{coupling}"'])
    python, expected = _loop_rows(scenario, "python")
    compiled, got = _loop_rows(scenario, "auto")
    assert (python.loop_used, compiled.loop_used) == ("python", "compiled"), compiled.loop_fallback
    assert got.dtype.names == expected.dtype.names and len(got) == len(expected) == 1001
    for name in expected.dtype.names:
        assert np.array_equal(np.isnan(got[name]), np.isnan(expected[name])), name
        np.testing.assert_allclose(got[name], expected[name], rtol=0, atol=1e-12, equal_nan=True, err_msg=name)
    assert np.ptp(got["u"]) > 1.0 and not np.all(np.isnan(got["s"]))


@pytest.mark.parametrize("loop", ["python", "compiled"])
def test_a_failing_controller_fmu_call_is_the_same_error_in_both_loops(controller_fmu, loop):
    """Exported for h = 1 ms, the FMU refuses a 2 ms doStep at t = 0: both loops raise
    the ControllerError naming the FMU and t = 0, and record no row."""
    from cosim.errors import ControllerError
    from cosim.loop.observers import Recorder
    from cosim.run.assemble import RunParts, assemble

    table = f'controller = {{ method = "fmu", fmu = "{controller_fmu}" }}'
    scenario = load_scenario(S1, [*SHORT, table, "simulation.step=0.002"])
    parts = assemble(scenario, RunParts(), plausibility={"checked": "not here"})
    parts.master.loop = loop
    recorder = Recorder()
    try:
        with pytest.raises(ControllerError, match=r"Controller.fmu failed at t = 0.0 s: .*fmi2DoStep"):
            parts.master.run([recorder])
    finally:
        parts.plant.close()
    assert parts.master.loop_used == loop
    assert len(recorder.result()) == 0
