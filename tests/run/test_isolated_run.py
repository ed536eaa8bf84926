"""Isolated runs of our FMU: identical results to the in-process run, a crash midway keeps its rows."""

import contextlib
import datetime as dt
import itertools
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from cosim.cli.parser import main
from cosim.run.isolated import IsolatedRunError, run_isolated
from cosim.scenario import load_scenario

PAPER_S1 = "scenarios/paper-s1.toml"
SHORT = ["--set", "simulation.stop=2", "--set", "output.figures=false"]


@pytest.mark.slow
def test_isolated_cli_run_gives_the_bytes_of_the_in_process_run(tmp_path, capsys, fmu2_path):
    assert main(["run", PAPER_S1, "-o", str(tmp_path / "iso"), *SHORT, "-q"]) == 0
    assert main(["run", PAPER_S1, "-o", str(tmp_path / "inp"), *SHORT, "-q", "--no-isolation"]) == 0
    iso, inp = (tmp_path / "iso" / "timeseries.csv").read_bytes(), (tmp_path / "inp" / "timeseries.csv").read_bytes()
    assert iso == inp and len(pd.read_csv(tmp_path / "iso" / "timeseries.csv")) == 2001
    meta = json.loads((tmp_path / "iso" / "metadata.json").read_text())
    assert meta["status"] == "completed" and meta["rows"] == 2001
    assert sorted(p.name for p in (tmp_path / "iso").iterdir()) == [
        "metadata.json",
        "report.html",
        "scenario.toml",
        "summary.json",
        "timeseries.csv",
    ]


@pytest.mark.slow
def test_a_crash_in_doStep_keeps_the_rows_up_to_the_last_block_and_the_complete_result(tmp_path, fmu2_path):
    out = tmp_path / "out"
    scenario = load_scenario(PAPER_S1, ["simulation.stop=2", "output.figures=false"])
    run_isolated(scenario, out)
    complete = (out / "timeseries.csv").read_bytes()
    with pytest.raises(IsolatedRunError) as caught:
        run_isolated(scenario, out, handler="tests.fixtures.runner_jobs:run_with_crashing_plant")  # crashes at t = 1 s
    error = caught.value
    assert error.exit_code == 3 and error.failure.kind == "crash" and error.failure.signal == "SIGSEGV"
    assert str(error).startswith("the FMU crashed (SIGSEGV) during doStep at t = 1.0 s; the rows up to then are in")
    assert "plant: crashing in do_step at t = 1.0" in str(error)  # the log tail
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "crashed" and meta["failure"]["signal"] == "SIGSEGV"
    assert meta["failure"]["stage"] == "simulation" and meta["failure"]["time"] == 1.0
    rows = pd.read_csv(out / "timeseries.csv")
    # blocks of 1 s (1000 rows): rows 0 .. 999 on disk; row 1000 (t = 1.0) was in the block being filled
    assert meta["rows"] == len(rows) == 1000 and rows["time"].iloc[-1] == 0.999
    # the rows kept are the complete run's, to the byte
    assert complete.startswith((out / "timeseries.csv").read_bytes())
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "crashed" and summary["rows"] == 1000
    e_d = rows["e_d"].to_numpy()
    assert summary["rmse_e_d"] == pytest.approx(np.sqrt(np.mean(e_d**2)), rel=1e-12)
    # every kept row's input was applied, the last one's too (held for one more h = 1 ms)
    u = rows["u"].to_numpy()
    assert summary["u_max"] == np.max(np.abs(u))
    assert summary["u_effort"] == pytest.approx(np.sum(u**2) * 0.001, rel=1e-9)
    assert summary["chattering"] == pytest.approx(np.mean(np.abs(np.diff(u))) / 0.001, rel=1e-9)
    assert (out / "previous" / "timeseries.csv").read_bytes() == complete
    assert json.loads((out / "previous" / "metadata.json").read_text())["status"] == "completed"
    assert not any(p.name.startswith(".") for p in out.iterdir())


