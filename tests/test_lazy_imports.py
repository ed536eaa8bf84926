"""cvxpy, matplotlib and pandas are imported only by runs that need them, and numba by none (the
compiled code is C, loaded with ctypes): each case in a fresh process."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("cvxpy", "matplotlib", "pandas", "numba")


def _loaded_after(code: str, tmp_path) -> dict[str, bool]:
    probe = code + f"\nimport sys, json\nprint(json.dumps({{m: m in sys.modules for m in {HEAVY!r}}}))\n"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COSIM_CACHE_DIR": str(tmp_path / "cache")}
    done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _run_code(scenario: str, out: Path, *overrides: str) -> str:
    # in this process (not the isolated child) so that the probe sees the run's imports
    args = ["run", str(ROOT / "scenarios" / scenario), "-o", str(out), "--no-isolation", "--set", "simulation.stop=0.2"]
    for item in overrides:
        args += ["--set", item]
    return f"import cosim.cli.parser\nrc = cosim.cli.parser.main({args!r})\nassert rc == 0, rc"


def test_importing_the_cli_and_the_runner_loads_neither(tmp_path):
    loaded = _loaded_after(
        "import cosim.cli.parser, cosim.run.scenario_run, cosim.study, controller\ncosim.cli.build_parser()", tmp_path
    )
    assert loaded == {"cvxpy": False, "matplotlib": False, "pandas": False, "numba": False}


def test_a_run_without_figures_and_with_a_given_gain_loads_neither(tmp_path):
    loaded = _loaded_after(_run_code("paper-s1-paper-gains.toml", tmp_path / "out", "output.figures=false"), tmp_path)
    assert loaded == {"cvxpy": False, "matplotlib": False, "pandas": False, "numba": False}


@pytest.mark.slow
def test_an_lmi_run_loads_cvxpy_only_until_cached_and_figures_load_matplotlib(tmp_path):
    first = _loaded_after(_run_code("paper-s1.toml", tmp_path / "a", "output.figures=false"), tmp_path)
    assert first == {"cvxpy": True, "matplotlib": False, "pandas": False, "numba": False}
    again = _loaded_after(_run_code("paper-s1.toml", tmp_path / "b", "output.figures=false"), tmp_path)
    assert again == {
        "cvxpy": False,
        "matplotlib": False,
        "pandas": False,
        "numba": False,
    }  # the LMI answer came from the cache
    with_figures = _loaded_after(_run_code("paper-s1-paper-gains.toml", tmp_path / "c"), tmp_path)
    assert with_figures == {"cvxpy": False, "matplotlib": True, "pandas": False, "numba": False}


def test_building_the_parser_loads_no_controller_and_no_numba(tmp_path):
    # every cosim command builds the whole parser first: `cosim --help` or `cosim inspect`
    # must not pay for the numerical stack's imports
    probe = (
        "import sys, json, cosim.cli.parser\ncosim.cli.build_parser()\n"
        "print(json.dumps([m for m in ('numba', 'controller', 'scipy', 'cosim.report.diff', 'cosim.report.pages', "
        "'cosim.report.page_kit', 'pyarrow', 'numpy', 'cosim.plant_fmu.build') if m in sys.modules]))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == []


def test_loading_a_scenario_loads_no_numba_and_no_scipy(tmp_path):
    # what `cosim run`'s parent does before its isolated child starts (the child imports them again)
    probe = (
        "import sys, json, cosim.cli.commands, cosim.run.isolated\n"
        "from cosim.scenario import load_scenario\n"
        "for name in ('paper-s1', 'hardware-s1', 'robustness-s1', 'step-response'):\n"
        "    load_scenario(f'scenarios/{name}.toml')\n"
        "print(json.dumps([m for m in ('numba', 'scipy') if m in sys.modules]))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == []


def test_a_run_with_warm_caches_loads_no_scipy(tmp_path):
    # the LMI answer and the reference model's matrix exponential come from the caches
    # (controller.lmi_cache, controller.expm_cache): scipy's import is most of a second
    probe = _run_code("paper-s1.toml", tmp_path / "warm-up", "output.figures=false")
    _loaded_after(probe, tmp_path)
    code = _run_code("paper-s1.toml", tmp_path / "again", "output.figures=false")
    probe = code + "\nimport sys, json\nprint(json.dumps({m: m in sys.modules for m in ('scipy', 'numba', 'cvxpy')}))\n"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "COSIM_CACHE_DIR": str(tmp_path / "cache")}
    done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == {"scipy": False, "numba": False, "cvxpy": False}
