"""What every command shares: --json (scenarios, validate, the run summary), -v / --log-level
(Python logging; the FMU's log is logger cosim.fmi), the status lines (on a terminal, or with -v)
and "did you mean" for a misspelt shipped scenario."""

from __future__ import annotations

import argparse
import json
import logging
import os
import pty
import select
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from cosim.cli.output import log_level
from cosim.cli.parser import main
from cosim.package_data import shipped_scenarios

ROOT = Path(__file__).resolve().parents[2]
SHORT = ["--set", "simulation.stop=0.05", "--set", "output.figures=false", "--set", "output.report=false", "-q"]


def test_scenarios_json_lists_each_name_path_and_description(capsys):
    assert main(["scenarios", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    listed = {item["name"]: item for item in document["scenarios"]}
    assert set(listed) == set(shipped_scenarios())
    for name, item in listed.items():
        path = Path(item["path"])
        assert path == ROOT / "scenarios" / f"{name}.toml"
        described = tomllib.loads(path.read_text()).get("scenario", {}).get("description")
        assert item["description"] == (described or "(no description in the file)")
    assert main(["scenarios", "bias-only", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["path"] == str(ROOT / "scenarios" / "bias-only.toml")


def test_a_misspelt_shipped_name_gets_did_you_mean_in_every_command(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "paper-s9"]) == 2
    assert (
        "paper-s9: no such scenario file, and no shipped scenario of that name; did you mean paper-s2 or paper-s1?"
        in (capsys.readouterr().err)
    )
    assert main(["run", "papr-s1", "--no-isolation", "-q"]) == 2
    assert (
        capsys.readouterr().err
        == "cosim run: error: papr-s1: no such scenario file; did you mean paper-s1 or paper-s2?\n"
    )
    assert main(["export-ssp", "hardware-s3", "-o", "x.ssp"]) == 2
    assert "did you mean hardware-s2 or hardware-s1 or robustness-hardware-s1?" in capsys.readouterr().err


@pytest.mark.parametrize("isolation", [[], ["--no-isolation"]], ids=["isolated", "in-process"])
def test_the_run_summary_as_json(faulty_scenario, faulty_fmu_path, tmp_path, capsys, isolation):
    """FaultyPlant for 0.05 s at h = 0.01 s: rows t = 0 .. 0.05 s, six of them."""
    scenario = faulty_scenario(faulty_fmu_path, stop=0.05, step=0.01)
    out = tmp_path / "run"
    assert main(["run", str(scenario), "-o", str(out), "--json", *SHORT, *isolation]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["status"] == "completed" and document["out_dir"] == str(out)
    assert document["summary"] == json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert document["summary"]["rows"] == 6
    assert set(document["files"]) == {"timeseries.csv", "summary.json", "scenario.toml", "metadata.json"}


def test_log_level_wins_over_v_and_v_counts():
    def level(**kw):
        return log_level(argparse.Namespace(**{"verbose": 0, "log_level": None, **kw}))

    assert level() is None
    assert level(verbose=1) == logging.INFO and level(verbose=2) == logging.DEBUG and level(verbose=5) == logging.DEBUG
    assert level(verbose=2, log_level="error") == logging.ERROR
    assert level(log_level="warning") == logging.WARNING


def test_v_shows_the_status_lines_and_log_level_the_fmus_warnings(faulty_fmu, faulty_scenario, tmp_path, capsys):
    """The faulty FMU in mode "warning": the doStep reaching 0.02 s returns Warning with a log line."""
    fmu = faulty_fmu("warning", fault_time=0.02)
    scenario = faulty_scenario(fmu, stop=0.05, step=0.01)
    args = ["run", str(scenario), "--no-isolation", "-q", "--set", "simulation.stop=0.05"]
    assert main([*args, "-o", str(tmp_path / "quiet")]) == 0
    err = capsys.readouterr().err
    assert "drawing the figures" not in err and "WARNING cosim.fmi" not in err  # not a terminal: nothing
    assert main(["-v", *args, "--set", "output.figures=true", "-o", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "drawing the figures (png, svg) ..." in err and "drawing the figures (png, svg): done in " in err
    assert "WARNING cosim.fmi: [Warning]" in err  # INFO and above, the FMU's warnings included
    assert main([*args, "--log-level", "warning", "-o", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err
    assert "WARNING cosim.fmi: [Warning]" in err and "drawing the figures" not in err
    # the loggers are as they were after the command
    assert logging.getLogger("cosim").level == logging.NOTSET and not logging.getLogger("cosim").handlers


def test_the_isolated_runs_status_lines_come_from_its_child(faulty_scenario, faulty_fmu_path, tmp_path, capsys):
    scenario = faulty_scenario(faulty_fmu_path, stop=0.05, step=0.01)
    assert main(["run", str(scenario), "-o", str(tmp_path / "run"), "-q", "--set", "output.figures=true", "-v"]) == 0
    err = capsys.readouterr().err
    assert "drawing the figures (png, svg) ..." in err and "drawing the figures (png, svg): done in " in err


def _run_on_a_pty(command: list[str], cwd: Path, env: dict[str, str]) -> tuple[int, str, str]:
    master, slave = pty.openpty()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=slave, env=env, cwd=cwd)
    os.close(slave)
    seen = b""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if select.select([master], [], [], 0.5)[0]:
            try:
                chunk = os.read(master, 65536)
            except OSError:
                break
            if not chunk:
                break
            seen += chunk
        elif proc.poll() is not None:
            break
    stdout = proc.communicate(timeout=60)[0].decode()
    os.close(master)
    return proc.returncode, stdout, seen.decode("utf-8", "replace")


@pytest.mark.slow
def test_on_a_terminal_a_run_says_what_it_is_doing_without_v(faulty_scenario, faulty_fmu_path, tmp_path):
    """stderr on a pty, stdout a pipe: the status lines and the progress bar on stderr, the
    summary alone on stdout. A fresh FMU build folder, so the FMU build has its line too."""
    scenario = faulty_scenario(faulty_fmu_path, stop=0.2, step=0.01)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COSIM_FMU_BUILD_DIR": str(tmp_path / "fmus")}
    base = [sys.executable, "-m", "cosim", "run"]
    code, stdout, err = _run_on_a_pty(
        [*base, str(scenario), "-o", "run", "--set", "output.figures=true"], tmp_path, env
    )
    assert code == 0, err
    assert "drawing the figures (png, svg) ..." in err and "% t = " in err  # the status line and the bar
    assert "drawing the figures" not in stdout and stdout.startswith("scenario faulty-plant: completed")
    # our own FMU, built in the parent before the child starts: its build is said
    code, stdout, err = _run_on_a_pty(
        [*base, "paper-s1", "-o", "paper", "-q", "--set", "simulation.stop=0.01", "--set", "output.figures=false"],
        tmp_path,
        env,
    )
    assert code == 0, err
    assert "building the CartPendulum FMU (FMI 2) from its sources with CMake ..." in err
    assert "building the CartPendulum FMU (FMI 2) from its sources with CMake: done in " in err
