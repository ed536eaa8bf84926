"""A sweep folder grows by rows: records in the journal and in Parquet parts, a folder only
for a sample that keeps files; a folder of today's format (a journal and a folder per
sample, no parts) stays readable and resumable.

The small campaign of tests/fixtures/sweep_campaign.py (8 samples, 4 of them failed) is the
real input; its journal (JSON lines, read here with json) is the reference.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from sweep_campaign import SWEEP_ARGS

from cosim.cli.parser import main
from cosim.metrics import METRIC_NAMES
from cosim.sweep.store import BATCH_ROWS, JOURNAL, SweepStore

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sweep_dir(small_sweep):
    out, result = small_sweep
    assert result.returncode == 3, result.stderr  # half the samples fail by design
    return out


def _journal(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / JOURNAL).read_text().splitlines()]


def test_only_the_failed_samples_keep_a_folder_and_every_record_is_in_a_part(sweep_dir):
    journal = _journal(sweep_dir)
    assert len(journal) == 8
    failed = {r["key"] for r in journal if r["status"] == "failed"}
    assert len(failed) == 4
    assert {p.name for p in (sweep_dir / "runs").iterdir()} == failed
    parts = sorted((sweep_dir / "records").glob("part-*.parquet"))
    assert [p.name for p in parts] == ["part-00000.parquet"]
    table = pq.read_table(parts[0]).to_pandas()
    assert sorted(table["key"]) == sorted(r["key"] for r in journal)
    by_key = table.set_index("key")
    for record in journal:
        row = by_key.loc[record["key"]]
        assert row["status"] == record["status"]
        for name in METRIC_NAMES:
            value = record["metrics"][name]
            assert (pd.isna(row[name]) and value is None) or row[name] == value, name
    assert json.loads((sweep_dir / "provenance.json").read_text())["fmu"]["model_name"] == "FaultyPlant"


def test_records_go_in_row_groups_of_a_batch_and_a_killed_sweeps_lines_are_adopted(sweep_dir, tmp_path):
    template = _journal(sweep_dir)[0]
    store = SweepStore(tmp_path)
    store.runs.mkdir(parents=True)
    n = 2 * BATCH_ROWS + 7
    for i in range(n):
        store.record({**{k: v for k, v in template.items() if k != "files"}, "index": i, "key": f"k{i:06d}"})
    store.close()
    (part,) = (tmp_path / "records").glob("part-*.parquet")
    meta = pq.ParquetFile(part).metadata
    assert meta.num_rows == n and [meta.row_group(g).num_rows for g in range(meta.num_row_groups)] == [
        BATCH_ROWS,
        BATCH_ROWS,
        7,
    ]
    # a sweep killed before its part was published: its lines are in the journal only
    killed = SweepStore(tmp_path)
    for i in range(n, n + 5):
        killed.record({**{k: v for k, v in template.items() if k != "files"}, "index": i, "key": f"k{i:06d}"})
    killed.flush()  # a row group written, the part never closed (kill -9)
    assert len(SweepStore(tmp_path).journal()) == n + 5  # the parts, then the journal past them
    assert SweepStore(tmp_path).adopt_journal() == 5
    assert len(list((tmp_path / "records").glob("part-*.parquet"))) == 2
    assert not list((tmp_path / "records").glob(".part-*"))
    assert SweepStore(tmp_path).adopt_journal() == 0
    records = SweepStore(tmp_path).journal()
    assert len(records) == n + 5 and records[f"k{n + 4:06d}"]["metrics"] == template["metrics"]


def _todays_format(sweep_dir: Path, folder: Path) -> None:
    """``sweep_dir`` as the sweep of before the parts wrote it: every sample its folder with
    metadata.json and summary.json, no records/ and no provenance.json."""
    shutil.copytree(sweep_dir, folder)
    shutil.rmtree(folder / "records")
    (folder / "provenance.json").unlink()
    provenance = json.loads((sweep_dir / "provenance.json").read_text())
    lines = []
    for record in _journal(sweep_dir):
        run = folder / "runs" / record["key"]
        if not run.exists():
            run.mkdir(parents=True)
            (run / "metadata.json").write_text(json.dumps({"status": "completed", "fmu": provenance["fmu"]}))
            (run / "summary.json").write_text(json.dumps({"status": "completed", **record["metrics"]}))
            record = {**record, "files": ["metadata.json", "summary.json"]}
        lines.append(json.dumps(record))
    (folder / JOURNAL).write_text("\n".join(lines) + "\n")


@pytest.mark.slow
def test_a_folder_of_todays_format_stays_readable_and_resumes_without_running_again(sweep_dir, tmp_path, capsys):
    old = tmp_path / "old"
    _todays_format(sweep_dir, old)
    expected = pd.read_parquet(sweep_dir / "summary.parquet")
    (old / "report.html").unlink()
    assert main(["report", str(old)]) == 0
    page = (old / "report.html").read_text()
    assert "<th>model name</th><td>FaultyPlant</td>" in page  # from a sample's metadata.json
    records = SweepStore(old).journal()
    assert sorted(records) == sorted(expected["key"])
    rebuilt = SweepStore(old).rebuild_summary(pd.read_csv(old / "samples.csv").to_dict("records"))
    pd.testing.assert_frame_equal(rebuilt[expected.columns], expected, check_dtype=False)
    # the same cosim sweep into it: nothing runs again (the failed samples need --retry-failed)
    scenario = sweep_dir.parent / "faulty.toml"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-m", "cosim", "sweep", str(scenario), "-o", str(old), *SWEEP_ARGS],
        capture_output=True,
        text=True,
        env=env,
        timeout=400,
        check=False,
    )
    assert done.returncode == 3, done.stderr
    assert "0 run now" in done.stdout
    assert [p.name for p in (old / "records").glob("part-*.parquet")] == ["part-00000.parquet"]  # adopted
    assert len(_journal(old)) == 8
