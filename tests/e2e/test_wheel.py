"""The wheel, installed outside the checkout, builds the FMU and runs a shipped scenario.

The wheel is built from a copy of this checkout (``pip wheel --no-deps``; offline with
``--no-build-isolation`` when the running environment's setuptools can build wheels,
as after ``pip install -e '.[test]'``), installed with ``--no-deps`` into a fresh
virtual environment in ``tmp_path``. The dependencies (fmpy, numpy, ...) are not
downloaded: a ``.pth`` file appends the test environment's site-packages to the new
venv's path, after its own site-packages, so the project itself can only come from
the wheel (checked through ``cosim.__file__``). Every command runs from an unrelated
folder with ``PYTHONPATH`` removed.
"""

from __future__ import annotations

import csv
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

from cosim.version import __version__

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow


def _setuptools_builds_wheels_offline() -> bool:
    """setuptools >= 70.1 has bdist_wheel built in; older ones need the `wheel` package."""
    try:
        import setuptools
    except ImportError:
        return False
    major, minor = (int(part) for part in setuptools.__version__.split(".")[:2])
    return (major, minor) >= (70, 1) or importlib.util.find_spec("wheel") is not None


def _run(command: list[str], *, cwd: Path, env: dict[str, str], timeout: float = 600) -> subprocess.CompletedProcess:
    completed = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    assert completed.returncode == 0, (command, completed.stdout[-3000:], completed.stderr[-3000:])
    return completed


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv bin folder, environment, cwd) of a fresh venv holding only the wheel's project."""
    base = tmp_path_factory.mktemp("wheel")
    env = {key: value for key, value in os.environ.items() if key not in ("PYTHONPATH", "PYTHONHOME")}
    env["XDG_CACHE_HOME"] = str(base / "cache")  # the FMU build cache of an installed package
    env.pop("COSIM_FMU_BUILD_DIR", None)
    # A copy of the tree, so the build neither writes into the checkout nor packages a stale build/lib.
    source = base / "source"
    anywhere = shutil.ignore_patterns(".git", "*.egg-info", "__pycache__", "*.fmu")

    def ignore(folder: str, names: list[str]) -> set[str]:
        # the checkout's own outputs are at its top (cosim/results/ is a package)
        top = {".venv", "build", "dist", "results"} if Path(folder) == ROOT else set()
        return set(anywhere(folder, names)) | (top & set(names))

    shutil.copytree(ROOT, source, ignore=ignore)
    wheel_dir = base / "dist"
    build = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(wheel_dir), str(source)]
    if _setuptools_builds_wheels_offline():
        build.insert(4, "--no-build-isolation")
    _run(build, cwd=base, env=env)
    (wheel,) = wheel_dir.glob("cartpendulum_cosim-*.whl")

    venv_dir = base / "venv"
    venv.create(venv_dir, with_pip=False)
    python = venv_dir / "bin" / "python"
    purelib = Path(
        _run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=base, env=env
        ).stdout.strip()
    )
    (purelib / "test_environment.pth").write_text(
        "\n".join(dict.fromkeys([sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])) + "\n"
    )
    _run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--quiet", str(wheel)],
        cwd=base,
        env=env,
    )
    elsewhere = base / "elsewhere"
    elsewhere.mkdir()
    return venv_dir / "bin", env, elsewhere, wheel


def test_the_wheel_carries_the_data_packages_and_py_typed(installed):
    *_, wheel = installed
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
    expected = {
        "cosim/py.typed",
        "cosim/version.py",
        "cosim/fmu_sources/CMakeLists.txt",
        "cosim/fmu_sources/variables.toml",
        "cosim/fmu_sources/CartPendulum.mo",
    }
    expected |= {f"cosim/fmu_sources/src/{path.name}" for path in (ROOT / "fmu" / "src").iterdir()}
    expected |= {f"cosim/scenarios/{path.name}" for path in (ROOT / "scenarios").glob("*.toml")}
    # the controller's C core, compiled on first use where the wheel is installed
    expected |= {f"controller/csrc/{path.name}" for path in (ROOT / "controller" / "csrc").iterdir()}
    # and cosim's: the loop's kernel, the Model Exchange step, the CSV rows' C pass
    for folder in ("cosim/loop/csrc", "cosim/fmi/csrc", "cosim/results/csrc"):
        expected |= {f"{folder}/{path.name}" for path in (ROOT / folder).iterdir()}
    assert expected <= names, sorted(expected - names)
    assert wheel.name.startswith(f"cartpendulum_cosim-{__version__}-")


def test_the_project_comes_from_the_wheel(installed):
    bin_dir, env, cwd, _ = installed
    located = _run([str(bin_dir / "python"), "-c", "import cosim; print(cosim.__file__)"], cwd=cwd, env=env)
    assert Path(located.stdout.strip()).is_relative_to(bin_dir.parent)
    assert not Path(located.stdout.strip()).is_relative_to(ROOT)
    metadata = _run(
        [str(bin_dir / "python"), "-c", "import importlib.metadata as m; print(m.version('cartpendulum-cosim'))"],
        cwd=cwd,
        env=env,
    )
    assert metadata.stdout.strip() == __version__


def test_version_from_the_script_and_from_python_m(installed):
    bin_dir, env, cwd, _ = installed
    assert _run([str(bin_dir / "cosim"), "--version"], cwd=cwd, env=env).stdout.strip() == f"cosim {__version__}"
    assert _run([str(bin_dir / "python"), "-m", "cosim", "--version"], cwd=cwd, env=env).stdout.strip() == (
        f"cosim {__version__}"
    )


def test_build_fmu_and_a_shipped_scenario_run_outside_the_checkout(installed):
    bin_dir, env, cwd, _ = installed
    built = _run([str(bin_dir / "cosim"), "build-fmu", "--fmi", "2"], cwd=cwd, env=env)
    fmu = Path(built.stdout.strip().splitlines()[-1])
    assert fmu.is_file() and fmu.is_relative_to(Path(env["XDG_CACHE_HOME"]) / "cartpendulum-cosim" / "fmu")

    listed = _run([str(bin_dir / "cosim"), "scenarios"], cwd=cwd, env=env).stdout
    assert {"paper-s1", "paper-s2", "bias-only"} <= {line.split()[0] for line in listed.splitlines()[:-1]}

    # no figures: they are code only (no package data), drawn by the same modules in a
    # checkout; the page (report.html) is still written by the wheel's cosim.report
    run = [str(bin_dir / "cosim"), "run", "paper-s1", "-o", "out", "-q", "--set", "simulation.stop=2"]
    _run([*run, "--set", "output.figures=false"], cwd=cwd, env=env)
    assert (cwd / "out" / "report.html").is_file()
    with (cwd / "out" / "timeseries.csv").open(newline="") as stream:
        rows = list(csv.DictReader(stream))
    step = 0.001  # scenarios/paper-s1.toml's [simulation].step; the rows are t = 0, h, ..., 2 s
    assert len(rows) == round(2.0 / step) + 1
    assert float(rows[0]["time"]) == 0.0 and float(rows[-1]["time"]) == pytest.approx(2.0, abs=1e-12)
