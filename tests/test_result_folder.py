"""Result folders: staging, publishing over a complete result, discarding, files other than ours kept."""

import json

from cosim.result_folder import PREVIOUS, ResultFolder, find_staging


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
