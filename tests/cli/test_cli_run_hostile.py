"""What ``cosim run`` says when a run fails before its first step in its child process.

Before: an error the child raised while setting up (a MemoryError of a scenario too large,
say) got "the run failed midway; what was recorded is in DIR/", naming a folder that did not
exist: nothing is published before the first step.
"""

from __future__ import annotations

from pathlib import Path

import cosim.run.isolated
from cosim.cli.parser import main
from cosim.run.isolated import IsolatedRunError
from cosim.runner import JobFailure

ROOT = Path(__file__).resolve().parents[2]
PAPER_S1 = str(ROOT / "scenarios" / "paper-s1.toml")


def _failing_at(stage: str):
    def run_isolated(scenario, out_dir, **options):
        failure = JobFailure(kind="error", message="MemoryError: ", stage=stage, error_type="MemoryError")
        raise IsolatedRunError("the run raised MemoryError: ", failure=failure, exit_code=3)

    return run_isolated


def test_an_error_before_the_first_step_points_to_no_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cosim.run.isolated, "run_isolated", _failing_at("setup"))
    out = tmp_path / "out"
    code = main(["run", PAPER_S1, "-o", str(out), "-q", "--set", "simulation.stop=0.05"])
    err = capsys.readouterr().err
    assert code == 3
    assert "the run raised MemoryError" in err
    assert "what was recorded is in" not in err
    assert not out.exists()


def test_an_error_midway_still_points_to_the_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cosim.run.isolated, "run_isolated", _failing_at("simulation"))
    out = tmp_path / "out"
    assert main(["run", PAPER_S1, "-o", str(out), "-q", "--set", "simulation.stop=0.05"]) == 3
    assert f"the run failed midway; what was recorded is in {out}/" in capsys.readouterr().err
