"""cosim compare with [requirements]: a column per requirement in comparison.csv and comparison.md.

References: the cells are checked against the summaries they are built from (exact
floats, verdict words), and in the end-to-end case against the robustness recomputed
here from each run's timeseries.csv with numpy (``always (abs(u_tilde) <= 1000)`` is
1000 - max |u_tilde|).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.cli.parser import main
from cosim.metrics import METRIC_NAMES
from cosim.study import RunRecord, csv_row, csv_text, markdown_tables, select_methods

ROOT = Path(__file__).resolve().parents[2]


def _record(method: str, requirements: dict | None, status: str = "completed") -> RunRecord:
    summary: dict = {name: 1.0 for name in METRIC_NAMES}
    if requirements is not None:
        summary["requirements"] = requirements
    return RunRecord("s1", method, status, None, summary, {}, "x", 0.1)


FORCE_MET = {"formula": "always (abs(u_tilde) <= 30)", "unit": "N", "robustness": 2.5, "verdict": "met"}
FORCE_OVER = {"formula": "always (abs(u_tilde) <= 30)", "unit": "N", "robustness": -0.125, "verdict": "violated"}
NOT_JUDGED = {"formula": "always (abs(u_tilde) <= 30)", "unit": "N", "robustness": None, "verdict": "not judged"}


def test_each_requirement_is_a_column_after_the_metrics_with_the_exact_robustness():
    methods = select_methods(["lqr", "smc", "proposed-paper-H"])
    by_id = {m.id: m for m in methods}
    records = [
        _record("lqr", {"force": FORCE_MET}),
        _record("smc", {"force": FORCE_OVER}),
        _record("proposed-paper-H", {"force": NOT_JUDGED}, "failed"),
    ]
    text = csv_text([csv_row(r, by_id[r.method_id]) for r in records])
    header = next(csv.reader(io.StringIO(text)))
    assert header[header.index("chattering") + 1] == "requirement.force"
    rows = list(csv.DictReader(io.StringIO(text)))
    assert [row["requirement.force"] for row in rows] == ["2.5", "-0.125", "not judged"]
    markdown = markdown_tables(records, methods)
    assert "force: robustness (N)" in markdown
    assert "| 2.5 (met) |" in markdown and "| -0.125 (violated) |" in markdown and "| not judged |" in markdown


def test_a_row_without_the_requirement_says_n_a():
    methods = select_methods(["lqr", "smc"])
    by_id = {m.id: m for m in methods}
    records = [_record("lqr", {"force": FORCE_MET}), _record("smc", None)]
    rows = list(csv.DictReader(io.StringIO(csv_text([csv_row(r, by_id[r.method_id]) for r in records]))))
    assert [row["requirement.force"] for row in rows] == ["2.5", "n/a"]


@pytest.mark.slow
def test_compare_judges_every_method_and_the_cells_match_the_timeseries(tmp_path):
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            str(ROOT / "scenarios" / "paper-s1.toml"),
            "-o",
            str(out),
            "--methods",
            "lqr",
            "smc",
            "--set",
            "simulation.stop=0.3",
            "--set",
            "output.figures=false",
            "--set",
            'requirements.force="always (abs(u_tilde) <= 1000)"',
            "--no-figures",
        ]
    )
    assert code == 0
    table = pd.read_csv(out / "comparison.csv")
    assert len(table) == 2
    for _, row in table.iterrows():
        series = pd.read_csv(out / row["run_dir"] / "timeseries.csv")
        expected = 1000.0 - np.max(np.abs(series["u_tilde"].to_numpy()))
        assert row["requirement.force"] == pytest.approx(expected, rel=1e-15)
    assert "force: robustness (N)" in (out / "comparison.md").read_text()
