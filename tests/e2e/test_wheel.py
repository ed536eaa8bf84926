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
    # the controller FMU's FMI layer and CMake project, compiled by cosim export-controller
    cfmu = ROOT / "cosim" / "export" / "cfmu"
    expected |= {f"cosim/export/cfmu/{path.relative_to(cfmu)}" for path in cfmu.rglob("*") if path.is_file()}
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


def test_the_quickstart_notebook_runs_from_the_wheel_in_a_jupyter_kernel(installed, tmp_path):
    """examples/quickstart.ipynb through nbclient in an IPython kernel of the wheel's venv
    (ipykernel comes from the test environment's site-packages, the project from the wheel)."""
    import json

    from test_notebook import execute_notebook, outputs_text

    bin_dir, env, cwd, _ = installed
    kernels = tmp_path / "jupyter" / "kernels" / "cosim-wheel"
    kernels.mkdir(parents=True)
    kernel_env = {"PYTHONPATH": "", "XDG_CACHE_HOME": env["XDG_CACHE_HOME"]}
    spec = {
        "argv": [str(bin_dir / "python"), "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "the wheel's venv",
        "language": "python",
        "env": kernel_env,
    }
    (kernels / "kernel.json").write_text(json.dumps(spec))
    work = cwd / "notebook"
    work.mkdir()
    saved = os.environ.get("JUPYTER_PATH")
    os.environ["JUPYTER_PATH"] = str(tmp_path / "jupyter")
    try:
        notebook = execute_notebook(work, kernel_name="cosim-wheel")
    finally:
        if saved is None:
            os.environ.pop("JUPYTER_PATH", None)
        else:
            os.environ["JUPYTER_PATH"] = saved
    text = outputs_text(notebook)
    assert "RunRecord(scenario='paper-s1', status='completed', rows=5001, in memory)" in text
    assert (work / "results" / "quickstart-lqr" / "timeseries.csv").is_file()


PYTHONS = {version: Path(f"/root/.pyenv/versions/{version}/bin/python3") for version in ("3.12.1", "3.13.0")}


@pytest.mark.other_pythons
@pytest.mark.parametrize("version", sorted(PYTHONS))
def test_the_wheel_installs_and_runs_a_short_scenario_under_another_python(installed, tmp_path, version):
    """A fresh venv of Python 3.12 / 3.13, the wheel installed with its dependencies from the
    package index (wheels only: a dependency without a wheel for that Python is a skip that
    names it), then a shipped scenario run from an unrelated folder: the FMU and the C
    libraries are built there, as on a user's machine."""
    python = PYTHONS[version]
    if not python.is_file():
        pytest.skip(f"no Python {version} at {python}")
    *_, wheel = installed
    env = {key: value for key, value in os.environ.items() if key not in ("PYTHONPATH", "PYTHONHOME")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    env.pop("COSIM_FMU_BUILD_DIR", None)
    env.pop("COSIM_NATIVE_BUILD_DIR", None)
    venv_dir = tmp_path / "venv"
    _run([str(python), "-m", "venv", str(venv_dir)], cwd=tmp_path, env=env)
    pip = [str(venv_dir / "bin" / "python"), "-m", "pip", "install", "--quiet", "--only-binary", ":all:"]
    completed = subprocess.run(
        [*pip, str(wheel)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1800, check=False
    )
    if completed.returncode != 0:
        missing = [line for line in completed.stderr.splitlines() if "No matching distribution" in line]
        if missing:
            pytest.skip(f"Python {version}: a dependency has no wheel for it: {missing[0].strip()}")
        raise AssertionError(completed.stderr[-3000:])
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    run = [str(venv_dir / "bin" / "cosim"), "run", "paper-s1", "-o", "out", "-q", "--json"]
    run += ["--set", "simulation.stop=0.5", "--set", "output.figures=false"]
    import json

    document = json.loads(_run(run, cwd=elsewhere, env=env, timeout=900).stdout)
    assert document["status"] == "completed" and document["summary"]["rows"] == 501
    metadata = json.loads((elsewhere / "out" / "metadata.json").read_text())
    assert metadata["packages"]["python"] == version
