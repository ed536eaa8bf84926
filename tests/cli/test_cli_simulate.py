"""cosim simulate: an open-loop run of any FMU with FMPy's options, stepped by cosim's FMI layer in
an isolated child; it agrees with fmpy.simulate_fmu (Co-Simulation, the same output interval) to
1e-9, with and without an input file, with start values. cosim validate: the loader's checks."""

from __future__ import annotations

import csv
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

from cosim.cli.parser import main
from cosim.fmi.open_loop import InputTable, communication_points


def _rows(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        data = np.array([[float(cell) for cell in row] for row in reader])
    return {name: data[:, i] for i, name in enumerate(header)}


def _write_input(path: Path) -> Path:
    """u(t) = 0.8 sin(3 t) and F_dist(t) = 0.1 t sampled every 0.037 s: between the
    communication points, so the linear interpolation at each step's start matters."""
    t = [0.037 * i for i in range(36)]  # to 1.295 s, past the stop time
    with open(path, "w", encoding="utf-8") as handle:
        handle.write('"time","u","F_dist"\n')
        for ti in t:
            handle.write(f"{ti!r},{0.8 * math.sin(3 * ti)!r},{0.1 * ti!r}\n")
    return path


@pytest.fixture(params=["cartpendulum-fmi2", "cartpendulum-fmi3", "faulty-fmi2", "faulty-fmi3"])
def cs_fmu(request, fmu2_path, fmu3_path, faulty_fmu) -> Path:
    """Co-Simulation FMUs fmpy steps with a fixed step: our CartPendulum (FMI 2, 3) and the
    faulty test FMU in its healthy mode (FMI 2, 3)."""
    return {
        "cartpendulum-fmi2": lambda: fmu2_path,
        "cartpendulum-fmi3": lambda: fmu3_path,
        "faulty-fmi2": lambda: faulty_fmu("none", fmi_version=2),
        "faulty-fmi3": lambda: faulty_fmu("none", fmi_version=3),
    }[request.param]()


@pytest.mark.parametrize("with_input", [False, True], ids=["start-values", "start-values+input"])
def test_simulate_agrees_with_fmpy_to_1e9(cs_fmu, with_input, tmp_path, capsys):
    out = tmp_path / "rows.csv"
    argv = ["simulate", str(cs_fmu), "--stop-time", "1.2", "--step", "0.01", "--output-file", str(out)]
    argv += ["--start-values", "theta", "0.2", "d_dot", "-0.1"]
    inputs = None
    if with_input:
        input_file = _write_input(tmp_path / "input.csv")
        argv += ["--input-file", str(input_file)]
        inputs = read_csv(str(input_file))
    assert main(argv) == 0, capsys.readouterr().err
    ours = _rows(out)
    reference = simulate_fmu(
        str(cs_fmu),
        stop_time=1.2,
        output_interval=0.01,
        fmi_type="CoSimulation",
        start_values={"theta": 0.2, "d_dot": -0.1},
        input=inputs,
    )
    assert list(ours) == ["time", *[n for n in reference.dtype.names if n != "time"]]
    assert len(ours["time"]) == len(reference) == 121
    for name in reference.dtype.names:
        np.testing.assert_allclose(ours[name], reference[name], rtol=0, atol=1e-9, err_msg=name)
    # the run moved: not two copies of a resting pendulum
    assert np.ptp(ours["theta"]) > 0.1
    assert "121 rows of time, d, theta, d_dot, theta_dot written to" in capsys.readouterr().err


def test_the_rows_go_to_stdout_without_an_output_file(fmu2_path, capsys):
    assert main(["simulate", str(fmu2_path), "--stop-time", "0.5", "--step", "0.25"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "time,d,theta,d_dot,theta_dot" and [line.split(",")[0] for line in lines[1:]] == [
        "0.0",
        "0.25",
        "0.5",
    ]


def test_the_fmus_default_experiment_and_fmpys_step_are_the_defaults(fmu2_path, tmp_path):
    """Our FMU's DefaultExperiment: start 0, stop 5 s, stepSize 1 ms; FMPy doubles the step
    while there would be more than 1000: 1, 2, 4, 8 ms -> 625 steps of 8 ms."""
    out = tmp_path / "rows.csv"
    assert main(["simulate", str(fmu2_path), "--output-file", str(out), "--no-isolation"]) == 0
    time = _rows(out)["time"]
    assert len(time) == 626 and time[1] == 0.008 and time[-1] == pytest.approx(5.0, abs=1e-12)


def test_communication_points_end_as_fmpys_loop_does():
    assert communication_points(0.0, 1.0, 0.25, variable_step=False) == [0.0, 0.25, 0.5, 0.75, 1.0]
    # 0.3 s steps to 1 s: a last step of 0.1 s when the FMU takes variable steps, else the end at 0.9 s
    assert communication_points(0.0, 1.0, 0.3, variable_step=True)[-2:] == [0.8999999999999999, 1.0]
    assert communication_points(0.0, 1.0, 0.3, variable_step=False)[-1] == 0.8999999999999999
    # t_k = start + k h, not a running sum: 0.1 * 3 is 0.30000000000000004, as fmpy has it
    assert communication_points(0.0, 0.3, 0.1, variable_step=False) == [0.0, 0.1, 0.2, 0.30000000000000004]


def test_inputs_are_interpolated_as_fmpy_applies_them():
    table = InputTable(time=np.array([0.0, 1.0, 1.0, 2.0]), columns={"u": np.array([0.0, 1.0, 5.0, 7.0])})
    assert table.value_at("u", -1.0, continuous=True) == 0.0  # before the table: the first row
    assert table.value_at("u", 0.25, continuous=True) == 0.25  # linear in between
    assert table.value_at("u", 1.0, continuous=True) == 5.0  # at an event: the value after it
    assert table.value_at("u", 1.5, continuous=True) == 6.0
    assert table.value_at("u", 3.0, continuous=True) == 7.0  # after it: the last row
    assert table.value_at("u", 0.5, continuous=False) == 0.0  # discrete: the last row at or before t
    assert table.value_at("u", 1.0, continuous=False) == 5.0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--start-values", "thetaa", "0.2"], "the FMU has no variable 'thetaa'; did you mean theta"),
        (["--start-values", "theta"], "--start-values takes NAME VALUE pairs; got 1 words: theta"),
        (["--start-values", "theta", "high"], "--start-values theta 'high': theta is a Real; expected a number"),
        (["--start-values", "linearized", "maybe"], "linearized is a Boolean; expected true or false"),
        (["--start-values", "der(d)", "1"], "der(d) is a continuous local with initial = 'calculated'"),
        (["--output-variables", "thetaa"], "--output-variables thetaa: the FMU has no variable 'thetaa'"),
        (["--stop-time", "-1"], "expected finite times, stop > start"),
    ],
)
def test_bad_input_exits_2_naming_the_variable_value_and_what_was_expected(fmu2_path, tmp_path, capsys, extra, message):
    out = tmp_path / "rows.csv"
    assert main(["simulate", str(fmu2_path), "--stop-time", "0.1", "--output-file", str(out), *extra]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # no output, no staging file


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--step", "0"], "'0': expected a number > 0"),
        (["--interface-type", "Scheduled"], "expected CoSimulation (cs), ModelExchange (me) or auto"),
    ],
)
def test_bad_options_are_usage_errors(fmu2_path, capsys, extra, message):
    with pytest.raises(SystemExit) as info:
        main(["simulate", str(fmu2_path), *extra])
    assert info.value.code == 2 and message in capsys.readouterr().err


