"""Result folders on a shared machine: one run at a time, a ``previous`` link of the user's, what killed runs left.

Before: two runs into one folder both said "results written" while one result was lost; a
``previous`` symbolic link left the earlier complete result in a hidden ``.previous-*``
folder no message named; ``.partial-*`` folders of killed runs piled up unnoticed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from cosim.errors import OutputError
from cosim.results import folder as folder_module
from cosim.results.folder import ResultFolder, clean_left_behind, hold_result_folder

REPO = Path(__file__).resolve().parents[2]
HOLD_ELSEWHERE = (
    "import sys\n"
    "from cosim.results.folder import hold_result_folder\n"
    "try:\n"
    "    with hold_result_folder(sys.argv[1]):\n"
    "        print('held')\n"
    "except Exception as exc:\n"
    "    print(type(exc).__name__, exc)\n"
)


def _other_process_holds(target: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-c", HOLD_ELSEWHERE, str(target)], capture_output=True, text=True, env=env)
    return done.stdout.strip()


def _result(target: Path, status: str, rows: str = "time\n0.0\n") -> None:
    target.mkdir(parents=True, exist_ok=True)
    (target / "timeseries.csv").write_text(rows)
    (target / "metadata.json").write_text(json.dumps({"status": status}))


def _holder(target: Path) -> subprocess.Popen:
    """A process that holds ``target`` for 10 minutes (until it is killed)."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\nfrom cosim.results.folder import hold_result_folder\n"
            "with hold_result_folder(sys.argv[1]):\n    print('in', flush=True)\n    time.sleep(600)\n",
            str(target),
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert holder.stdout.readline().strip() == "in"
    return holder


def test_a_held_folder_is_refused_to_another_process_naming_the_holder(tmp_path):
    holder = _holder(tmp_path)
    try:
        answer = _other_process_holds(tmp_path)  # a sibling of the holder
    finally:
        holder.kill()
        holder.wait()
    assert answer.startswith(
        f"OutputError result folder {tmp_path}: another run is writing into it (process {holder.pid} ("
    )
    assert "hold_result_folder" in answer and "wait for it to end, or choose another folder" in answer
    assert _other_process_holds(tmp_path) == "held"  # the lock went with its process, killed


def test_a_child_of_the_holder_runs_in_the_folder_it_holds(tmp_path):
    """An isolated run's parent holds the folder; the child it started for the run writes there."""
    with hold_result_folder(tmp_path):
        assert _other_process_holds(tmp_path) == "held"


def test_a_hold_nests_in_one_thread_and_is_refused_to_another(tmp_path):
    refused = []

    def other_thread() -> None:
        try:
            with hold_result_folder(tmp_path):
                pass
        except OutputError as exc:
            refused.append(str(exc))

    with hold_result_folder(tmp_path), hold_result_folder(tmp_path):  # cosim run holds it, so does its run
        thread = threading.Thread(target=other_thread)
        thread.start()
        thread.join()
    assert len(refused) == 1 and "another run is writing into it" in refused[0]


def test_staging_folders_of_killed_runs_are_removed_and_reported_on_taking_the_folder(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    stale = tmp_path / f".partial-{pid}-18a2b3c"
    stale.mkdir()
    (stale / "metadata.json").write_text('{"status": "running"}')
    live = tmp_path / f".partial-{os.getpid()}-18a2b3d"  # this process's own: a run going on
    live.mkdir()
    aside = tmp_path / f".previous-{pid}-18a2b3e"
    _result(aside, "completed")
    with hold_result_folder(tmp_path) as left:
        assert [(item.path, item.kind, item.pid) for item in left] == [
            (stale, "staging", pid),
            (aside, "set-aside", pid),
        ]
    assert not stale.exists() and live.exists() and aside.exists()  # the complete result is kept
    assert left[0].describe() == (
        f"removed {stale}, the staging folder of a run that was killed by process {pid}, which is gone "
        "(never a complete result)"
    )
    assert f"move it to {tmp_path / 'previous'} or remove it" in left[1].describe()
    assert clean_left_behind(tmp_path)[0].path == aside  # reported again, never removed


def test_a_previous_symlink_is_the_users_and_the_complete_result_stays_where_it_was(tmp_path):
    target = tmp_path / "out"
    _result(target, "completed", "time\n0.0\n0.1\n")
    elsewhere = tmp_path / "elsewhere"
    _result(elsewhere, "completed")  # a result folder of the user's, linked as previous/
    (target / "previous").symlink_to(elsewhere)
    folder = ResultFolder.begin(target)
    _result(folder.staging, "failed")
    with pytest.raises(FileExistsError, match="previous is a symbolic link"):
        folder.publish(complete=False)
    assert json.loads((target / "metadata.json").read_text())["status"] == "completed"
    assert (target / "timeseries.csv").read_text() == "time\n0.0\n0.1\n"
    assert not list(target.glob(".previous-*"))
    assert (target / "previous").is_symlink() and (elsewhere / "metadata.json").exists()


def test_a_set_aside_that_fails_midway_puts_the_complete_result_back(tmp_path, monkeypatch):
    target = tmp_path / "out"
    _result(target, "completed", "time\n0.0\n0.1\n")
    folder = ResultFolder.begin(target)
    _result(folder.staging, "failed")
    real_replace = os.replace

    def replace(src, dst):
        if Path(dst).name == "previous":
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(folder_module.os, "replace", replace)
    with pytest.raises(
        OSError, match=r"could not be set aside in .*previous .*No space left on device.*it is as it was"
    ):
        folder.publish(complete=False)
    monkeypatch.undo()
    assert json.loads((target / "metadata.json").read_text())["status"] == "completed"
    assert (target / "timeseries.csv").read_text() == "time\n0.0\n0.1\n"
    assert not list(target.glob(".previous-*"))
