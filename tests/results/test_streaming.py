"""The streamed CSV: same bytes as write_timeseries_csv, blocks on disk while running, torn line repair."""

import math

import numpy as np
import pandas as pd

from cosim.loop.events import RunInfo, RunOutcome
from cosim.results.streaming import CsvStreamWriter, repair_torn_csv
from cosim.results.writes import write_timeseries_csv


def _rows(n, h):
    rng = np.random.default_rng(3)
    values = rng.normal(size=(n, 3)) * 10.0 ** rng.integers(-12, 12, size=(n, 3))
    values[5, 2] = math.nan
    return [[k * h, np.float64(values[k, 0]), float(values[k, 1]), float(values[k, 2])] for k in range(n)]


def test_streamed_file_has_the_bytes_of_write_timeseries_csv(tmp_path):
    h, rows = 0.001, _rows(2500, 0.001)
    writer = CsvStreamWriter(tmp_path / "s.csv", block_seconds=1.0)
    writer.on_start(RunInfo(columns=("time", "a", "b", "c"), t0=0.0, h=h, n_steps=len(rows) - 1))
    for k, row in enumerate(rows):
        writer.on_step(k, row)
        if k == 1500:  # one full block (1000 rows = 1 s) is already on disk, the next one not yet
            assert writer.rows_written == 1000
            assert len(pd.read_csv(tmp_path / "s.csv")) == 1000
    writer.on_finish(RunOutcome(status="completed", n_rows=len(rows)))
    reference = (
        np.array([[float(v) for v in row] for row in rows])
        .view(np.dtype([(n, np.float64) for n in ("time", "a", "b", "c")]))
        .reshape(len(rows))
    )
    write_timeseries_csv(reference, tmp_path / "r.csv")
    assert (tmp_path / "s.csv").read_bytes() == (tmp_path / "r.csv").read_bytes()


def test_repair_cuts_a_torn_last_line(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time,a\n0.0,1.5\n0.1,2.5\n0.2,3")
    assert repair_torn_csv(path) == 2
    assert path.read_text() == "time,a\n0.0,1.5\n0.1,2.5\n"
    assert pd.read_csv(path)["a"].tolist() == [1.5, 2.5]
