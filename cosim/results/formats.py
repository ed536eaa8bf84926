"""The time series file of a run in the three formats ``[output] format`` chooses, written and read.

``csv`` (``timeseries.csv``)
    A header row, ``time`` first, then one row per written communication point, every
    float as its shortest round-trip text (:mod:`cosim.results.csv_format`); streamed
    while the run goes (:mod:`cosim.results.streaming`).
``parquet`` (``timeseries.parquet``)
    One float64 column per written column, in row groups of :data:`PARQUET_ROW_GROUP`
    rows; each field's metadata holds its ``unit`` and ``description``. Written when the
    run ends.
``mat`` (``timeseries.mat``)
    A MATLAB 5 MAT-file (:func:`scipy.io.savemat`), as MATLAB/Simulink and Dymola users
    load one: each column a variable of its own (an n x 1 double named as the column:
    ``time``, ``theta``, ``u``, ...), ``names`` (a cell array of the column names in
    order), ``units`` and ``descriptions`` (structs with a field per column). Written when
    the run ends.

``[output] interval = n`` writes rows k = 0, n, 2n, ... (every n-th communication
point) and ``[output] variables`` chooses the columns (``time`` is always first);
:func:`written_rows` makes that selection. The metrics never read the file: they come
from every row the run held in memory.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from cosim.results.writes import atomic_open, write_timeseries_csv

__all__ = [
    "FORMATS",
    "PARQUET_ROW_GROUP",
    "TIMESERIES_FILES",
    "find_timeseries",
    "n_written",
    "read_timeseries",
    "write_timeseries",
    "written_columns",
    "written_rows",
]

#: ``[output] format`` -> the file it writes.
TIMESERIES_FILES: dict[str, str] = {
    "csv": "timeseries.csv",
    "parquet": "timeseries.parquet",
    "mat": "timeseries.mat",
}
FORMATS: tuple[str, ...] = tuple(TIMESERIES_FILES)
#: Rows per row group of timeseries.parquet (bounded memory when it is read in parts).
PARQUET_ROW_GROUP = 65536


def written_columns(run_columns: Sequence[str], variables: Sequence[str] | None) -> tuple[str, ...]:
    """The columns written: ``time``, then ``variables`` in the run's order (all of them for None)."""
    if variables is None:
        return tuple(run_columns)
    wanted = set(variables)
    return ("time", *(name for name in run_columns if name in wanted and name != "time"))


def n_written(n_rows: int, interval: int) -> int:
    """How many of ``n_rows`` rows are written with ``interval``: k = 0, interval, 2 interval, ..."""
    return 0 if n_rows <= 0 else (n_rows - 1) // interval + 1


def written_rows(result: np.ndarray, columns: Sequence[str], interval: int) -> np.ndarray:
    """The rows and columns of a recorded result (a structured array) that the file holds."""
    names = tuple(columns)
    if names == tuple(result.dtype.names or ()) and interval == 1:
        return result
    picked = result[list(names)][::interval]
    return np.array(picked, dtype=[(name, np.float64) for name in names])


def write_timeseries(
    rows: np.ndarray,
    folder: str | os.PathLike,
    fmt: str,
    *,
    units: Mapping[str, str] | None = None,
    descriptions: Mapping[str, str] | None = None,
) -> Path:
    """Write ``rows`` (a structured array, ``time`` first) as the time series file of ``fmt``; atomically."""
    path = Path(folder) / TIMESERIES_FILES[fmt]
    names = tuple(rows.dtype.names or ())
    if not names or names[0] != "time":
        raise ValueError(f"result columns must start with 'time', got {names}")
    units, descriptions = dict(units or {}), dict(descriptions or {})
    if fmt == "csv":
        return write_timeseries_csv(rows, path)
    columns = {name: np.ascontiguousarray(rows[name], dtype=np.float64) for name in names}
    if fmt == "parquet":
        _write_parquet(path, columns, units, descriptions)
    elif fmt == "mat":
        _write_mat(path, columns, units, descriptions)
    else:
        raise ValueError(f"format {fmt!r}: expected one of {', '.join(FORMATS)}")
    return path


def _write_parquet(
    path: Path, columns: Mapping[str, np.ndarray], units: Mapping[str, str], descriptions: Mapping[str, str]
) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields = [
        pa.field(
            name,
            pa.float64(),
            metadata={"unit": units.get(name, ""), "description": descriptions.get(name, "")},
        )
        for name in columns
    ]
    arrays = [pa.Array.from_buffers(pa.float64(), len(v), [None, pa.py_buffer(v)]) for v in columns.values()]
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields))
    with atomic_open(path, "wb") as handle:
        pq.write_table(table, handle, row_group_size=PARQUET_ROW_GROUP)


def _write_mat(
    path: Path, columns: Mapping[str, np.ndarray], units: Mapping[str, str], descriptions: Mapping[str, str]
) -> None:
    from scipy.io import savemat

    names = list(columns)
    content: dict[str, object] = {name: values.reshape(-1, 1) for name, values in columns.items()}
    content["names"] = np.array(names, dtype=object).reshape(1, -1)  # a 1 x m cell array of char
    content["units"] = {name: units.get(name, "") for name in names}
    content["descriptions"] = {name: descriptions.get(name, "") for name in names}
    with atomic_open(path, "wb") as handle:
        savemat(handle, content, format="5", do_compression=False, oned_as="column")


def find_timeseries(folder: str | os.PathLike) -> Path | None:
    """The time series file in ``folder`` (csv, parquet or mat, in that order), or None."""
    for name in TIMESERIES_FILES.values():
        path = Path(folder) / name
        if path.is_file():
            return path
    return None


def read_timeseries(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The columns of a time series file of any of the three formats (by its suffix), ``time`` first.

    Raises
    ------
    ValueError
        The file cannot be read as a time series (the message says why).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return _read_csv(path)
    if suffix == ".parquet":
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except (OSError, ValueError) as exc:
            raise ValueError(f"not a readable Parquet file: {exc}") from None
        columns = {name: table.column(name).to_numpy().astype(float, copy=False) for name in table.column_names}
    elif suffix == ".mat":
        from scipy.io import loadmat

        try:
            content = loadmat(path, squeeze_me=True, chars_as_strings=True)
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(f"not a readable MAT-file: {exc}") from None
        if "names" not in content:
            raise ValueError("a MAT-file without the variable 'names' (the column names in order)")
        names = [str(n) for n in np.atleast_1d(content["names"]).tolist()]
        missing = [n for n in names if n not in content]
        if missing:
            raise ValueError(f"'names' lists {missing}, which the MAT-file does not hold")
        columns = {name: np.atleast_1d(np.asarray(content[name], dtype=float)).reshape(-1) for name in names}
    else:
        raise ValueError(f"unknown time series format {suffix!r}: expected one of .csv, .parquet, .mat")
    header = list(columns)
    if not header or header[0] != "time":
        raise ValueError(f"expected the columns to start with 'time', got {header[:3]}")
    return columns


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    import pandas as pd

    try:
        frame = pd.read_csv(path)  # pandas' default parser round-trips repr floats
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise ValueError(f"cannot be read as a time series: {exc}") from None
    header = [str(c) for c in frame.columns]
    if not header or header[0] != "time":
        raise ValueError(f"expected a header row starting with 'time', got {header[:3]}")
    try:
        return {name: frame[name].to_numpy(dtype=float) for name in header}
    except (TypeError, ValueError) as exc:
        raise ValueError(f"a column is not numeric: {exc}") from None