@pytest.mark.slow
def test_a_crash_inside_the_compiled_loop_is_located_to_its_step_and_loses_at_most_one_block(
    tmp_path, fmu2_path, monkeypatch
):
    """The proposed controller on our FMU runs in the compiled loop; its fmi2DoStep crashes at t = 2.5 s."""
    out = tmp_path / "out"
    monkeypatch.setenv("COSIM_TEST_CRASH_AT", "2.5")
    scenario = load_scenario(PAPER_S1, ["simulation.stop=4", "output.figures=false"])
    with pytest.raises(IsolatedRunError) as caught:
        run_isolated(scenario, out, handler="tests.fixtures.runner_jobs:run_with_crashing_compiled_plant")
    assert str(caught.value).startswith("the FMU crashed (SIGSEGV) during doStep at t = 2.5 s")
    assert "plant: crashing in the compiled loop's doStep at t = 2.5" in str(caught.value)  # the kernel's call
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "crashed"
    assert (meta["failure"]["stage"], meta["failure"]["time"]) == ("simulation", 2.5)
    # the streamed blocks of 1 s: rows 0 .. 1999 on disk, the block of rows 2000 .. 2500 lost
    rows = pd.read_csv(out / "timeseries.csv")
    assert meta["rows"] == len(rows) == 2000 and rows["time"].iloc[-1] == 1.999


@pytest.mark.slow
def test_the_compiled_loop_writes_each_step_to_the_progress_cell(tmp_path, fmu2_path, monkeypatch):
    """At every fmi2DoStep(t) the kernel calls, the shared cell holds the row at t: a crash is
    located to its step, and each step is a heartbeat even inside a long block of slow steps."""
    cell_log = tmp_path / "cell.log"
    monkeypatch.setenv("COSIM_TEST_CRASH_AT", "inf")
    monkeypatch.setenv("COSIM_TEST_CELL_LOG", str(cell_log))
    scenario = load_scenario(PAPER_S1, ["simulation.stop=2.5", "output.figures=false"])
    run_isolated(scenario, tmp_path / "out", handler="tests.fixtures.runner_jobs:run_with_crashing_compiled_plant")
    meta = json.loads((tmp_path / "out" / "metadata.json").read_text())
    assert (meta["status"], meta["master_loop"]) == ("completed", "compiled")
    lines = [line.split() for line in cell_log.read_text().splitlines()]
    assert len(lines) == 2500  # one per doStep, rows 0 .. 2499
    times = [float(line[0]) for line in lines]
    assert [int(line[2]) for line in lines] == list(range(2500))
    assert [float(line[3]) for line in lines] == times == [k * 0.001 for k in range(2500)]
    assert {line[4] for line in lines} == {"simulation"}
    beats = [int(line[1]) for line in lines]
    assert all(b > a for a, b in itertools.pairwise(beats))


