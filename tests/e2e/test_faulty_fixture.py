"""Tests of the fault-case fixture itself: each fault mode of FaultyPlant does what it
claims when the FMU is driven by fmpy in a child process (tests/fixtures/faults/probe.py), the
healthy part equals an independent solution of the model (scipy's solve_ivp at tight
tolerance), and each hostile archive is what it claims when read with zipfile.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import re
import signal
import stat
import subprocess
import sys
import time
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from faults.build import build_library
from faults.fixtures import (
    ARCHIVE_KINDS,
    FAULT_MODES,
    FAULTS_BUILD_DIR,
    analytic_states,
    build_faulty_fmu,
    make_archive,
    write_faulty_scenario,
)
from scipy.integrate import solve_ivp

FMI_VERSIONS = (2, 3)
STOP, STEP, FAULT_TIME = 0.5, 0.01, 0.25
X0 = {"d": 0.1, "theta": 0.2, "d_dot": -0.3, "theta_dot": 0.4}  # the states' start values
INPUTS = {"u": 0.5, "F_dist": 0.25, "tau_dist": -0.125}
STATUS = {"ok": 0, "warning": 1, "discard": 2, "error": 3, "fatal": 4}


def reference_solution(times: np.ndarray) -> np.ndarray:
    """The model d_ddot = u + F_dist, theta_ddot = -theta - u + tau_dist integrated by
    scipy (not the closed form the FMU uses)."""
    u, f, tau = INPUTS["u"], INPUTS["F_dist"], INPUTS["tau_dist"]

    def rhs(_t, x):
        return [x[2], x[3], u + f, -x[1] - u + tau]

    solution = solve_ivp(
        rhs, (0.0, float(times[-1])), list(X0.values()), t_eval=times, method="DOP853", rtol=1e-13, atol=1e-14
    )
    return solution.y.T


def healthy_rows(run) -> tuple[np.ndarray, np.ndarray]:
    rows = run.of("row")
    return np.array([r["t"] for r in rows]), np.array([r["y"] for r in rows], dtype=float)


def assert_healthy(times: np.ndarray, values: np.ndarray) -> None:
    assert len(times) > 0
    np.testing.assert_allclose(values, reference_solution(times), rtol=0, atol=1e-9)


FINITE_MODES = ("none", "crash", "abort", "nan", "warning", "discard", "error", "fatal", "crash_in_free")
SLOW_MS = 150.0


@pytest.fixture(scope="module")
def runs(run_probes):
    """Every probe run of the modes that end by themselves, for both FMI versions:
    ``runs[(case, version)]``; those that kill their process each run in a process of
    its own, the others share one."""
    cases = {}
    for version in FMI_VERSIONS:
        for mode in FINITE_MODES:
            cases[(mode, version)] = {
                "fmu": build_faulty_fmu(mode, fault_time=FAULT_TIME, fmi_version=version),
                "stop": STOP,
                "step": STEP,
                "reals": {**X0, **INPUTS},
                "isolated": mode in ("crash", "abort", "crash_in_free"),
            }
        cases[("after_fatal", version)] = {
            "fmu": build_faulty_fmu("fatal", fault_time=FAULT_TIME, fmi_version=version),
            "stop": STOP,
            "step": STEP,
            "call_after_fatal": True,
        }
        cases[("slow", version)] = {
            "fmu": build_faulty_fmu("slow", fault_time=FAULT_TIME, slow_ms=SLOW_MS, fmi_version=version),
            "stop": FAULT_TIME + 2 * STEP,
            "step": STEP,
            "reals": {**X0, **INPUTS},
        }
        cases[("override", version)] = {
            "fmu": build_faulty_fmu("none", fmi_version=version),
            "stop": STOP,
            "step": STEP,
            "reals": {**X0, "fault_time": 0.1},
            "integers": {"fault_mode": FAULT_MODES.index("error")},
        }
    return run_probes(cases)


def read_events_until(process: subprocess.Popen, predicate, *, timeout: float = 60.0) -> list[dict]:
    """Read the probe's JSON lines until one satisfies ``predicate`` (or fail)."""
    events = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        event = json.loads(line)
        events.append(event)
        if predicate(event):
            return events
    pytest.fail(f"the probe ended or timed out before the expected event; events: {events[-5:]}")


def cpu_ticks(pid: int) -> int:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


# --------------------------------------------------------------------- the FMU


