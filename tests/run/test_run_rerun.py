"""Result folders are re-runnable: scenario.toml reproduces the run; overrides are recorded."""

import json
from pathlib import Path
from typing import ClassVar

from mock_loop import FeedbackController, LinearMockPlant

from cosim.cli.parser import main
from cosim.run.scenario_run import RunOptions, run_scenario
from cosim.scenario import load_scenario, validate_scenario

ROOT = Path(__file__).resolve().parents[2]
PAPER_S2 = str(ROOT / "scenarios" / "paper-s2.toml")


def test_result_scenario_toml_reproduces_the_run_bit_for_bit(tmp_path, fmu2_path, capsys):
    first, second = tmp_path / "first", tmp_path / "second"
    # paper-s2: random disturbance (seed) and a time-varying fault; a method switched by --unset + --set
    overrides = [
        "--set",
        "simulation.stop=3",
        "--set",
        "output.figures=false",
        "--set",
        "disturbance.seed=7",
        "--unset",
        "controller",
        "--set",
        "controller.method=lqr",
        "--set",
        "controller.R=0.002",
    ]
    assert main(["run", PAPER_S2, "-o", str(first), "-q", *overrides]) == 0
    meta = json.loads((first / "metadata.json").read_text())
    assert meta["overrides"] == {
        "set": [
            "simulation.stop=3",
            "output.figures=false",
            "disturbance.seed=7",
            "controller.method=lqr",
            "controller.R=0.002",
        ],
        "unset": ["controller"],
    }
    # the folder's file list is the folder (report.html included, written after metadata.json)
    assert meta["files"] == sorted(p.name for p in first.iterdir() if p.is_file())
    assert "scenario.toml" in meta["files"] and "report.html" in meta["files"]
    text = (first / "scenario.toml").read_text()
    assert "#   --unset controller" in text and "#   --set controller.R=0.002" in text
    assert main(["run", str(first / "scenario.toml"), "-o", str(second), "-q"]) == 0
    capsys.readouterr()
    a, b = (first / "timeseries.csv").read_bytes(), (second / "timeseries.csv").read_bytes()
    assert len(a.splitlines()) == 3002 and a == b
    again = json.loads((second / "metadata.json").read_text())
    assert again["overrides"] == {"set": [], "unset": []} and again["controller"]["method"] == "lqr"
    assert again["controller"]["report"] == meta["controller"]["report"]
    assert load_scenario(second / "scenario.toml").controller.to_dict() == {"method": "lqr", "R": 0.002}


def test_switching_a_method_needs_unset_or_a_table(tmp_path, capsys, fmu2_path):
    paper_s1 = str(ROOT / "scenarios" / "paper-s1.toml")
    short = ["--set", "simulation.stop=0.05", "--set", "output.figures=false", "-q"]
    assert main(["run", paper_s1, "-o", str(tmp_path / "a"), *short, "--set", "controller.method=lqr"]) == 2
    err = capsys.readouterr().err
    assert '[controller].H = "lmi": unknown option of method "lqr"; expected one of: Q, R' in err
    assert (
        main(
            [
                "run",
                paper_s1,
                "-o",
                str(tmp_path / "b"),
                *short,
                "--set",
                "controller.method=lqr",
                "--unset",
                "controller.H",
            ]
        )
        == 0
    )
    assert main(["run", paper_s1, "-o", str(tmp_path / "c"), *short, "--set", 'controller={method = "lqr"}']) == 0
    capsys.readouterr()
    assert (tmp_path / "b" / "timeseries.csv").read_bytes() == (tmp_path / "c" / "timeseries.csv").read_bytes()


class _PlantWithProvenance(LinearMockPlant):
    provenance: ClassVar[dict[str, object]] = {
        "model_name": "Mock",
        "fmi_version": None,
        "sha256": "0" * 64,
        "interface_used": "python",
    }


def test_provenance_comes_from_the_plant_object(tmp_path):
    scenario = validate_scenario(
        {"simulation": {"stop": 0.01, "step": 0.001}, "controller": {"method": "lqr"}, "output": {"figures": False}}
    )
    with_it = run_scenario(
        scenario,
        tmp_path / "a",
        progress=False,
        options=RunOptions(
            plant_factory=lambda s: _PlantWithProvenance([0.1, 0, 0, 0], h=s.simulation.step),
            controller_factory=lambda s, A, B: FeedbackController(),
        ),
    )
    assert with_it.metadata["fmu"] == _PlantWithProvenance.provenance
    without = run_scenario(
        scenario,
        tmp_path / "b",
        progress=False,
        controller=FeedbackController(),
        options=RunOptions(plant_factory=lambda s: LinearMockPlant([0.1, 0, 0, 0], h=s.simulation.step)),
    )
    assert without.metadata["fmu"] is None
    assert len(without.dataframe()) == 11 and list(without.dataframe().columns[:1]) == ["time"]