def test_an_input_column_that_is_no_input_is_refused(fmu2_path, tmp_path, capsys):
    table = tmp_path / "in.csv"
    table.write_text("time,uu\n0,1\n1,2\n")
    assert main(["simulate", str(fmu2_path), "--input-file", str(table), "--output-file", str(tmp_path / "o.csv")]) == 2
    assert "column 'uu': the FMU CartPendulum.fmu has no variable 'uu'; did you mean u?" in capsys.readouterr().err
    table.write_text("time,u\n0,1\nnope,2\n")
    assert main(["simulate", str(fmu2_path), "--input-file", str(table)]) == 2
    assert "row 3, column 'time': 'nope' is not a number" in capsys.readouterr().err


def test_an_error_midway_exits_3_and_keeps_the_rows_aside(faulty_fmu, tmp_path, capsys):
    """Mode "error": the doStep reaching t = 0.5 s returns fmi2Error; rows t = 0 .. 0.49 s exist."""
    fmu = faulty_fmu("error", fault_time=0.5)
    out = tmp_path / "rows.csv"
    out.write_text("an earlier whole result\n")
    assert main(["simulate", str(fmu), "--stop-time", "1", "--step", "0.01", "--output-file", str(out)]) == 3
    err = capsys.readouterr().err
    assert "doStep from t = 0.49 s (h = 0.01 s) returned Error" in err
    partial = tmp_path / "rows.partial.csv"
    assert f"the 50 rows up to then are in {partial}" in err
    assert out.read_text() == "an earlier whole result\n"  # only whole runs replace it
    time = _rows(partial)["time"]
    assert len(time) == 50 and time[-1] == pytest.approx(0.49, abs=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rows.csv", "rows.partial.csv"]


def test_a_crash_is_a_recorded_failure_exit_3(faulty_fmu, tmp_path, capsys):
    fmu = faulty_fmu("crash", fault_time=0.5)
    out = tmp_path / "rows.csv"
    assert main(["simulate", str(fmu), "--stop-time", "1", "--step", "0.01", "--output-file", str(out)]) == 3
    err = capsys.readouterr().err
    assert "the FMU crashed (SIGSEGV) during doStep at t = 0.49 s" in err
    assert "faulty FMU" in err  # the FMU's last words, from the child's log tail
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_validate_reports_the_loaders_checks(fmu3_path, fault_archive, capsys):
    assert main(["validate", str(fmu3_path)]) == 0
    text = capsys.readouterr().out
    for line in (
        "ok      archive: a zip of",
        "ok      model description: FMI 3.0, model 'CartPendulum'",
        "ok      interfaces: Co-Simulation and Model Exchange",
        "ok      platform: Co-Simulation: binaries/x86_64-linux/CartPendulum.so",
        "ok      interface used: a run uses Co-Simulation",
    ):
        assert line in text
    assert main(["validate", str(fmu3_path), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["valid"] is True and document["info"]["model_name"] == "CartPendulum"
    assert [f["check"] for f in document["findings"]] == [
        "archive",
        "model description",
        "interfaces",
        "platform",
        "platform",
        "interface used",
    ]


@pytest.mark.parametrize(
    ("kind", "check", "message"),
    [
        ("not_a_zip", "archive", "is not a zip archive"),
        ("path_traversal", "archive", "would be extracted outside the extraction folder"),
        ("duplicate_names", "archive", "appears more than once"),
    ],
)
def test_validate_exits_2_with_the_loaders_message(fault_archive, capsys, kind, check, message):
    path = fault_archive(kind)
    assert main(["validate", str(path), "--json"]) == 2
    document = json.loads(capsys.readouterr().out)
    assert document["valid"] is False
    last = document["findings"][-1]
    assert last["status"] == "error" and last["check"] == check and message in last["message"]


def test_validate_says_when_no_interface_has_a_binary_for_this_platform(fmu2_path, tmp_path, capsys):
    stripped = tmp_path / "no-binaries.fmu"
    with zipfile.ZipFile(fmu2_path) as zin, zipfile.ZipFile(stripped, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))
    assert main(["validate", str(stripped)]) == 2
    out = capsys.readouterr().out
    assert (
        "warning platform: Co-Simulation: no binaries/linux64/CartPendulum.so (platforms in the archive: none)" in out
    )
    assert "error   interface used: FMU file" in out and "has no binary for this platform" in out
    assert "It ships C sources, so it can be rebuilt for this platform." in out
