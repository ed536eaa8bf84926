"""``[simulation] coupling``: validated with the other keys, recorded, handed to the master."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.cli.parser import main
from cosim.errors import ScenarioError
from cosim.scenario import load_scenario, validate_scenario

SCENARIO = """
[simulation]
stop = 0.01
step = 0.001
{coupling}
[controller]
method = "lqr"
[output]
figures = false
"""


def _file(tmp_path: Path, coupling: str = "") -> Path:
    path = tmp_path / "x.toml"
    path.write_text(SCENARIO.format(coupling=coupling))
    return path


def test_default_is_gauss_seidel_and_jacobi_is_taken(tmp_path):
    assert load_scenario(_file(tmp_path)).simulation.coupling == "gauss-seidel"
    scenario = load_scenario(_file(tmp_path, 'coupling = "jacobi"'))
    assert scenario.simulation.coupling == "jacobi"
    assert scenario.to_dict()["simulation"]["coupling"] == "jacobi"
    assert validate_scenario(scenario.to_dict()).simulation.coupling == "jacobi"  # metadata.json round trip
    assert load_scenario(_file(tmp_path), ['simulation.coupling="jacobi"']).simulation.coupling == "jacobi"


def test_an_unknown_coupling_names_the_file_key_value_and_choices(tmp_path):
    path = _file(tmp_path, 'coupling = "seidel"')
    with pytest.raises(ScenarioError) as raised:
        load_scenario(path)
    message = str(raised.value)
    assert message == f'{path}: [simulation].coupling = "seidel": expected one of "gauss-seidel", "jacobi"'


def test_cosim_run_refuses_it_with_exit_code_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(_file(tmp_path)), "-o", str(out), "--set", 'simulation.coupling="jacobi!"'])
    assert code == 2
    assert "[simulation].coupling" in capsys.readouterr().err
    assert not out.exists()
