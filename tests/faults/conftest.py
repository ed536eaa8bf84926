"""Fixtures of the fault-case fixture's own tests: the probe, which drives an FMU with
fmpy in a child process (tests/faults/probe.py), so a crash or a hang ends only the child.

The fixtures other tests use (``faulty_fmu``, ``faulty_fmu_path``, ``fault_archive``,
``faulty_scenario``, ``faulty_mapping_path``) live in ``faults/fixtures.py`` and reach
every test module through ``tests/conftest.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

PROBE = Path(__file__).resolve().parent / "probe.py"


@dataclass
class ProbeRun:
    """A finished probe: its exit code, its JSON events and its stderr."""

    returncode: int
    events: list[dict] = field(default_factory=list)
    stderr: str = ""

    def of(self, kind: str) -> list[dict]:
        return [e for e in self.events if e["event"] == kind]

    def logs(self) -> list[str]:
        return [e["message"] for e in self.of("log")]


def probe_command(
    fmu: Path,
    *,
    stop: float,
    step: float,
    reals: dict | None = None,
    integers: dict | None = None,
    call_after_fatal: bool = False,
) -> list[str]:
    command = [sys.executable, str(PROBE), str(fmu), "--stop", repr(stop), "--step", repr(step)]
    if call_after_fatal:
        command.append("--call-after-fatal")
    for name, value in (reals or {}).items():
        command += ["--start", f"{name}={value!r}"]
    for name, value in (integers or {}).items():
        command += ["--integer", f"{name}={value}"]
    return command


def parse_events(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


@pytest.fixture
def run_probe():
    """``run_probe(fmu, *, stop=2.0, step=0.01, reals=None, integers=None, call_after_fatal=False,
    timeout=60) -> ProbeRun`` for modes that end by themselves (a hang would fail the test
    at ``timeout``)."""

    def run(
        fmu: Path,
        *,
        stop: float = 2.0,
        step: float = 0.01,
        reals: dict | None = None,
        integers: dict | None = None,
        call_after_fatal: bool = False,
        timeout: float = 60.0,
    ) -> ProbeRun:
        command = probe_command(
            fmu, stop=stop, step=step, reals=reals, integers=integers, call_after_fatal=call_after_fatal
        )
        completed = subprocess.run(command, capture_output=True, text=True, timeout=timeout, check=False)
        return ProbeRun(completed.returncode, parse_events(completed.stdout), completed.stderr)

    return run


@pytest.fixture(scope="session")
def run_probes(tmp_path_factory):
    """``run_probes({key: {"fmu": path, "isolated": bool, **probe options}}, timeout=120)
    -> {key: ProbeRun}``: each ``isolated`` case (one that may kill its process) in a
    process of its own, the others one after the other in one shared process, all the
    processes at once (an interpreter start-up with fmpy costs more than a run)."""

    def run(cases: dict, *, timeout: float = 120.0) -> dict:
        folder = tmp_path_factory.mktemp("probe-cases")
        groups: list[list] = [[]]
        for key, case in cases.items():
            if case.get("isolated"):
                groups.append([key])
            else:
                groups[0].append(key)
        processes = []
        for index, keys in enumerate(g for g in groups if g):
            spec = []
            for key in keys:
                case = {k: v for k, v in cases[key].items() if k != "isolated"}
                spec.append({**case, "fmu": str(case["fmu"]), "case": repr(key)})
            path = folder / f"cases-{index}.json"
            path.write_text(json.dumps(spec))
            command = [sys.executable, str(PROBE), "--cases", str(path)]
            processes.append(
                (keys, subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
            )
        results = {}
        try:
            for keys, process in processes:
                stdout, stderr = process.communicate(timeout=timeout)
                events = parse_events(stdout)
                for key in keys:
                    # a process's exit code belongs to the case it ended in: its last
                    results[key] = ProbeRun(
                        process.returncode if key == keys[-1] else 0,
                        [e for e in events if e.get("case") == repr(key)],
                        stderr,
                    )
                assert len(keys) == 1 or process.returncode == 0, (keys, process.returncode, stderr)
        finally:
            for _keys, process in processes:
                if process.poll() is None:
                    process.kill()
                    process.communicate()
        return results

    return run


def _starter():
    started: list[subprocess.Popen] = []

    def start(
        fmu: Path, *, stop: float = 2.0, step: float = 0.01, reals: dict | None = None, integers: dict | None = None
    ) -> subprocess.Popen:
        process = subprocess.Popen(
            probe_command(fmu, stop=stop, step=step, reals=reals, integers=integers),
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        started.append(process)
        return process

    def stop_all() -> None:
        for process in started:
            if process.poll() is None:
                process.kill()
            process.wait()
            if process.stdout:
                process.stdout.close()

    return start, stop_all


@pytest.fixture
def start_probe():
    """``start_probe(fmu, **options) -> subprocess.Popen`` (stdout a text pipe); the
    process is killed at teardown if it is still running."""
    start, stop_all = _starter()
    yield start
    stop_all()


@pytest.fixture(scope="module")
def start_probe_module():
    """:func:`start_probe` for module-scoped fixtures."""
    start, stop_all = _starter()
    yield start
    stop_all()
