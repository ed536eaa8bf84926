"""Result folders: staging, publishing over a complete result, discarding, files other than ours kept."""

import json

import pytest

from cosim.results.folder import PREVIOUS, ResultFolder, find_staging


def _stage(folder: ResultFolder, status: str, tag: str, files=("timeseries.csv", "summary.json")) -> None:
    for name in files:
        (folder.staging / name).write_text(tag)
    (folder.staging / "metadata.json").write_text(json.dumps({"status": status, "tag": tag}))


def _meta(path):
    return json.loads((path / "metadata.json").read_text())


def test_complete_then_failed_keeps_the_complete_in_previous_then_complete_clears_it(tmp_path):
    out = tmp_path / "out"
    first = ResultFolder.begin(out)
    assert find_staging(out, __import__("os").getpid()) == first.staging
    _stage(first, "completed", "one", files=("timeseries.csv", "summary.json", "fig1_tracking_errors.png"))
    first.publish(complete=True)
    (out / "notes.txt").write_text("mine")
    second = ResultFolder.begin(out)
    _stage(second, "crashed", "two", files=("timeseries.csv",))
    second.publish(complete=False)
    assert _meta(out) == {"status": "crashed", "tag": "two"} and (out / "timeseries.csv").read_text() == "two"
    # the failed run wrote no summary or figure: none of the earlier run's is left beside its metadata
    assert not (out / "summary.json").exists() and not (out / "fig1_tracking_errors.png").exists()
    assert _meta(out / PREVIOUS)["tag"] == "one" and (out / PREVIOUS / "fig1_tracking_errors.png").read_text() == "one"
    third = ResultFolder.begin(out)
    _stage(third, "failed", "three")
    third.publish(complete=False)  # over a failed result: nothing more to keep
    assert _meta(out)["tag"] == "three" and _meta(out / PREVIOUS)["tag"] == "one"
    fourth = ResultFolder.begin(out)
    _stage(fourth, "completed", "four")
    fourth.publish(complete=True)
    assert _meta(out)["tag"] == "four" and not (out / PREVIOUS).exists()
    assert sorted(p.name for p in out.iterdir()) == ["metadata.json", "notes.txt", "summary.json", "timeseries.csv"]


def test_a_folder_of_the_users_own_named_previous_is_never_removed(tmp_path):
    out = tmp_path / "out"
    first = ResultFolder.begin(out)
    _stage(first, "completed", "one")
    first.publish(complete=True)
    (out / PREVIOUS).mkdir()
    (out / PREVIOUS / "draft.txt").write_text("mine")
    second = ResultFolder.begin(out)
    _stage(second, "completed", "two")
    second.publish(complete=True)  # a complete run clears only a previous/ the tool set aside
    assert _meta(out)["tag"] == "two" and (out / PREVIOUS / "draft.txt").read_text() == "mine"
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    third = ResultFolder.begin(out)
    _stage(third, "crashed", "three")
    with pytest.raises(FileExistsError, match="is not a result this tool set aside"):
        third.publish(complete=False)  # the complete result cannot be kept there: nothing is moved
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert sorted(p.name for p in (out / PREVIOUS).iterdir()) == ["draft.txt"]
    assert _meta(third.staging)["tag"] == "three"  # the failed run's files wait in its staging folder


def test_discard_leaves_the_folder_exactly_as_it_was(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metadata.json").write_text('{"status": "completed"}')
    (out / "timeseries.csv").write_text("time\n0.0\n")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    folder = ResultFolder.begin(out)
    _stage(folder, "failed", "x")
    folder.discard()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    fresh = ResultFolder.begin(tmp_path / "new" / "deep")
    fresh.discard()
    assert not (tmp_path / "new" / "deep").exists()


# A run whose files stop growing past 8 KiB once it has started (RLIMIT_FSIZE, as a full
# disk): the rows' first block and the final metadata.json do not fit. In a child
# process, so that the cap and the ignored SIGXFSZ stay out of the test's own process.
_FULL_DISK_RUN = """
import json, resource, signal, sys
import cosim

class FillTheDisk:
    def on_start(self, info):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the cap fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (8 << 10, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    def on_step(self, k, row):
        pass
    def on_finish(self, outcome):
        pass

try:
    cosim.run_scenario(cosim.load_scenario(sys.argv[1]), sys.argv[2], progress=False, observers=[FillTheDisk()])
except Exception as exc:
    print(json.dumps({"type": type(exc).__name__, "message": str(exc), "exit_code": getattr(exc, "exit_code", None)}))
"""


def test_results_that_cannot_be_written_leave_the_earlier_result_and_say_where_the_rest_is(
    tmp_path, faulty_fmu_path, faulty_scenario
):
    import subprocess
    import sys

    import cosim

    scenario = faulty_scenario(faulty_fmu_path, stop=2.0, step=0.01)
    out = tmp_path / "out"
    cosim.run_scenario(cosim.load_scenario(scenario), out, progress=False)  # an earlier complete result
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = subprocess.run(
        [sys.executable, "-c", _FULL_DISK_RUN, str(scenario), str(out)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0 and proc.stdout, proc.stderr
    raised = json.loads(proc.stdout)
    assert raised["type"] == "ResultWriteError", raised  # the project's error, not a raw OSError
    assert raised["exit_code"] == 3  # the run ran: not "bad input, nothing was run"
    (staging,) = [p for p in out.iterdir() if p.name.startswith(".partial-")]
    assert raised["message"].startswith(f"{out}: the run's results could not be written ([Errno 27] File too large")
    assert raised["message"].endswith(f"; what was written is in {staging}")
    assert _meta(staging)["status"] != "completed"
    assert {p.name: p.read_bytes() for p in out.iterdir() if p != staging} == before  # the earlier result, untouched
