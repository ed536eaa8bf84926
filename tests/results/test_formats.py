"""``[output] interval``, ``variables`` and ``format``: what the time series file holds, in
CSV, Parquet and MAT, and the metrics computed from every row whatever is written.

The references are the run's own full CSV (interval 1, every column) read back with
pandas, and the metrics recomputed from it with numpy; the Parquet and MAT files are
read with pyarrow and scipy.io directly, not through cosim.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.cli.parser import main
from cosim.metrics import METRIC_NAMES
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
S1 = ROOT / "scenarios" / "paper-s1.toml"
SHORT = ["simulation.stop=3", "output.figures=false", "output.report=false"]
VARIABLES = ["theta", "u", "e_d"]


def _run(out: Path, *sets: str):
    return run_scenario(load_scenario(S1, [*SHORT, *sets]), out, progress=False)


@pytest.fixture(scope="module")
def full(tmp_path_factory, fmu2_path):
    out = tmp_path_factory.mktemp("full")
    _run(out)
    return out, pd.read_csv(out / "timeseries.csv")


def test_the_summary_does_not_change_with_the_interval(full, tmp_path):
    out, frame = full
    every = json.loads((out / "summary.json").read_text())
    thinned = _run(tmp_path, "output.interval=7")
    assert {n: thinned.summary[n] for n in METRIC_NAMES} == {n: every[n] for n in METRIC_NAMES}
    # and the metrics are those of every row: rmse and effort by hand from the full CSV
    e_d, u = frame["e_d"].to_numpy(), frame["u"].to_numpy()
    assert every["rmse_e_d"] == pytest.approx(np.sqrt(np.mean(e_d**2)), rel=1e-12)
    assert every["u_effort"] == pytest.approx(np.sum(u[:-1] ** 2) * 1e-3, rel=1e-9)
    # the thinned file: rows k = 0, 7, 14, ... of the full one, the very bytes
    full_lines = (out / "timeseries.csv").read_text().splitlines()
    thin_lines = (tmp_path / "timeseries.csv").read_text().splitlines()
    assert thin_lines[0] == full_lines[0]
    assert thin_lines[1:] == full_lines[1::7] and len(thin_lines) - 1 == 3000 // 7 + 1
    metadata = json.loads((tmp_path / "metadata.json").read_text())
    assert metadata["timeseries"]["interval"] == 7 and metadata["timeseries"]["rows"] == 429
    assert metadata["rows"] == 3001  # the rows the run held (and the metrics read)


def test_variables_choose_the_columns_time_first_in_the_runs_order(full, tmp_path):
    _, frame = full
    _run(tmp_path, f"output.variables={json.dumps(VARIABLES)}", "output.interval=10")
    chosen = pd.read_csv(tmp_path / "timeseries.csv")
    assert list(chosen.columns) == ["time", "theta", "e_d", "u"]
    expected = frame[["time", "theta", "e_d", "u"]].iloc[::10].reset_index(drop=True)
    pd.testing.assert_frame_equal(chosen, expected, check_exact=True)


@pytest.mark.parametrize("fmt", ["parquet", "mat"])
def test_parquet_and_mat_hold_the_csvs_values_with_names_and_units(full, tmp_path, fmt):
    _, frame = full
    _run(tmp_path, f'output.format="{fmt}"', f"output.variables={json.dumps(VARIABLES)}", "output.interval=4")
    assert not (tmp_path / "timeseries.csv").exists()
    expected = frame[["time", "theta", "e_d", "u"]].iloc[::4]
    if fmt == "parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(tmp_path / "timeseries.parquet")
        assert table.column_names == ["time", "theta", "e_d", "u"]
        for name in table.column_names:
            np.testing.assert_array_equal(table.column(name).to_numpy(), expected[name].to_numpy())
        assert table.schema.field("theta").metadata[b"unit"] == b"rad"
        assert table.schema.field("u").metadata[b"unit"] == b"N"
    else:
        from scipy.io import loadmat

        mat = loadmat(tmp_path / "timeseries.mat", squeeze_me=True, chars_as_strings=True)
        assert list(mat["names"]) == ["time", "theta", "e_d", "u"]
        for name in mat["names"]:
            np.testing.assert_array_equal(mat[name], expected[name].to_numpy())
        assert mat["units"]["theta"].item() == "rad" and mat["units"]["time"].item() == "s"
        assert "pendulum" in mat["descriptions"]["theta"].item()
    metadata = json.loads((tmp_path / "metadata.json").read_text())
    assert metadata["timeseries"]["file"] == f"timeseries.{fmt}" and metadata["files"].count(f"timeseries.{fmt}") == 1


@pytest.mark.parametrize("fmt", ["parquet", "mat"])
def test_plot_diff_and_report_read_every_format(full, tmp_path, fmt, capsys):
    csv_folder, _ = full
    other = tmp_path / fmt
    _run(other, f'output.format="{fmt}"')
    assert main(["diff", str(csv_folder), str(other), "theta", "u"]) == 0
    assert "max |Δ| = 0 rad" in capsys.readouterr().out  # the same rows, read from either file
    assert main(["plot", str(other), "theta", "-o", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 0
    assert main(["report", str(other)]) == 0
    assert "<svg" in (other / "report.html").read_text() or "<img" in (other / "report.html").read_text()


def test_an_unknown_variable_is_bad_input_naming_the_key(tmp_path, fmu2_path, capsys):
    code = main(
        ["run", str(S1), "-o", str(tmp_path / "x"), "-q", "--no-isolation", "--set", 'output.variables=["thetaa"]']
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "paper-s1.toml: [output].variables = ['thetaa']: this run has no column 'thetaa'" in err
    assert "expected some of: time, d, theta" in err


@pytest.mark.parametrize(
    ("setting", "fragment"),
    [
        ('output.format="hdf5"', '[output].format = "hdf5" (from --set): expected one of "csv", "parquet", "mat"'),
        ("output.interval=0", "[output].interval = 0 (from --set): expected an integer >= 1"),
        ('output.variables=["u", "u"]', "expected distinct column names"),
    ],
)
def test_bad_output_settings_name_file_key_value(setting, fragment):
    from cosim.errors import ScenarioError

    with pytest.raises(ScenarioError) as caught:
        load_scenario(S1, [setting])
    assert "paper-s1.toml" in str(caught.value) and fragment in str(caught.value)