def test_fault_modes_are_the_codes_of_the_c_source():
    # the Python table against the C side the FMU runs: the enum's codes and its name table
    header = (Path(__file__).resolve().parents[1] / "fixtures" / "faults" / "faulty_core.h").read_text()
    codes = {name.lower(): int(code) for name, code in re.findall(r"MODE_(\w+) = (\d+)", header)}
    names = re.findall(r'"(\w+)"', header[header.index("MODE_NAMES[N_MODES]") :].split("};")[0])
    assert list(FAULT_MODES) == names
    assert {mode: FAULT_MODES.index(mode) for mode in FAULT_MODES} == codes


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_healthy_fmu_validates_and_exports_only_the_fmi_api(version):
    from fmpy.validation import validate_fmu

    fmu = build_faulty_fmu("none", fmi_version=version)
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as archive:
        library = next(n for n in archive.namelist() if n.endswith(".so"))
        text = archive.read("resources/fault.txt").decode()
    assert library == ("binaries/linux64/FaultyPlant.so" if version == 2 else "binaries/x86_64-linux/FaultyPlant.so")
    assert "mode = none" in text
    library = build_library(version, FAULTS_BUILD_DIR)
    listing = subprocess.run(
        ["nm", "-D", "--defined-only", str(library)], capture_output=True, text=True, check=True
    ).stdout
    names = [line.split()[-1] for line in listing.splitlines() if line.strip()]
    assert f"fmi{version}DoStep" in names and f"fmi{version}FreeInstance" in names
    assert all(n.startswith(f"fmi{version}") for n in names), names


def test_builds_are_cached_by_settings():
    first = build_faulty_fmu("crash", fault_time=0.5)
    assert build_faulty_fmu("crash", fault_time=0.5) == first
    other = build_faulty_fmu("crash", fault_time=0.75)
    assert other != first
    with zipfile.ZipFile(other) as archive:
        assert "fault_time = 0.75" in archive.read("resources/fault.txt").decode()


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_none_equals_the_model_solution_and_frees_cleanly(runs, version):
    run = runs[("none", version)]
    assert run.returncode == 0, run.stderr
    times, values = healthy_rows(run)
    assert len(times) == round(STOP / STEP)
    assert_healthy(times, values)
    # the fixture's closed form agrees with the independent solution too
    np.testing.assert_allclose(analytic_states(times, x0=list(X0.values()), **INPUTS), values, rtol=0, atol=1e-12)
    assert [e["event"] for e in run.events[-3:]] == ["free", "freed", "done"]


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("mode, signal_number", [("crash", signal.SIGSEGV), ("abort", signal.SIGABRT)])
def test_crash_and_abort_kill_the_process_in_do_step_at_fault_time(runs, version, mode, signal_number):
    run = runs[(mode, version)]
    assert run.returncode == -signal_number
    times, values = healthy_rows(run)
    assert_healthy(times, values)
    assert times[-1] == pytest.approx(FAULT_TIME - STEP)  # the step reaching fault_time never ended
    assert run.events[-1]["event"] == "log"
    assert run.events[-1]["message"].startswith("faulty FMU: ")
    assert ("SIGSEGV" if mode == "crash" else "abort()") in run.events[-1]["message"]


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_nan_outputs_from_fault_time_on(runs, version):
    run = runs[("nan", version)]
    assert run.returncode == 0, run.stderr
    times, values = healthy_rows(run)
    before = times < FAULT_TIME - 1e-9
    assert before.sum() == round(FAULT_TIME / STEP) - 1 and (~before).sum() > 0
    assert_healthy(times[before], values[before])
    assert np.isnan(values[~before]).all()
    assert all(r["status"] == 0 for r in run.of("row"))
    assert any("NaN" in m for m in run.logs())


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_warning_once_with_a_log_message_and_fine_values(runs, version):
    run = runs[("warning", version)]
    assert run.returncode == 0, run.stderr
    times, values = healthy_rows(run)
    assert len(times) == round(STOP / STEP)
    assert_healthy(times, values)
    warned = [r["t"] for r in run.of("row") if r["status"] == STATUS["warning"]]
    assert warned == [pytest.approx(FAULT_TIME)]
    assert [m for m in run.logs() if m.startswith("faulty FMU: warning")]


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_discard_asks_to_terminate_at_the_last_successful_time(runs, version):
    run = runs[("discard", version)]
    assert run.returncode == 0, run.stderr
    times, values = healthy_rows(run)
    assert_healthy(times, values)
    (status,) = run.of("status")
    assert status["status"] == STATUS["discard"]
    assert status["terminated"] is True
    assert status["last_successful_time"] == pytest.approx(times[-1], abs=1e-12)
    assert times[-1] == pytest.approx(FAULT_TIME - STEP)
    assert run.of("freed")


