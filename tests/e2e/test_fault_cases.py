"""The fault-case suite (issue 14, item 11): the real CLI on the faulty FMU and the hostile archives.

Each case runs ``python -m cosim run`` (isolated: the default) in a subprocess on a
2 s scenario at h = 0.01 s with the fault at t = 1 s, and checks what a user gets:
the exit code, the message, ``metadata.json`` (status, failure stage, time, signal),
the rows kept up to the fault (against FaultyPlant's closed form: the rows before
the fault are the healthy plant's), the FMU's log tail, that an earlier complete
result in the same folder survives in ``previous/``, and that no process and no
temporary folder is left behind (the subprocess gets its own TMPDIR and an
environment tag its children inherit; both are checked afterwards).

The fault-case table of docs/fault-cases.md is this file's cases, one row each (with the
hostile FMU's modes fork_setsid, write_fds and chdir, and a second run into a folder in use).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from faults.fixtures import analytic_states, make_archive, write_faulty_scenario

REPO = Path(__file__).resolve().parents[2]
STOP, STEP, FAULT_TIME = 2.0, 0.01, 1.0
# Stall timeouts: short enough to keep the suite fast, long enough for the silent
# phases of a healthy child (start, set-up, writing the folder) on a loaded 2-core machine:
# the longest is the set-up, 0.5-0.7 s unloaded (a healthy run passes with 0.7 s, not 0.5 s).
STALL = "30"
STALL_HANG = "8"
# The total timeout of the hang case: a healthy child reaches the faulty doStep ~2 s after
# the CLI starts, unloaded; the hang then busy-loops until this cuts it.
TIMEOUT_HANG = "10"
T_BEFORE_FAULT = round(FAULT_TIME - STEP, 10)  # the faulty doStep starts here: the last good row's time


# --------------------------------------------------------------------------- helpers


def _tagged_processes(tag: str) -> list[int]:
    """Live processes whose environment holds ``tag`` (the CLI's children inherit it)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as handle:
                if tag.encode() in handle.read():
                    with open(f"/proc/{entry}/stat", encoding="ascii") as stat:
                        if stat.read().split(") ", 1)[1][0] != "Z":
                            found.append(int(entry))
        except OSError:
            continue
    return found


def cosim(tmp_path: Path, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run ``python -m cosim ARGS`` with its own TMPDIR; assert nothing of it is left afterwards."""
    tag = f"COSIM_FAULT_CASE={uuid.uuid4().hex}"
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir(exist_ok=True)
    env = dict(
        os.environ, TMPDIR=str(tmpdir), PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    env[tag.split("=")[0]] = tag.split("=")[1]
    proc = subprocess.run(
        [sys.executable, "-m", "cosim", *args], capture_output=True, text=True, timeout=timeout, env=env, cwd=tmp_path
    )
    deadline = time.monotonic() + 5
    while _tagged_processes(tag.split("=")[1]) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _tagged_processes(tag.split("=")[1]) == [], "a process of the run outlived the CLI"
    assert list(tmpdir.iterdir()) == [], f"temporary files left: {list(tmpdir.iterdir())}"
    return proc


def _metadata(folder: Path) -> dict:
    return json.loads((folder / "metadata.json").read_text())


def _no_staging(folder: Path) -> None:
    assert [p.name for p in folder.iterdir() if p.name.startswith(".partial-")] == []


def _check_healthy_rows(frame: pd.DataFrame) -> None:
    """The rows are FaultyPlant's closed form, step by step, from each row's state and input."""
    states = frame[["d", "theta", "d_dot", "theta_dot"]].to_numpy()
    for k in range(len(frame) - 1):
        expected = analytic_states([STEP], x0=states[k], u=frame["u"].iloc[k])[0]
        np.testing.assert_allclose(states[k + 1], expected, atol=1e-9)


def _check_ended_at_the_fault(folder: Path, status: str) -> None:
    """``folder`` says ``status`` at the faulty doStep, and its rows up to it are the healthy plant's."""
    metadata = _metadata(folder)
    assert metadata["status"] == status
    assert (metadata["failure"]["stage"], metadata["failure"]["time"]) == ("simulation", T_BEFORE_FAULT)
    frame = pd.read_csv(folder / "timeseries.csv")
    assert frame["time"].iloc[-1] == pytest.approx(T_BEFORE_FAULT, abs=1e-12)
    _check_healthy_rows(frame)


@pytest.fixture(scope="module")
def completed_result(tmp_path_factory, faulty_fmu) -> Path:
    """A complete result of the healthy FMU: the earlier run every fault case runs over."""
    folder = tmp_path_factory.mktemp("healthy")
    scenario = write_faulty_scenario(faulty_fmu("none"), folder / "s.toml", stop=STOP, step=STEP)
    proc = cosim(folder, "run", str(scenario), "-o", str(folder / "out"), "-q")
    assert proc.returncode == 0, proc.stderr
    assert _metadata(folder / "out")["status"] == "completed"
    return folder / "out"


def _over_completed(completed_result: Path, tmp_path: Path) -> Path:
    """A copy of the complete earlier result to run a fault case over."""
    import shutil

    out = tmp_path / "out"
    shutil.copytree(completed_result, out)
    (out / "my-notes.txt").write_text("mine")  # a user's file: never touched
    return out


def _run_fault(
    faulty_fmu,
    tmp_path,
    mode: str,
    *,
    fmi_version: int = 2,
    extra: tuple[str, ...] = (),
    out: Path | None = None,
    slow_ms: float = 0.0,
):
    fmu = faulty_fmu(mode, fault_time=FAULT_TIME, fmi_version=fmi_version, slow_ms=slow_ms)
    scenario = write_faulty_scenario(fmu, tmp_path / "s.toml", stop=STOP, step=STEP)
    out = out or tmp_path / "out"
    proc = cosim(
        tmp_path, "run", str(scenario), "-o", str(out), "-q", "--stall-timeout", STALL, "--timeout", "120", *extra
    )
    return proc, out


# --------------------------------------------------------------------------- the FMU's fault modes


CRASHES = [("crash", "SIGSEGV", -11, "SIGSEGV in fmi"), ("abort", "SIGABRT", -6, "abort() in fmi")]


@pytest.mark.parametrize("fmi_version", [2, pytest.param(3, marks=pytest.mark.slow)], ids=["fmi2", "fmi3"])
@pytest.mark.parametrize(("mode", "signal", "returncode", "log_words"), CRASHES, ids=[c[0] for c in CRASHES])
def test_crash_in_do_step(faulty_fmu, tmp_path, completed_result, mode, signal, returncode, log_words, fmi_version):
    out = _over_completed(completed_result, tmp_path)
    proc, out = _run_fault(faulty_fmu, tmp_path, mode, fmi_version=fmi_version, out=out)
    assert proc.returncode == 3, proc.stderr
    assert f"the FMU crashed ({signal}) during doStep at t = {T_BEFORE_FAULT} s" in proc.stderr
    assert log_words in proc.stderr  # the FMU's own last log line, in the message's log tail
    metadata = _metadata(out)
    assert metadata["status"] == "crashed"
    failure = metadata["failure"]
    assert (failure["stage"], failure["time"], failure["signal"], failure["returncode"]) == (
        "simulation",
        T_BEFORE_FAULT,
        signal,
        returncode,
    )
    assert any(log_words in line for line in failure["log_tail"])
    frame = pd.read_csv(out / "timeseries.csv")
    assert frame["time"].iloc[-1] == pytest.approx(T_BEFORE_FAULT, abs=1e-12)  # nothing lost: at most a block
    assert len(frame) == round(T_BEFORE_FAULT / STEP) + 1
    _check_healthy_rows(frame)
    assert _metadata(out / "previous")["status"] == "completed"  # the earlier result survives
    assert len(pd.read_csv(out / "previous" / "timeseries.csv")) == round(STOP / STEP) + 1
    assert (out / "my-notes.txt").read_text() == "mine"
    _no_staging(out)


@pytest.mark.slow
def test_hang_in_do_step_is_cut_by_the_stall_timeout(faulty_fmu, tmp_path, completed_result):
    out = _over_completed(completed_result, tmp_path)
    start = time.monotonic()
    proc, out = _run_fault(faulty_fmu, tmp_path, "hang", out=out, extra=("--stall-timeout", STALL_HANG))
    assert proc.returncode == 3, proc.stderr
    assert time.monotonic() - start < 100  # cut by the stall timeout, not the 120 s timeout
    assert f"the run hung during doStep at t = {T_BEFORE_FAULT} s" in proc.stderr
    assert "faulty FMU: " in proc.stderr  # the FMU announced the hang in its log
    metadata = _metadata(out)
    assert metadata["status"] == "hung"
    assert (metadata["failure"]["stage"], metadata["failure"]["time"], metadata["failure"]["signal"]) == (
        "simulation",
        T_BEFORE_FAULT,
        "SIGKILL",
    )
    frame = pd.read_csv(out / "timeseries.csv")
    assert frame["time"].iloc[-1] == pytest.approx(T_BEFORE_FAULT, abs=1e-12)
    _check_healthy_rows(frame)
    assert _metadata(out / "previous")["status"] == "completed"
    _no_staging(out)


@pytest.mark.slow
def test_hang_in_do_step_is_cut_by_the_timeout(faulty_fmu, tmp_path):
    fmu = faulty_fmu("hang", fault_time=FAULT_TIME)
    scenario = write_faulty_scenario(fmu, tmp_path / "s.toml", stop=STOP, step=STEP)
    proc = cosim(tmp_path, "run", str(scenario), "-o", "out", "-q", "--stall-timeout", "600", "--timeout", TIMEOUT_HANG)
    assert proc.returncode == 3, proc.stderr
    assert "the run passed its timeout during doStep at t = 0.99 s; killed" in proc.stderr
    assert _metadata(tmp_path / "out")["status"] == "timed out"


@pytest.mark.slow
def test_hang_in_instantiate_leaves_the_folder_as_it_was(faulty_fmu, tmp_path, completed_result):
    out = _over_completed(completed_result, tmp_path)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc, out = _run_fault(faulty_fmu, tmp_path, "hang_in_instantiate", out=out, extra=("--stall-timeout", STALL_HANG))
    assert proc.returncode == 3, proc.stderr
    assert "the run hung during set-up" in proc.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before  # exactly as it was
    assert not (out / "previous").exists()
    _no_staging(out)


def test_nan_outputs_name_the_signal_and_the_time(faulty_fmu, tmp_path):
    proc, out = _run_fault(faulty_fmu, tmp_path, "nan")
    assert proc.returncode == 3, proc.stderr
    assert "non-finite output at t = 1 s: d (FMU variable 'd') = nan" in proc.stderr
    metadata = _metadata(out)
    assert metadata["status"] == "failed" and metadata["failure"]["stage"] == "simulation"
    frame = pd.read_csv(out / "timeseries.csv")
    assert frame["time"].iloc[-1] == pytest.approx(T_BEFORE_FAULT, abs=1e-12)
    assert np.isfinite(frame[["time", "d", "theta", "d_dot", "theta_dot", "u"]].to_numpy()).all()  # no NaN row kept
    _check_healthy_rows(frame)


def test_warning_is_counted_and_recorded(faulty_fmu, tmp_path):
    proc, out = _run_fault(faulty_fmu, tmp_path, "warning")
    assert proc.returncode == 0, proc.stderr
    metadata = _metadata(out)
    assert metadata["status"] == "completed" and metadata["failure"] is None
    warnings = metadata["fmu_warnings"]
    assert warnings["count"] == 1
    (warning,) = warnings["kept"]
    assert warning["time"] == pytest.approx(T_BEFORE_FAULT)
    assert "returned Warning" in warning["message"] and "faulty FMU: warning in fmi2DoStep" in warning["message"]
    frame = pd.read_csv(out / "timeseries.csv")
    assert len(frame) == round(STOP / STEP) + 1
    _check_healthy_rows(frame)  # the values stay correct through the warning


@pytest.mark.parametrize("fmi_version", [2, pytest.param(3, marks=pytest.mark.slow)], ids=["fmi2", "fmi3"])
def test_discard_with_terminate_is_terminated_not_failed(faulty_fmu, tmp_path, completed_result, fmi_version):
    out = _over_completed(completed_result, tmp_path)
    proc, out = _run_fault(faulty_fmu, tmp_path, "discard", fmi_version=fmi_version, out=out)
    assert proc.returncode == 0, proc.stderr  # the model ended the run: not a failure
    assert "terminated by the FMU before its stop time" in proc.stderr
    metadata = _metadata(out)
    assert metadata["status"] == "terminated"
    assert metadata["failure"]["time"] == pytest.approx(T_BEFORE_FAULT)
    assert metadata["failure"]["reason"].startswith(f"terminated by the FMU at t = {T_BEFORE_FAULT} s")
    frame = pd.read_csv(out / "timeseries.csv")
    assert frame["time"].iloc[-1] == pytest.approx(T_BEFORE_FAULT, abs=1e-12)
    _check_healthy_rows(frame)
    assert _metadata(out / "previous")["status"] == "completed"  # not complete: the earlier result is kept


@pytest.mark.parametrize("mode", ["error", "fatal"])
def test_error_and_fatal_status(faulty_fmu, tmp_path, mode):
    proc, out = _run_fault(faulty_fmu, tmp_path, mode)
    assert proc.returncode == 3, proc.stderr
    assert f"doStep from t = {T_BEFORE_FAULT} s (h = 0.01 s) returned {mode.capitalize()}" in proc.stderr
    assert "faulty FMU: " in proc.stderr  # the FMU's log line is quoted
    _check_ended_at_the_fault(out, "failed")
    # "no FMI call after Fatal" is checked where the calls are traced: tests/fmi/test_fmi_status.py
    # (the FMU's "called after a Fatal status" line would come after this message is built)


@pytest.mark.parametrize("fmi_version", [2, pytest.param(3, marks=pytest.mark.slow)], ids=["fmi2", "fmi3"])
def test_crash_in_free_instance_keeps_the_complete_result(faulty_fmu, tmp_path, fmi_version):
    proc, out = _run_fault(faulty_fmu, tmp_path, "crash_in_free", fmi_version=fmi_version)
    assert proc.returncode == 0, proc.stderr
    assert "warning: the FMU crashed (SIGSEGV) while its instance was freed" in proc.stderr
    metadata = _metadata(out)
    assert metadata["status"] == "completed"  # every row was written and published before the free
    closing = metadata["closing_failure"]
    assert closing["signal"] == "SIGSEGV" and closing["stage"] == "freeing"
    assert any("SIGSEGV in fmi" in line and "FreeInstance" in line for line in closing["log_tail"])
    frame = pd.read_csv(out / "timeseries.csv")
    assert len(frame) == round(STOP / STEP) + 1
    _check_healthy_rows(frame)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["rmse_e_d"] > 0
    assert (out / "scenario.toml").exists() and (out / "report.html").exists()


# --------------------------------------------------------------------------- an FMU hostile to the runner


@pytest.mark.parametrize("fmi_version", [2, pytest.param(3, marks=pytest.mark.slow)], ids=["fmi2", "fmi3"])
def test_an_fmu_writing_into_the_runners_descriptors_fails_its_run_with_exit_3(
    faulty_fmu, tmp_path, completed_result, fmi_version
):
    """Mode write_fds writes into every pipe and memfd descriptor of its process at t = 0.99 s,
    then steps on (20 ms a step). Before: a JSONDecodeError traceback, exit 1, and a last_step of
    16842495 read from the overwritten progress cell."""
    out = _over_completed(completed_result, tmp_path)
    proc, out = _run_fault(faulty_fmu, tmp_path, "write_fds", fmi_version=fmi_version, out=out, slow_ms=20.0)
    assert proc.returncode == 3, proc.stderr
    assert "Traceback" not in proc.stderr
    assert (
        f"the FMU's process corrupted the runner's channel during doStep at t = {T_BEFORE_FAULT} s" in (proc.stderr)
        or "the FMU's process corrupted the runner's channel during doStep at t = 1." in proc.stderr
    )
    assert "(metadata.json says failed)" in proc.stderr
    metadata = _metadata(out)
    assert metadata["status"] == "failed"
    failure = metadata["failure"]
    assert failure["error_type"] == "corrupt" and failure["stage"] == "simulation"
    assert "corrupted the runner's channel" in failure["reason"]
    frame = pd.read_csv(out / "timeseries.csv")
    # the steps as they were: the cell's last step is a row streamed or about to be (never made up)
    assert round(T_BEFORE_FAULT / STEP) <= failure["last_step"] < round(STOP / STEP)
    assert len(frame) - 1 <= failure["last_step"] + 1
    assert frame["time"].iloc[-1] >= T_BEFORE_FAULT - 1e-12
    _check_healthy_rows(frame)
    assert _metadata(out / "previous")["status"] == "completed"
    _no_staging(out)


def test_a_process_the_fmu_forked_into_its_own_session_is_ended_and_reported(faulty_fmu, tmp_path):
    """Mode fork_setsid: at t = 0.99 s the FMU forks, the child calls setsid and forks a grandchild
    that sleeps 10 minutes. Before: that process outlived the "completed" run (the cosim helper
    finds every process carrying the test's environment tag)."""
    proc, out = _run_fault(faulty_fmu, tmp_path, "fork_setsid")
    assert proc.returncode == 0, proc.stderr
    assert "cosim run: warning: the FMU left 1 process running after its run: pid " in proc.stderr
    metadata = _metadata(out)
    assert metadata["status"] == "completed"
    strays = metadata["stray_processes"]
    assert strays["count"] == 1 and strays["processes"][0]["pid"] > 0
    assert strays["note"].endswith("; ended")
    assert len(pd.read_csv(out / "timeseries.csv")) == round(STOP / STEP) + 1


def test_an_open_loop_simulation_whose_fmu_forked_says_so(faulty_fmu, tmp_path):
    """cosim simulate with mode fork_setsid: the process the FMU left is ended (the cosim helper
    finds none carrying the test's tag) and the user is told. Before: ended, but not a word."""
    fmu = faulty_fmu("fork_setsid", fault_time=FAULT_TIME)
    proc = cosim(
        tmp_path, "simulate", str(fmu), "--stop-time", str(STOP), "--step", str(STEP), "--output-file", "rows.csv"
    )
    assert proc.returncode == 0, proc.stderr
    assert "cosim simulate: warning: the FMU left 1 process running after its run: pid " in proc.stderr
    assert proc.stderr.rstrip().endswith("; ended")
    assert len(pd.read_csv(tmp_path / "rows.csv")) == round(STOP / STEP) + 1


def test_an_open_loop_simulation_whose_fmu_crashes_while_freed_is_complete_as_in_cosim_run(faulty_fmu, tmp_path):
    """Mode crash_in_free with cosim simulate: every row was written before fmi2FreeInstance
    crashed, so the file is written whole (exit 0) with a warning, as cosim run and a sweep
    take it. Before: exit 3, "crashed during doStep at t = 2.0 s", the rows in a .partial.csv."""
    fmu = faulty_fmu("crash_in_free")
    proc = cosim(
        tmp_path, "simulate", str(fmu), "--stop-time", str(STOP), "--step", str(STEP), "--output-file", "rows.csv"
    )
    assert proc.returncode == 0, proc.stderr
    assert (
        "cosim simulate: warning: the FMU crashed (SIGSEGV) while its instance was freed "
        "(fmi2FreeInstance / fmi3FreeInstance), after the results were written; the rows are complete"
    ) in proc.stderr
    frame = pd.read_csv(tmp_path / "rows.csv")
    assert len(frame) == round(STOP / STEP) + 1 and frame["time"].iloc[-1] == pytest.approx(STOP, abs=1e-12)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "tmpdir") == ["rows.csv"]  # no .partial.csv, staging


def test_a_chdir_of_the_fmu_without_isolation_leaves_the_result_whole_in_its_folder(faulty_fmu, tmp_path):
    """Mode chdir: at t = 0.99 s the FMU changes the working directory to its resources folder.
    Before: with a relative -o the staging folder was looked for under the new directory (its
    files split between two folders, or lost with the extraction folder)."""
    fmu = faulty_fmu("chdir", fault_time=FAULT_TIME)
    scenario = write_faulty_scenario(fmu, tmp_path / "s.toml", stop=STOP, step=STEP)
    proc = cosim(tmp_path, "run", str(scenario), "-o", "out", "-q", "--no-isolation")
    assert proc.returncode == 0, proc.stderr
    assert "faulty FMU: changed the working directory to" in proc.stderr or proc.stderr == ""
    out = tmp_path / "out"
    metadata = _metadata(out)
    assert metadata["status"] == "completed"
    assert sorted(metadata["files"]) == sorted(p.name for p in out.iterdir() if p.is_file())
    assert {"timeseries.csv", "summary.json", "scenario.toml", "metadata.json"} <= set(metadata["files"])
    assert len(pd.read_csv(out / "timeseries.csv")) == round(STOP / STEP) + 1
    _no_staging(out)


# --------------------------------------------------------------------------- a shared result folder


def test_a_second_run_into_a_folder_being_written_is_refused_naming_the_first(faulty_fmu, tmp_path):
    """The first run steps 50 ms a doStep (mode slow from t = 0): about 10 s, the second starts
    once the first has begun. Before: both runs exited 0 with "results written to DIR/", and
    one result was lost without a word."""
    fmu = faulty_fmu("slow", fault_time=0.0, slow_ms=50.0)
    scenario = write_faulty_scenario(fmu, tmp_path / "s.toml", stop=STOP, step=STEP)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    first = subprocess.Popen(
        [sys.executable, "-m", "cosim", "run", str(scenario), "-o", str(out), "-q"],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not list(out.glob(".partial-*/metadata.json")):
        assert first.poll() is None and time.monotonic() < deadline, "the first run never began"
        time.sleep(0.05)
    second_dir = tmp_path / "second"
    second_dir.mkdir()
    second = cosim(second_dir, "run", str(scenario), "-o", str(out), "-q")
    stdout, stderr = first.communicate(timeout=120)
    assert second.returncode == 2, second.stderr
    assert f"result folder {out}: another run is writing into it (process {first.pid} (" in second.stderr
    assert "cosim run" in second.stderr.split("another run is writing into it", 1)[1]
    assert first.returncode == 0, stderr
    assert f"results written to {out}/" in stdout
    assert _metadata(out)["status"] == "completed"
    assert len(pd.read_csv(out / "timeseries.csv")) == round(STOP / STEP) + 1
    _no_staging(out)


def test_a_staging_folder_a_killed_run_left_is_removed_by_the_next_run_saying_so(faulty_fmu, tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / "out" / f".partial-{int(dead.stdout)}-18a2b3c"
    stale.mkdir(parents=True)
    (stale / "metadata.json").write_text('{"status": "running"}')
    (stale / "timeseries.csv").write_text("time\n0.0\n")
    proc, out = _run_fault(faulty_fmu, tmp_path, "none")
    assert proc.returncode == 0, proc.stderr
    assert f"warning: removed {stale}, the staging folder of a run that was killed" in proc.stderr
    assert not stale.exists() and _metadata(out)["status"] == "completed"


# --------------------------------------------------------------------------- hostile archives


ARCHIVE_CASES = {
    # kind: (sizes, words of the message)
    "zip_bomb": ({}, ["'resources/zeros_0.bin' expands", "(1.0 MiB)), more than the cap of 200:1"]),
    "high_ratio": ({}, ["'resources/zeros.bin' expands", "(1.0 MiB)), more than the cap of 200:1"]),
    "many_entries": ({"entries": 10_001}, ["10006 zip entries, more than the cap of 10000"]),
    "symlink": ({}, ["resources/link"]),
    "duplicate_names": ({}, ["modelDescription.xml"]),
    "repeated_different": ({}, ["'extra/readme.txt' appears more than once (2 times) with different contents"]),
    "case_collision": ({}, ["resources/Note.txt", "resources/note.txt"]),
    "backslash_name": ({}, ["'resources\\\\note.txt' has a backslash"]),  # quoted with repr()
    "path_traversal": ({}, ["../outside.txt"]),
    "not_a_zip": ({}, ["not a zip"]),
    "garbage_binary": ({}, ["invalid ELF header"]),
    # before: "list index out of range", no element named
    "bad_model_structure": ({}, ['<ModelStructure><Outputs><Unknown index="99">', "1 to 10"]),
}


def _scenario_with_fmu(fmu: Path, tmp_path: Path) -> Path:
    return write_faulty_scenario(fmu, tmp_path / "s.toml", stop=STOP, step=STEP)


def _check_archive_refusal(
    kind: str, code: int, stderr: str, archive: Path, out: Path, before: dict, tmp_path: Path
) -> None:
    assert code == 2, stderr
    assert "Traceback" not in stderr
    for word in ARCHIVE_CASES[kind][1]:
        assert word in stderr, stderr
    assert archive.name in stderr
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before  # exactly as it was
    assert not (out / "previous").exists()
    _no_staging(out)
    assert not (tmp_path / "outside.txt").exists() and not (tmp_path.parent / "outside.txt").exists()


@pytest.mark.parametrize("kind", list(ARCHIVE_CASES))
def test_hostile_archive_is_refused_before_anything_runs(kind, tmp_path, completed_result, monkeypatch, capsys):
    """In the tool's own process (``--no-isolation``): the archive checks are the same code, and fast."""
    import tempfile

    import cosim.cli.parser

    sizes, _ = ARCHIVE_CASES[kind]
    archive = make_archive(kind, tmp_path / "archives", **sizes)
    out = _over_completed(completed_result, tmp_path)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    scenario = _scenario_with_fmu(archive, tmp_path)
    tmpdir = tmp_path / "tmpdir"
    tmpdir.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmpdir))
    monkeypatch.chdir(tmp_path)  # a relative -o, the README's own form
    code = cosim.cli.parser.main(["run", str(scenario), "-o", "out", "-q", "--no-isolation"])
    assert Path.cwd() == tmp_path  # the working directory restored after a failed load
    _check_archive_refusal(kind, code, capsys.readouterr().err, archive, out, before, tmp_path)
    assert list(tmpdir.iterdir()) == []


@pytest.mark.parametrize("kind", ["garbage_binary", "not_a_zip", "symlink"])
def test_hostile_archive_in_an_isolated_run(kind, tmp_path, completed_result):
    """The default, isolated ``cosim run`` with a relative -o: the child's refusal is the same exit 2 and message."""
    archive = make_archive(kind, tmp_path / "archives", **ARCHIVE_CASES[kind][0])
    out = _over_completed(completed_result, tmp_path)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc = cosim(tmp_path, "run", str(_scenario_with_fmu(archive, tmp_path)), "-o", "out", "-q")
    _check_archive_refusal(kind, proc.returncode, proc.stderr, archive, out, before, tmp_path)


def test_large_total_is_refused_by_the_size_cap(tmp_path):
    """The production cap (2 GiB) is not reachable in a test through the CLI; the API takes a lower one."""
    from cosim.errors import FmuError
    from cosim.fmi import ArchiveLimits, inspect_fmu

    archive = make_archive("large_total", tmp_path, entry_size=3 << 20)
    with pytest.raises(FmuError) as caught:
        inspect_fmu(archive, limits=ArchiveLimits(max_uncompressed_bytes=2 << 20))
    message = str(caught.value)
    assert archive.name in message and "ArchiveLimits.max_uncompressed_bytes" in message
    assert "2.0 MiB" in message or "2 MiB" in message


# --------------------------------------------------------------------------- a comparison with one crashing cell


@pytest.mark.slow
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_compare_with_one_crashing_cell(faulty_fmu, tmp_path, jobs):
    healthy = write_faulty_scenario(faulty_fmu("none"), tmp_path / "healthy.toml", stop=STOP, step=STEP)
    crashing = write_faulty_scenario(
        faulty_fmu("crash", fault_time=FAULT_TIME), tmp_path / "crashing.toml", stop=STOP, step=STEP
    )
    text = crashing.read_text().replace('name = "faulty-plant"', 'name = "crashing"')
    crashing.write_text(text)
    # No study figures (they were three quarters of the case's time): they are drawn in the
    # parent after every cell from the rows each cell kept, and a crashed cell keeps its rows
    # as a cell failed midway does, whose figures tests/study/test_study.py draws
    # (test_runs_failing_midway_keep_their_metrics_and_reason).
    proc = cosim(
        tmp_path,
        "compare",
        str(healthy),
        str(crashing),
        "-o",
        "study",
        "--jobs",
        jobs,
        "--methods",
        "lqr",
        "--stall-timeout",
        "20",
        "--no-figures",
        timeout=300,
    )
    table = pd.read_csv(tmp_path / "study" / "comparison.csv")
    statuses = dict(zip(table["scenario"], table["status"], strict=True))
    assert statuses == {"faulty-plant": "completed", "crashing": "failed"}, (proc.stderr, table.to_string())
    failure = table.loc[table["scenario"] == "crashing", "failure"].iloc[0]
    assert "the FMU crashed (SIGSEGV) during doStep at t = 0.99 s" in failure
    assert proc.returncode == 0, proc.stderr  # the study completed; its failed row says what failed
    assert "1 failed" in proc.stdout


@pytest.mark.slow
@pytest.mark.parametrize(
    "jobs", [("1",), ("2",), ("2", "--no-isolation")], ids=["jobs1", "jobs2", "jobs2-no-isolation"]
)
def test_sigterm_of_compare_leaves_the_hung_cell_interrupted_and_no_staging(faulty_fmu, tmp_path, jobs):
    """SIGTERM while one cell hangs in doStep: no process left (a pool's worker of --no-isolation
    included), the cell's rows published as interrupted."""
    import signal

    hanging = write_faulty_scenario(
        faulty_fmu("hang", fault_time=FAULT_TIME), tmp_path / "hanging.toml", stop=STOP, step=STEP
    )
    hanging.write_text(hanging.read_text().replace('name = "faulty-plant"', 'name = "hanging"'))
    tag = uuid.uuid4().hex
    env = dict(os.environ, COSIM_FAULT_CASE=tag, TMPDIR=str(tmp_path / "tmpdir"))
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    (tmp_path / "tmpdir").mkdir()
    args = ["compare", str(hanging), "-o", "study", "--jobs", *jobs, "--methods", "lqr", "--stall-timeout", "600"]
    proc = subprocess.Popen([sys.executable, "-m", "cosim", *args], cwd=tmp_path, env=env, stderr=subprocess.PIPE)
    cell = tmp_path / "study" / "hanging" / "lqr"
    deadline = time.monotonic() + 120
    while not any(len(p.read_bytes().splitlines()) > 1 for p in cell.glob(".partial-*/timeseries.csv")):
        assert proc.poll() is None and time.monotonic() < deadline, "the hung cell never streamed its rows"
        time.sleep(0.2)
    time.sleep(1.0)  # in the busy loop of the faulty doStep by now
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    deadline = time.monotonic() + 5
    while _tagged_processes(tag) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _tagged_processes(tag) == [], "a child of the study outlived it"
    assert list((tmp_path / "tmpdir").iterdir()) == []
    _no_staging(cell)
    _check_ended_at_the_fault(cell, "interrupted")


def test_an_open_loop_simulation_that_crashes_keeps_the_rows_up_to_the_crash(faulty_fmu, tmp_path):
    """Mode crash at t = 1 s with cosim simulate: the doStep from t = 0.99 s crashes, and the
    rows t = 0, 0.01, ..., 0.99 (100, written before that step, as cosim run's CSV has them)
    are in rows.partial.csv, as the message says. Before: held in memory and lost."""
    fmu = faulty_fmu("crash", fault_time=FAULT_TIME)
    proc = cosim(
        tmp_path, "simulate", str(fmu), "--stop-time", str(STOP), "--step", str(STEP), "--output-file", "rows.csv"
    )
    assert proc.returncode == 3, proc.stderr
    kept = tmp_path / "rows.partial.csv"
    assert f"the 100 rows up to then are in {kept}" in proc.stderr
    frame = pd.read_csv(kept)
    assert len(frame) == 100 and frame["time"].iloc[-1] == pytest.approx(0.99, abs=1e-12)
    assert not (tmp_path / "rows.csv").exists()
