"""The data that travels with the package, the version, and the commands that expose them."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import cosim
from cosim.cli.parser import main
from cosim.package_data import (
    fmu_build_root,
    fmu_source_dir,
    resolve_scenario_argument,
    scenario_dir,
    shipped_scenario,
    shipped_scenarios,
)
from cosim.version import __version__

ROOT = Path(__file__).resolve().parents[1]


def test_the_checkout_reads_its_own_data_folders():
    assert fmu_source_dir() == ROOT / "fmu"
    assert scenario_dir() == ROOT / "scenarios"
    assert {path.name for path in (fmu_source_dir() / "src").glob("*.c")} >= {"model.c", "fmi2Functions.c"}


def test_the_shipped_scenarios_are_the_files_of_scenarios():
    assert shipped_scenarios() == {path.stem: path for path in sorted((ROOT / "scenarios").glob("*.toml"))}
    assert shipped_scenario("paper-s1") == shipped_scenario("paper-s1.toml") == ROOT / "scenarios" / "paper-s1.toml"


def test_a_bare_name_is_a_shipped_scenario_unless_a_file_of_that_name_exists(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_scenario_argument("paper-s2") == ROOT / "scenarios" / "paper-s2.toml"
    (tmp_path / "paper-s2.toml").write_text("[scenario]\n")
    assert resolve_scenario_argument("paper-s2.toml") == Path("paper-s2.toml")  # the user's file wins
    assert resolve_scenario_argument("sub/paper-s1") == Path("sub/paper-s1")  # a path is never a name
    assert resolve_scenario_argument("no-such") == Path("no-such")  # left for the loader's error


def test_cosim_scenarios_lists_names_and_descriptions(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line.split(None, 1)[1] for line in lines[:-1]}
    assert set(rows) == set(shipped_scenarios())
    described = tomllib.loads((ROOT / "scenarios" / "paper-s1.toml").read_text())["scenario"]["description"]
    assert rows["paper-s1"] == described


def test_cosim_scenarios_name_prints_the_path_and_an_unknown_name_is_bad_input(capsys):
    assert main(["scenarios", "bias-only"]) == 0
    assert Path(capsys.readouterr().out.strip()) == ROOT / "scenarios" / "bias-only.toml"
    assert main(["scenarios", "paper-s9"]) == 2
    err = capsys.readouterr().err
    assert "paper-s9" in err and "paper-s1" in err and "bias-only" in err


def test_the_build_root_is_the_checkouts_build_folder_unless_overridden(tmp_path, monkeypatch):
    monkeypatch.delenv("COSIM_FMU_BUILD_DIR", raising=False)
    assert fmu_build_root() == ROOT / "build" / "fmu"
    monkeypatch.setenv("COSIM_FMU_BUILD_DIR", str(tmp_path / "fmus"))
    assert fmu_build_root() == tmp_path / "fmus"


def test_one_version_source():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in pyproject["project"] and "version" in pyproject["project"]["dynamic"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "cosim.version.__version__"}
    assert cosim.__version__ == __version__
    table = tomllib.loads((ROOT / "fmu" / "variables.toml").read_text())
    assert "version" not in table["model"]  # the FMU's model version is the package's


def test_version_flag_and_python_m_cosim(capsys):
    with pytest.raises(SystemExit) as raised:
        main(["--version"])
    assert raised.value.code == 0 and capsys.readouterr().out.strip() == f"cosim {__version__}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    completed = subprocess.run(
        [sys.executable, "-m", "cosim", "--version"], capture_output=True, text=True, env=env, check=False, timeout=60
    )
    assert completed.returncode == 0 and completed.stdout.strip() == f"cosim {__version__}"


def test_py_typed_marks_the_package_typed():
    assert (Path(cosim.__file__).parent / "py.typed").is_file()