@pytest.mark.slow
def test_cli_crash_is_exit_3_with_the_message(tmp_path, fmu2_path):
    """Through `cosim run` in a subprocess whose FMU plant crashes: exit 3 and a one-line reason."""
    script = (
        "import sys, cosim.run.isolated as iso; from cosim.cli.parser import main;"
        "iso.run_isolated.__kwdefaults__['handler'] = 'tests.fixtures.runner_jobs:run_with_crashing_plant';"
        "sys.exit(main(sys.argv[1:]))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script, "run", PAPER_S1, "-o", str(tmp_path / "o"), *SHORT],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env={**os.environ, "COSIM_TEST_CRASH_AT": "0.5"},
    )
    assert proc.returncode == 3, proc.stderr
    assert "cosim run: error: the FMU crashed (SIGSEGV) during doStep at t = 0.5 s" in proc.stderr


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as handle:
                    fields = handle.read().rsplit(")", 1)[1].split()
            except (FileNotFoundError, ProcessLookupError, IndexError):
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@contextlib.contextmanager
def _sigint_default_in_children():
    """Children started in the block turn SIGINT into KeyboardInterrupt, as from a terminal.

    A pytest started with SIGINT ignored (a background job of a non-interactive shell,
    ``make test &``) would pass that on: an ignored signal stays ignored across exec, and
    Python then installs no KeyboardInterrupt handler. A handled one is reset to its
    default by exec, so the child's Python installs its own.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        if previous is not None:  # None: a handler not set from Python, left as it is
            signal.signal(signal.SIGINT, previous)


def _start_long_run(out, env=None):
    """`cosim run` of a 30 s scenario, returned once its child streams rows into the staging folder."""
    with _sigint_default_in_children():
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "cosim.cli.parser",
                "run",
                PAPER_S1,
                "-o",
                str(out),
                "-q",
                "--set",
                "simulation.stop=30",
                "--set",
                "output.figures=false",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        staging = list(out.glob(".partial-*/timeseries.csv")) if out.exists() else []
        if staging and staging[0].stat().st_size > 20_000:  # more than one block of rows on disk
            return proc, staging[0].parent, _children(proc.pid)
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    proc.kill()
    raise AssertionError("the run did not start streaming rows in time")


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_or_sigint_ends_the_child_and_leaves_an_interrupted_result_and_no_staging(tmp_path, fmu2_path, how):
    out = tmp_path / "out"
    proc, staging, children = _start_long_run(out)
    assert children and all(_alive(c) for c in children)
    proc.send_signal(how)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == (128 + how if how == signal.SIGTERM else 130), err
    time.sleep(0.5)
    assert not any(_alive(c) for c in children)
    assert not staging.exists() and not any(p.name.startswith(".") for p in out.iterdir())
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "interrupted" and meta["rows"] == len(pd.read_csv(out / "timeseries.csv")) > 0


@pytest.mark.slow
def test_kill_9_of_the_cli_ends_the_child_and_leaves_readable_rows_marked_running(tmp_path, fmu2_path):
    out = tmp_path / "out"
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    proc, staging, children = _start_long_run(out, env={**os.environ, "TMPDIR": str(tmpdir)})
    assert [p.name[:12] for p in tmpdir.iterdir()] == ["cosim-child-"]  # the child's own, with the FMU in it
    proc.kill()
    proc.communicate(timeout=30)
    deadline = time.monotonic() + 10
    while any(_alive(c) for c in children) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(c) for c in children)  # the child saw its request pipe close
    assert list(tmpdir.iterdir()) == []  # and took its temporary folder (the extracted FMU) with it
    assert json.loads((staging / "metadata.json").read_text())["status"] == "running"
    rows = pd.read_csv(staging / "timeseries.csv")
    assert len(rows) >= 1000 and len(rows) % 1000 == 0  # whole blocks of 1 s
    assert not (out / "metadata.json").exists()  # nothing claims the folder holds a result


@pytest.mark.parametrize(
    "failure, reason",
    [
        (
            dict(kind="crash", signal="SIGSEGV", stage="simulation", last_time=3.0),
            "the FMU crashed (SIGSEGV) during doStep at t = 3.0 s",
        ),
        (
            dict(kind="crash", returncode=7, stage="setup"),
            "the FMU ended its process (exit code 7) during set-up (loading, instantiating or designing)",
        ),
        (
            dict(kind="crash", signal="SIGABRT", stage="initialisation"),
            "the FMU crashed (SIGABRT) during initialisation",
        ),
        (
            dict(kind="crash", signal="SIGSEGV", stage="freeing", last_time=2.0),
            "the FMU crashed (SIGSEGV) while its instance was freed (fmi2FreeInstance / fmi3FreeInstance), "
            "after the results were written",
        ),
        (dict(kind="crash", signal="SIGKILL", stage=None), "the FMU crashed (SIGKILL)"),
        (
            dict(kind="hang", stage="simulation", last_time=None),
            "the run hung during the simulation: no progress for the stall timeout; killed",
        ),
        (
            dict(kind="hang", stage="job"),
            "the run hung while its child process was starting: no progress for the stall timeout; killed",
        ),
        (
            dict(kind="hang", stage="writing", last_time=1.5),
            "the run hung while writing the results: no progress for the stall timeout; killed",
        ),
        (dict(kind="timeout", stage="idle"), "the run passed its timeout while its child process was starting; killed"),
        (
            dict(kind="timeout", stage="closing", last_time=2.5),
            "the run passed its timeout after the last step (t = 2.5 s), while closing the FMU; killed",
        ),
        (
            dict(kind="interrupted", stage="simulation", last_time=0.25),
            "the run was interrupted during doStep at t = 0.25 s",
        ),
        (dict(kind="error", message="ValueError: bad", stage="simulation", last_time=0.5), "ValueError: bad"),
    ],
)
def test_a_failure_is_described_by_what_where_and_when(failure, reason):
    """The one line a user reads (metadata.json's failure.reason, the CLI's error): the kind,
    the signal or exit code, the stage in words, and t where the loop was stepping."""
    from cosim.run.isolated import describe_failure
    from cosim.runner import JobFailure

    assert describe_failure(JobFailure(**{"message": failure["kind"], **failure})) == reason


def _abandoned_staging(out, pid, rows_text):
    """A staging folder as a child that died midway leaves it: metadata.json "running", streamed rows."""
    staging = out / f".partial-{pid}-{time.time_ns():x}"
    staging.mkdir(parents=True)
    scenario = {
        "scenario": {"name": "hand"},
        "metrics": {"tolerance_e_d": 0.02, "tolerance_e_theta": 0.02, "steady_start": 1.0},
    }
    notes = {"running": "the run is writing here", "kept": "a note of the run"}
    (staging / "metadata.json").write_text(json.dumps({"status": "running", "scenario": scenario, "notes": notes}))
    (staging / "timeseries.csv").write_text(rows_text)
    return staging


@pytest.mark.parametrize("kind, status", [("crash", "crashed"), ("hang", "hung"), ("timeout", "timed out")])
def test_the_metrics_of_a_dead_childs_rows_count_every_row_as_applied(tmp_path, kind, status):
    """A run that died midway applied the input of each row it recorded, the last one included
    (cosim.metrics: "the last row is treated like any other"), unlike a completed run's final row.

    Rows (h = 0.5 s) t = 0, 0.5, 1.0, 1.5 with u = 1, -2, 3, 10 N, e_d = 0.3, 0, 0, 0.4 m,
    e_theta = 0.1, 0.1, 0.01, 0.01 rad, and a torn fifth line (cut, not counted):

    - u_max = 10 N (3 N if the last row were dropped);
    - u_effort = (1 + 4 + 9 + 100) * 0.5 = 57 N^2 s, the last step reusing h (7 if dropped);
    - chattering = (3 + 5 + 7) / 0.5 / 3 = 10 N/s (8 if dropped);
    - rmse_e_d = sqrt((0.09 + 0.16) / 4) = 0.25 m; rmse_ss_e_d (t >= 1 s) = sqrt(0.16 / 2);
    - t_c: |e_d| = 0.4 > 0.02 at the last row: not converged.
    """
    from cosim.run.isolated import describe_failure, finish_abandoned_run
    from cosim.runner import JobFailure

    out = tmp_path / "out"
    out.mkdir()
    (out / "metadata.json").write_text(json.dumps({"status": "completed", "rows": 9}))  # an earlier complete result
    (out / "timeseries.csv").write_text("time\n0.0\n")
    rows = "time,e_d,e_theta,u\n0.0,0.3,0.1,1.0\n0.5,0.0,0.1,-2.0\n1.0,0.0,0.01,3.0\n1.5,0.4,0.01,10.0\n2.0,0.1,0"
    _abandoned_staging(out, 4242, rows)
    failure = JobFailure(
        kind=kind,
        message=kind,
        stage="simulation",
        last_step=4,
        last_time=2.0,
        signal="SIGSEGV" if kind == "crash" else "SIGKILL",
        signal_number=11 if kind == "crash" else 9,
        returncode=-11 if kind == "crash" else -9,
        log_tail=("FMU log: a line", "another"),
        pid=4242,
    )
    assert finish_abandoned_run(out, failure) == out
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["status"], summary["rows"], summary["scenario"]) == (status, 4, "hand")
    assert summary["u_max"] == 10.0
    assert summary["u_effort"] == pytest.approx(57.0, rel=1e-15)
    assert summary["chattering"] == pytest.approx(10.0, rel=1e-15)
    assert summary["rmse_e_d"] == pytest.approx(0.25, rel=1e-15)
    assert summary["rmse_ss_e_d"] == pytest.approx(np.sqrt(0.08), rel=1e-15)
    assert summary["max_overshoot_e_theta"] == 0.1 and summary["t_c"] is None
    assert summary["units"]["u_effort"] == "N2.s" and summary["metric_options"]["steady_start"] == 1.0
    meta = json.loads((out / "metadata.json").read_text())
    assert (meta["status"], meta["rows"]) == (status, 4)
    assert meta["failure"] == {
        "time": 2.0,
        "reason": describe_failure(failure),
        "error_type": kind,
        "stage": "simulation",
        "signal": failure.signal,
        "signal_number": failure.signal_number,
        "returncode": failure.returncode,
        "last_step": 4,
        "log_tail": ["FMU log: a line", "another"],
    }
    finished = dt.datetime.fromisoformat(meta["finished_utc"])
    assert finished.utcoffset() == dt.timedelta(0) and abs(dt.datetime.now(dt.UTC) - finished).total_seconds() < 60
    assert meta["column_order"] == ["time", "e_d", "e_theta", "u"] and meta["notes"] == {"kept": "a note of the run"}
    assert meta["files"] == ["metadata.json", "summary.json", "timeseries.csv"]
    assert (out / "timeseries.csv").read_text() == rows.rsplit("\n", 1)[0] + "\n"
    # a run that did not complete never replaces a complete result: it went to previous/
    assert json.loads((out / "previous" / "metadata.json").read_text()) == {"status": "completed", "rows": 9}
    assert (out / "previous" / "timeseries.csv").read_text() == "time\n0.0\n"
    assert not any(p.name.startswith(".") for p in out.iterdir())


@pytest.mark.parametrize("stage, last_step", [("initialisation", None), ("setup", 3), ("simulation", None)])
def test_a_child_that_died_before_its_first_step_leaves_no_folder(tmp_path, stage, last_step):
    """Before stepping (a stage before "simulation", or no step reported): nothing was run."""
    from cosim.run.isolated import finish_abandoned_run
    from cosim.runner import JobFailure

    out = tmp_path / "out"
    _abandoned_staging(out, 4243, "time,e_d,e_theta,u\n")
    failure = JobFailure(kind="crash", message="crash", stage=stage, last_step=last_step, pid=4243)
    assert finish_abandoned_run(out, failure) is None
    assert list(out.iterdir()) == []


@pytest.mark.parametrize("csv, metadata", [("header", "broken"), ("header", "kept"), ("none", "kept")])
def test_a_dead_childs_folder_without_rows_still_says_what_happened(tmp_path, csv, metadata):
    """No row streamed yet (a header only, or no CSV at all), metadata.json unreadable or not,
    a kind without a status of its own: published as "failed" with 0 rows and no metrics;
    timeseries.csv is listed exactly when it is there."""
    from cosim.run.isolated import finish_abandoned_run
    from cosim.runner import JobFailure

    out = tmp_path / "out"
    staging = _abandoned_staging(out, 4244, "time,e_d,e_theta,u\n")
    if metadata == "broken":
        (staging / "metadata.json").write_text("{not json")
    if csv == "none":
        (staging / "timeseries.csv").unlink()
    failure = JobFailure(kind="lost", message="lost", stage="simulation", last_step=0, last_time=0.0, pid=4244)
    assert finish_abandoned_run(out, failure) == out
    summary = json.loads((out / "summary.json").read_text())
    assert summary == {"scenario": None if metadata == "broken" else "hand", "status": "failed", "rows": 0}
    meta = json.loads((out / "metadata.json").read_text())
    listed = ["metadata.json", "summary.json"] + (["timeseries.csv"] if csv == "header" else [])
    assert (meta["status"], meta["rows"], meta["files"]) == ("failed", 0, listed)
    assert meta["column_order"] == (["time", "e_d", "e_theta", "u"] if csv == "header" else [])
    assert (out / "timeseries.csv").exists() == (csv == "header")


def test_rows_that_do_not_give_metrics_are_recorded_as_such(tmp_path):
    """A kept CSV whose columns are not a run's: the summary says why it has no metrics."""
    from cosim.run.isolated import finish_abandoned_run
    from cosim.runner import JobFailure

    out = tmp_path / "out"
    _abandoned_staging(out, 4245, "time,x\n0.0,1.0\n")
    failure = JobFailure(kind="crash", message="crash", stage="simulation", last_step=1, last_time=0.1, pid=4245)
    finish_abandoned_run(out, failure)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["metrics_error"].startswith("ValueError: ") and "e_d" in summary["metrics_error"]
    assert summary["rmse_e_d"] is None and summary["units"]["u_max"] == "N"


def test_a_stall_timeout_shorter_than_the_childs_start_says_so_and_leaves_no_folder(tmp_path, fmu2_path):
    out = tmp_path / "out"
    with pytest.raises(IsolatedRunError) as caught:
        run_isolated(load_scenario(PAPER_S1), out, stall_timeout=0.01)
    assert str(caught.value).startswith(
        "the run hung while its child process was starting: no progress for the stall timeout; killed"
    )
    assert caught.value.exit_code == 3 and caught.value.failure.kind == "hang"
    assert not out.exists() or list(out.iterdir()) == []


def test_an_error_midway_is_recorded_at_the_stage_it_happened_in(tmp_path, fmu2_path):
    # the run writes and publishes its folder (stage "closing") before re-raising: the
    # runner's record must say where the run failed, as metadata.json does
    out = tmp_path / "out"
    scenario = load_scenario(
        PAPER_S1, ["simulation.stop=0.5", "output.figures=false", "actuator_fault.error_gains=[1e9, 0, 0, 0]"]
    )
    with pytest.raises(IsolatedRunError) as caught:
        run_isolated(scenario, out)
    failure = caught.value.failure
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "failed" and meta["failure"]["stage"] == "simulation"
    assert failure.kind == "error" and failure.stage == "simulation"
