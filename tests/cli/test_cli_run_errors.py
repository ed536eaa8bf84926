"""`cosim run` on bad input: exit code 2, a message naming the problem, nothing run.

README, "Running a scenario": 0 success; 2 bad input (scenario, FMU, mapping, result
folder, a value the plant refuses; nothing is run); 3 the run failed midway.
"""

import json
import os
from pathlib import Path

import pytest
from mock_loop import FeedbackController, LinearMockPlant

from cosim.cli.parser import main
from cosim.errors import OutputError, PlantSetupError, SimulationError
from cosim.fmi import FmuPlant, PlantMapping
from cosim.run.scenario_run import RunOptions, prepare_output_dir, run_scenario
from cosim.scenario import validate_scenario

ROOT = Path(__file__).resolve().parents[2]
PAPER_S1 = str(ROOT / "scenarios" / "paper-s1.toml")
SHORT = ["--set", "simulation.stop=0.05", "--set", "output.figures=false", "-q"]

MOCK = {
    "scenario": {"name": "mock"},
    "simulation": {"start": 0.0, "stop": 0.1, "step": 0.001},
    "design": {"parameters": {"g": 9.8}},
    "controller": {"method": "lqr"},  # the tests pass a mock controller factory
    "output": {"figures": False},
}


class _CountingFactories:
    """Mock plant and controller factories that count how often a run asked for them."""

    def __init__(self):
        self.plants = 0
        self.controllers = 0

    def plant(self, scenario):
        self.plants += 1
        return LinearMockPlant([0.1, 0.0, 0.0, 0.0], h=scenario.simulation.step)

    def controller(self, scenario, A, B):
        self.controllers += 1
        return FeedbackController()


# --------------------------------------------------------------------------- result folder


def test_prepare_output_dir_creates_nested_folders_and_leaves_nothing_behind(tmp_path):
    out = prepare_output_dir(tmp_path / "a" / "b")
    assert out == tmp_path / "a" / "b" and out.is_dir()
    assert list(out.iterdir()) == []  # the write check's probe file is gone
    assert prepare_output_dir(str(out)) == out  # an existing folder is fine


def test_output_that_is_a_file_is_refused_before_anything_runs(tmp_path):
    blocker = tmp_path / "f"
    blocker.write_text("not a folder")
    counts = _CountingFactories()
    with pytest.raises(OutputError, match=rf"result folder {blocker}: exists and is not a folder"):
        run_scenario(
            validate_scenario(MOCK),
            blocker,
            progress=False,
            options=RunOptions(plant_factory=counts.plant, controller_factory=counts.controller),
        )
    assert (counts.plants, counts.controllers) == (0, 0)
    assert blocker.read_text() == "not a folder"


def test_output_below_a_file_names_the_file(tmp_path):
    blocker = tmp_path / "f"
    blocker.write_text("")
    with pytest.raises(OutputError, match=rf"result folder {blocker}/sub: cannot be created: {blocker} is a file"):
        prepare_output_dir(blocker / "sub")


@pytest.mark.parametrize("where", ["file", "below a file"])
def test_cli_bad_output_folder_exit_2(tmp_path, capsys, where):
    blocker = tmp_path / "f"
    blocker.write_text("")
    out = blocker if where == "file" else blocker / "sub"
    assert main(["run", PAPER_S1, "-o", str(out), *SHORT]) == 2
    err = capsys.readouterr().err
    assert f"result folder {out}" in err and "Traceback" not in err
    assert "is not a folder" in err if where == "file" else f"{blocker} is a file, not a folder" in err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_cli_output_folder_that_cannot_be_created_exit_2(capsys):
    assert main(["run", PAPER_S1, "-o", "/proc/cosim-no-such-folder", *SHORT]) == 2
    err = capsys.readouterr().err
    assert "result folder /proc/cosim-no-such-folder: cannot be created: No such file or directory" in err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_existing_folder_where_nothing_can_be_written_is_refused():
    # /proc exists and is a folder, but no regular file can be created in it (even as root)
    assert os.path.isdir("/proc")
    with pytest.raises(OutputError, match="result folder /proc: no file can be written in it"):
        prepare_output_dir("/proc")


# --------------------------------------------------------------------------- values the plant refuses


