"""A C importer (tests/fixtures/c_importer/c_importer.c) drives the C controller FMU without Python.

The program is compiled here with the system C compiler; its process has no Python in it
(it lists the shared objects it loaded, and the test checks them). It reads a recorded
run's timeseries.csv (the plant outputs), calls fmi2SetReal / fmi2GetReal / fmi2DoStep on
the FMU's binary through dlopen, and writes u; the recorded u comes back to 1e-12.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pandas as pd
import pytest

from cosim.cli.parser import main

ROOT = Path(__file__).resolve().parents[2]
S1 = ROOT / "scenarios" / "paper-s1.toml"
IMPORTER = ROOT / "tests" / "fixtures" / "c_importer" / "c_importer.c"
SHORT = ["simulation.stop=2.0", "output.figures=false"]

pytestmark = pytest.mark.skipif(
    fmpy.platform != "linux64" or shutil.which("cc") is None, reason="the C importer is written for Linux x86-64"
)


def _sets(overrides):
    return [a for o in overrides for a in ("--set", o)]


@pytest.fixture(scope="module")
def importer(tmp_path_factory):
    folder = tmp_path_factory.mktemp("importer")
    program = folder / "c_importer"
    headers = Path(fmpy.__file__).parent / "c-code"
    command = ["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{headers}", str(IMPORTER), "-o"]
    subprocess.run([*command, str(program), "-ldl"], check=True, capture_output=True, text=True)
    return program


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "s1"
    assert main(["run", str(S1), "-o", str(out), "-q", *_sets(SHORT)]) == 0
    return out / "timeseries.csv"


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmu")
    fmu = folder / "Controller.fmu"
    assert main(["export-controller", str(S1), "-o", str(fmu), *_sets(SHORT)]) == 0
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder / "unzipped")
    return folder / "unzipped"


def _run(importer: Path, unzipped: Path, csv: Path, out: Path) -> subprocess.CompletedProcess:
    # an environment with nothing of Python in it
    env = {"PATH": "/usr/bin:/bin", "LANG": "C"}
    return subprocess.run(
        [str(importer), str(unzipped), str(csv), str(out)], capture_output=True, text=True, env=env, timeout=120
    )


def test_the_c_importer_gives_the_recorded_u_back(importer, unzipped, recorded, tmp_path):
    done = _run(importer, unzipped, recorded, tmp_path / "u.csv")
    assert done.returncode == 0, done.stderr
    got = pd.read_csv(tmp_path / "u.csv")
    expected = pd.read_csv(recorded)
    assert len(got) == len(expected) == 2001  # every row, the last one read without a step from it
    np.testing.assert_array_equal(got["time"].to_numpy(), expected["time"].to_numpy())
    assert np.max(np.abs(got["u"].to_numpy() - expected["u"].to_numpy())) <= 1e-12
    assert np.max(np.abs(expected["u"])) > 1.0
    loaded = [line.removeprefix("loaded: ") for line in done.stderr.splitlines() if line.startswith("loaded: ")]
    assert any(path.endswith("Controller.so") for path in loaded), loaded
    assert not [path for path in loaded if "python" in os.path.basename(path).lower()], loaded


def test_a_non_finite_plant_output_stops_the_importer_with_the_fmus_log_line(importer, unzipped, recorded, tmp_path):
    frame = pd.read_csv(recorded).iloc[:10].copy()
    frame.loc[5, "theta"] = float("nan")
    bad = tmp_path / "bad.csv"
    frame.to_csv(bad, index=False, na_rep="nan")
    done = _run(importer, unzipped, bad, tmp_path / "u.csv")
    assert done.returncode == 3
    assert "input theta = nan" in done.stderr and "not finite" in done.stderr, done.stderr
    assert len(pd.read_csv(tmp_path / "u.csv")) == 5  # the rows before it