@pytest.mark.parametrize("version", FMI_VERSIONS)
@pytest.mark.parametrize("mode", ["error", "fatal"])
def test_error_and_fatal_statuses(runs, version, mode):
    run = runs[(mode, version)]
    assert run.returncode == 0, run.stderr
    times, values = healthy_rows(run)
    assert_healthy(times, values)
    (status,) = run.of("status")
    assert status["status"] == STATUS[mode]
    assert status["t"] == pytest.approx(FAULT_TIME - STEP)
    assert any(m.startswith((f"faulty FMU: {mode}", "faulty FMU: fatal")) for m in run.logs())
    # the probe calls nothing after Fatal, and the FMU would have said so
    assert not any("after a Fatal" in m for m in run.logs())
    assert bool(run.of("freed")) is (mode == "error")


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_calls_after_fatal_are_logged(runs, version):
    """The FMU notices an importer that calls it after Fatal (what issue 14 forbids)."""
    run = runs[("after_fatal", version)]
    assert run.returncode == 0, run.stderr
    late = [m for m in run.logs() if "called after a Fatal status" in m]
    assert any(f"fmi{version}Terminate" in m for m in late) and any(f"fmi{version}FreeInstance" in m for m in late)


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_crash_in_free_only_at_free(runs, version):
    run = runs[("crash_in_free", version)]
    assert run.returncode == -signal.SIGSEGV
    times, values = healthy_rows(run)
    assert len(times) == round(STOP / STEP)
    assert_healthy(times, values)
    assert [e["event"] for e in run.events[-2:]] == ["free", "log"]
    assert f"fmi{version}FreeInstance" in run.events[-1]["message"]


@pytest.fixture(scope="module")
def hangs(start_probe_module):
    """Both hang modes for both versions, started at once and watched together for 1 s:
    ``hangs[(mode, version)] = {"events", "alive", "busy", "returncode"}``. The do-step
    hangs are sent SIGINT first (Python's handler cannot run while the C loop spins)."""
    watched = {}
    for version in FMI_VERSIONS:
        for mode in ("hang", "hang_in_instantiate"):
            fmu = build_faulty_fmu(mode, fault_time=FAULT_TIME, fmi_version=version)
            watched[(mode, version)] = {"process": start_probe_module(fmu, stop=STOP, step=STEP, reals=X0)}
    for entry in watched.values():
        entry["events"] = read_events_until(
            entry["process"], lambda e: e["event"] == "log" and "hanging" in e["message"]
        )
        entry["ticks"] = cpu_ticks(entry["process"].pid)
    for (mode, _version), entry in watched.items():
        if mode == "hang":
            entry["process"].send_signal(signal.SIGINT)
    time.sleep(1.0)
    for entry in watched.values():
        process = entry.pop("process")
        entry["alive"] = process.poll() is None
        entry["busy"] = entry["alive"] and cpu_ticks(process.pid) > entry.pop("ticks")
        process.kill()
        entry["returncode"] = process.wait(timeout=10)
    return watched


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_hang_busy_loops_in_do_step_and_ignores_sigint(hangs, version):
    entry = hangs[("hang", version)]
    events = entry["events"]
    assert events[-2]["event"] == "step" and events[-2]["t"] == pytest.approx(FAULT_TIME - STEP)
    assert f"hanging in fmi{version}DoStep" in events[-1]["message"]
    assert entry["alive"] and entry["busy"]  # still running, on the CPU, not asleep
    assert entry["returncode"] == -signal.SIGKILL


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_hang_in_instantiate(hangs, version):
    entry = hangs[("hang_in_instantiate", version)]
    assert [e["event"] for e in entry["events"]] == ["instantiate", "log"]
    assert f"hanging in fmi{version}Instantiate" in entry["events"][-1]["message"]
    assert entry["alive"] and entry["busy"]
    assert entry["returncode"] == -signal.SIGKILL


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_slow_sleeps_in_each_step_from_fault_time(runs, version):
    run = runs[("slow", version)]
    assert run.returncode == 0, run.stderr
    times, values = healthy_rows(run)
    assert_healthy(times, values)
    steps, rows = run.of("step"), run.of("row")
    durations = [row["wall"] - step["wall"] for step, row in zip(steps, rows, strict=True)]
    slow = [d for d, s in zip(durations, steps, strict=True) if s["t"] + STEP >= FAULT_TIME - 1e-9]
    assert len(slow) == 3 and min(slow) >= SLOW_MS / 1000


@pytest.mark.parametrize("version", FMI_VERSIONS)
def test_parameters_override_the_resource_file(runs, version):
    run = runs[("override", version)]
    (status,) = run.of("status")
    assert status["status"] == STATUS["error"] and status["t"] == pytest.approx(0.1 - STEP)


# -------------------------------------------------------------------- archives