@pytest.mark.parametrize("fmi, interface", [(2, "cs"), (3, "me")])
def test_cli_bad_plant_parameter_is_bad_input_exit_2(tmp_path, capsys, fmu2_path, fmu3_path, fmi, interface):
    """A start value within every declared bound that the FMU refuses at initialisation
    (theta_dot^2 overflows), before any step: bad input, not 'midway'. (Mc = -1 no longer
    reaches the FMU: its declared min refuses it first, tests/fmi/test_fmi_declared_limits.py.)"""
    out = tmp_path / "out"
    code = main(
        [
            "run",
            PAPER_S1,
            "-o",
            str(out),
            *SHORT,
            "--set",
            "plant.initial_state.theta_dot=1e160",
            "--set",
            f"plant.fmi={fmi}",
            "--set",
            f"plant.interface='{interface}'",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2, err
    exit_init = "fmi2ExitInitializationMode" if fmi == 2 else "fmi3ExitInitializationMode"
    assert "CartPendulum.fmu" in err and "initialisation" in err
    assert (
        f"FMU log: [Error] logStatusError: {exit_init}: " in err and "theta_dot = 1e+160" in err
    )  # the FMU's own line
    assert "failed midway" not in err
    assert not out.exists()  # nothing was stepped: the folder the run created is gone again (issue 14)


def test_a_vendor_fmu_refusing_its_parameter_is_bad_input_too(tmp_path, capsys, vendor_fmu_path, vendor_mapping_path):
    """Not a rule about Mc: any FMU refusing a parameter at set-up is bad input."""
    out = tmp_path / "out"
    mapping = tmp_path / "mapping.toml"  # the vendor's, without m_cart: the scenario sets it
    mapping.write_text(vendor_mapping_path.read_text().replace("m_cart = 18.04\n", ""))
    code = main(
        [
            "run",
            PAPER_S1,
            "-o",
            str(out),
            *SHORT,
            "--set",
            f"plant.fmu='{vendor_fmu_path}'",
            "--set",
            f"plant.mapping='{mapping}'",
            "--set",
            "plant.parameters={m_cart = -1.0}",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2, err
    assert vendor_fmu_path.name in err and "m_cart" in err and "failed midway" not in err
    assert not out.exists()


def test_fmu_plant_initialize_raises_plant_setup_error(fmu2_path):
    mapping = PlantMapping(
        PlantMapping.default().inputs, PlantMapping.default().outputs, parameters={"theta_dot": 1e160}
    )  # finite, but the FMU refuses the state it gives
    with FmuPlant(fmu2_path, mapping) as plant:
        with pytest.raises(PlantSetupError, match=r"CartPendulum\.fmu.*initialisation") as caught:
            plant.initialize(0.0)
    assert isinstance(caught.value, SimulationError)  # still a plant failure for who catches those
    assert PlantSetupError.exit_code == 2 and SimulationError.exit_code == 3


def test_a_doStep_failure_midway_is_still_exit_3(tmp_path, capsys):
    """The other side of the line: a mock plant failing at its 10th step."""
    counts = _CountingFactories()

    def failing_plant(scenario):
        counts.plants += 1
        return LinearMockPlant([0.1, 0.0, 0.0, 0.0], h=scenario.simulation.step, fail_at_step=10)

    with pytest.raises(SimulationError) as caught:
        run_scenario(
            validate_scenario(MOCK),
            tmp_path,
            progress=False,
            options=RunOptions(plant_factory=failing_plant, controller_factory=counts.controller),
        )
    assert not isinstance(caught.value, PlantSetupError) and caught.value.exit_code == 3
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["failure"]["stage"] == "simulation" and meta["rows"] == 11 and meta["failure"]["time"] == 0.01


# --------------------------------------------------------------------------- mapping causality


def test_cli_mapping_with_wrong_causality_exit_2(tmp_path, capsys, fmu2_path):
    out = tmp_path / "out"
    mapping = (
        "plant.mapping={inputs = {u = 'd'}, outputs = {d = 'rk_tolerance', theta = 'theta', "
        "d_dot = 'd_dot', theta_dot = 'theta_dot'}}"
    )
    code = main(["run", PAPER_S1, "-o", str(out), *SHORT, "--set", mapping])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "inputs.u: FMU variable 'd' has causality 'output'; expected 'input'" in err
    assert "outputs.d: FMU variable 'rk_tolerance' has causality 'parameter'; expected 'output'" in err
    assert "CartPendulum.fmu" in err
    assert not out.exists()
