"""The vectorised CSV writer against Python's own repr, cell by cell and byte for byte."""

from pathlib import Path

import numpy as np
import pytest

from cosim.results.csv_format import csv_rows, format_shortest
from cosim.results.writes import write_timeseries_csv
from cosim.run.scenario_run import run_scenario
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]

EDGE_CASES = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    2.0,
    1e16,
    -1e16,
    1e15,
    9999999999999998.0,
    1e-4,
    -1e-4,
    1e-5,
    1e-6,
    1e-7,
    1e-9,
    1e-10,
    1e-11,
    9.999999999999999e-05,
    9.999999999999999e-06,
    1.0000000000000001e-10,
    0.0001234,
    123456789012345678.0,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    np.nan,
    -np.nan,
    np.inf,
    -np.inf,
    2.0**53,
    2.0**53 + 2,
    2.0**60,
    1e22,
    1e23,
    999999999.9999999,
    999999999.0,
    1e9,
    1e10,
    1e17,
    99999999999999999.0,
    0.1,
    0.3,
    1 / 3,
    123456.0,
    -7.0,
    1.5e-7,
    12345.678,
]


def _reference_repr(values):
    return [repr(v) for v in np.asarray(values, dtype=float).tolist()]


def _random_values(rng, n):
    bit_patterns = np.frombuffer(rng.bytes(8 * n), dtype=np.float64)  # every exponent, NaNs
    scaled = rng.standard_normal(n) * 10.0 ** rng.integers(-14, 20, n)  # every decade near 1
    integers = rng.integers(-(10**12), 10**12, n).astype(float)
    small_integers = rng.integers(-1000, 1000, n).astype(float)
    return np.concatenate([bit_patterns, scaled, integers, small_integers, np.array(EDGE_CASES)])


def test_format_shortest_is_repr_on_random_and_edge_values():
    values = _random_values(np.random.default_rng(20261216), 50_000)
    assert format_shortest(values).to_pylist() == _reference_repr(values)


def test_format_shortest_edge_cases_one_by_one():
    for value in EDGE_CASES:
        assert format_shortest(np.array([value])).to_pylist() == [repr(float(value))], value


def test_constant_and_nan_columns():
    for value in (0.0, -0.0, np.nan, 3.5, 1e-5):
        assert format_shortest(np.full(7, value)).to_pylist() == [repr(float(value))] * 7


def test_csv_rows_layout():
    block = np.array([[0.0, -1e-05, np.nan], [1e16, 2.5, -0.0]])
    assert csv_rows(block) == "0.0,-1e-05,nan\n1e+16,2.5,-0.0\n"
    assert csv_rows(np.zeros((0, 3))) == ""
    assert csv_rows(np.array([[1.0], [2.0]])) == "1.0\n2.0\n"


@pytest.mark.parametrize("n_rows", [1001, 1000])  # an odd count: halves of unequal length
def test_a_large_block_formatted_in_two_halves_is_repr_row_by_row(n_rows):
    from cosim.results import csv_format

    block = _random_values(np.random.default_rng(n_rows), n_rows * 31 // 4 + 1)[: n_rows * 31].reshape(n_rows, 31)
    assert block.size >= csv_format.PARALLEL_CELLS  # the two-halves path
    expected = "".join(",".join(repr(v) for v in row) + "\n" for row in block.tolist())
    assert csv_rows(block) == expected
    assert csv_rows(np.asfortranarray(block)) == expected  # a column-major block too


def _reference_csv(result) -> str:
    names = result.dtype.names
    rows = np.column_stack([result[n] for n in names]).tolist()
    return ",".join(names) + "\n" + "".join(",".join(map(repr, row)) + "\n" for row in rows)


def test_written_file_is_bytewise_repr_for_random_structured_result(tmp_path):
    rng = np.random.default_rng(7)
    names = ("time", "a", "b", "c")
    values = _random_values(rng, 2000)[: 4 * 2000].reshape(2000, 4)
    result = np.zeros(2000, dtype=[(n, float) for n in names])
    for j, n in enumerate(names):
        result[n] = values[:, j]
    path = write_timeseries_csv(result, tmp_path / "timeseries.csv")
    assert path.read_text(encoding="utf-8") == _reference_csv(result)


def test_real_run_csv_is_bytewise_repr(tmp_path):
    scenario = load_scenario(
        ROOT / "scenarios" / "paper-s1-paper-gains.toml",
        ["simulation.stop=3.0", "output.figures=false"],
    )
    run = run_scenario(scenario, tmp_path, progress=False)
    text = (tmp_path / "timeseries.csv").read_text(encoding="utf-8")
    assert text == _reference_csv(run.result)
    assert text.count("\n") == len(run.result) + 1 == 3002


def test_header_only_for_empty_result(tmp_path):
    result = np.zeros(0, dtype=[("time", float), ("x", float)])
    path = write_timeseries_csv(result, tmp_path / "t.csv")
    assert path.read_text() == "time,x\n"


@pytest.mark.parametrize("bad", [np.zeros(2, dtype=[("x", float)])])
def test_time_first_still_required(tmp_path, bad):
    with pytest.raises(ValueError, match="time"):
        write_timeseries_csv(bad, tmp_path / "t.csv")