def test_every_archive_kind_is_what_it_claims(tmp_path):
    made = {kind: make_archive(kind, tmp_path / kind, entry_size=64 * 1024, entries=40) for kind in ARCHIVE_KINDS}
    assert not zipfile.is_zipfile(made["not_a_zip"])
    for kind, path in made.items():
        if kind == "not_a_zip":
            continue
        with zipfile.ZipFile(path) as archive:
            infos = archive.infolist()
            names = [i.filename for i in infos]
            assert "modelDescription.xml" in names and any(n.endswith("FaultyPlant.so") for n in names), kind
            if kind == "zip_bomb":
                zeros = [i for i in infos if i.filename.startswith("resources/zeros_")]
                assert len(zeros) == 40 and sum(i.file_size for i in zeros) == 40 * 64 * 1024
                assert sum(i.file_size for i in zeros) > 100 * sum(i.compress_size for i in zeros)
            elif kind == "high_ratio":
                (entry,) = [i for i in infos if i.filename == "resources/zeros.bin"]
                assert entry.file_size == 64 * 1024 and entry.file_size > 100 * entry.compress_size
            elif kind == "large_total":
                (entry,) = [i for i in infos if i.filename == "resources/noise.bin"]
                assert entry.compress_type == zipfile.ZIP_STORED and entry.compress_size == entry.file_size == 64 * 1024
            elif kind == "many_entries":
                assert sum(n.startswith("resources/many/") for n in names) == 40
            elif kind == "symlink":
                (entry,) = [i for i in infos if i.filename == "resources/link"]
                assert stat.S_ISLNK(entry.external_attr >> 16)
                assert archive.read(entry) == b"/etc/passwd"
            elif kind == "duplicate_names":
                duplicates = [i for i in infos if i.filename == "modelDescription.xml"]
                assert len(duplicates) == 2
                guids = [archive.open(i).read().decode().split('guid="')[1].split('"')[0] for i in duplicates]
                assert guids[0] != guids[1]
            elif kind in ("repeated_identical", "repeated_different"):
                copies = [archive.read(i) for i in infos if i.filename == "extra/readme.txt"]
                assert len(copies) == 2 and (copies[0] == copies[1]) == (kind == "repeated_identical")
            elif kind == "case_collision":
                lowered = [n.lower() for n in names]
                assert lowered.count("resources/note.txt") == 2 and len(set(names)) == len(names)
            elif kind == "backslash_name":
                assert "resources\\note.txt" in names
            elif kind == "path_traversal":
                assert "../outside.txt" in names
            elif kind == "garbage_binary":
                library = next(n for n in names if n.endswith(".so"))
                data = archive.read(library)
                assert not data.startswith(b"\x7fELF")
                extracted = tmp_path / "garbage" / "FaultyPlant.so"
                extracted.parent.mkdir()
                extracted.write_bytes(data)
                with pytest.raises(OSError, match="invalid ELF header"):
                    ctypes.CDLL(str(extracted))
            elif kind == "bad_model_structure":
                description = archive.read("modelDescription.xml").decode()
                outputs = description.split("<Outputs>", 1)[1].split("</Outputs>", 1)[0]
                assert '<Unknown index="99"/>' in outputs and description.count("<ScalarVariable ") == 10
            else:
                pytest.fail(f"kind {kind} not checked")


def test_archive_sizes_default_to_a_mebibyte_bomb(tmp_path):
    path = make_archive("zip_bomb", tmp_path)
    with zipfile.ZipFile(path) as archive:
        zeros = [i for i in archive.infolist() if i.filename.startswith("resources/zeros_")]
    assert len(zeros) == 8 and all(i.file_size == 1 << 20 for i in zeros)
    assert path.stat().st_size < 200 * 1024


# ------------------------------------------------------------- scenario helper


def test_scenario_helper_points_at_the_fmu_and_loads(tmp_path):
    from cosim.scenario import load_scenario

    fmu = build_faulty_fmu("none")
    path = write_faulty_scenario(fmu, tmp_path / "s.toml", stop=2.0, step=0.02)
    raw = tomllib.loads(path.read_text())
    assert raw["plant"]["fmu"] == str(fmu.resolve()) and Path(raw["plant"]["mapping"]).is_absolute()
    scenario = load_scenario(path)
    assert scenario.simulation.stop == 2.0 and scenario.simulation.step == 0.02
    assert Path(scenario.plant.fmu) == fmu.resolve()
    assert scenario.design.source == "matrices"
    # the initial state goes to the start values of the state outputs (the identity mapping)
    assert scenario.plant.start_values() == {"d": 0.1, "theta": 0.05, "d_dot": 0.0, "theta_dot": 0.0}


@pytest.mark.slow
def test_healthy_faulty_plant_runs_to_completion_in_cosim(tmp_path):
    fmu = build_faulty_fmu("none")
    scenario = write_faulty_scenario(fmu, tmp_path / "s.toml", stop=1.0, step=0.01)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    completed = subprocess.run(
        [sys.executable, "-m", "cosim.cli.parser", "run", str(scenario), "-o", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=False,
    )
    assert completed.returncode == 0, completed.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["rows"] == 101
    assert math.isfinite(summary["rmse_e_d"])
